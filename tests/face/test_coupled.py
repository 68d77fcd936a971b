"""CoupledFacePlant (plant=face_coupled, issue 24): symmetry, own regions, documented overlaps,
the solver's residual against its tolerance, derivatives, determinism, batched = single solves."""
from __future__ import annotations

import numpy as np
import pytest

from motorlab.plants.base import ConvergenceError, Plant
from motorlab.plants.face import MUSCLES
from motorlab.plants.face.coupled import OVERLAPS, CoupledFacePlant

MIRROR = np.array([[-1.0, 1.0]])


def _grad_b_reference(self: CoupledFacePlant, Z: np.ndarray, P: np.ndarray) -> np.ndarray:
    """CoupledFacePlant._grad_b in its plain form (boolean-mask gather): the reference it is held equal to."""
    B, nf = len(Z), self._nf
    ge = (self._GT[None] @ P[..., None])[..., 0].reshape(B, -1)
    idx = (self._g_idx[None] + nf * np.arange(B)[:, None]).ravel()
    g = np.bincount(idx, weights=ge[:, self._g_keep].ravel(), minlength=B * nf).reshape(B, nf)
    if self.lid_tether != 0.0:
        t = self._tether_dofs
        g[:, t] += self.lid_tether * (Z[:, t] - self._z_rest[t])
    return g


def _hess_b_reference(self: CoupledFacePlant, C: np.ndarray) -> np.ndarray:
    """CoupledFacePlant._hess_b in its plain form (boolean-mask gather): the reference it is held equal to."""
    B = len(C)
    He = (self._GT[None] @ C @ self._G[None]).reshape(B, -1)
    idx = (self._h_inv[None] + self._nnz * np.arange(B)[:, None]).ravel()
    data = np.bincount(idx, weights=He[:, self._h_keep].ravel(),
                       minlength=B * self._nnz).reshape(B, self._nnz)
    if self.lid_tether != 0.0:
        data[:, self._diag_pos[self._tether_dofs]] += self.lid_tether
    return data


@pytest.fixture(scope="module")
def plant() -> CoupledFacePlant:
    return CoupledFacePlant()


def _mirror_index(nodes: np.ndarray) -> np.ndarray:
    return np.linalg.norm(nodes[:, None] - (nodes * MIRROR)[None], axis=2).argmin(axis=1)


def test_sheets_are_mirror_images_and_overlap_where_documented(plant):
    idx = _mirror_index(plant.rest_pose)
    tri_key = {tuple(sorted(t)): i for i, t in enumerate(plant.mesh.tris.tolist())}
    mirror_tri = np.array([tri_key[tuple(sorted(idx[t]))] for t in plant.mesh.tris])
    pairs = {"frontalis_r": "frontalis_l", "lps_r": "lps_l", "oom_lower_r": "oom_lower_l",
             "corrugator": "corrugator"}
    for a, b in pairs.items():
        ta = plant.sheet_triangles(MUSCLES.index(a))
        tb = plant.sheet_triangles(MUSCLES.index(b))
        assert len(ta) > 5
        assert sorted(mirror_tri[ta].tolist()) == sorted(tb.tolist()), (a, b)
    for a, b in OVERLAPS:
        shared = np.intersect1d(plant.sheet_triangles(MUSCLES.index(a)),
                                plant.sheet_triangles(MUSCLES.index(b)))
        assert len(shared) >= 5, (a, b)
    # the two frontalis sheets never share a triangle, nor do left and right orbital muscles
    for a, b in (("frontalis_r", "frontalis_l"), ("lps_r", "lps_l"), ("oom_lower_r", "oom_lower_l"),
                 ("lps_r", "oom_lower_l")):
        assert len(np.intersect1d(plant.sheet_triangles(MUSCLES.index(a)),
                                  plant.sheet_triangles(MUSCLES.index(b)))) == 0


def test_left_right_mirror_poses(plant):
    idx = _mirror_index(plant.rest_pose)
    for a, b in ((0, 1), (3, 4), (5, 6)):
        ua, ub = np.zeros(7), np.zeros(7)
        ua[a], ub[b] = 0.8, 0.8
        ua[2] = ub[2] = 0.3                       # the corrugator spans the midline
        # poses agree to the solver's accuracy (force tolerance ftol → ~1e-5 atlas units)
        np.testing.assert_allclose(plant.pose(ua)[idx] * MIRROR, plant.pose(ub), atol=2e-4)


def test_each_muscle_moves_its_own_region_most(plant):
    for k, name in enumerate(MUSCLES):
        u = np.zeros(7)
        u[k] = 1.0
        d = np.linalg.norm(plant.pose(u) - plant.rest_pose, axis=1)
        own = plant.sheet_nodes(k)
        assert d.argmax() in own, name
        assert d.max() > 0.03, name
        for j in range(7):
            if j != k:
                others = np.setdiff1d(plant.sheet_nodes(j), own)
                if len(others):
                    assert d[own].max() > d[others].max(), (name, MUSCLES[j])


def test_overlapping_muscles_interact(plant):
    """Coupling: with shared triangles the pose of two muscles together is not the sum of
    their separate displacements (by far more than the solver tolerance)."""
    rest = plant.rest_pose
    for a, b in OVERLAPS:
        ua, ub = np.zeros(7), np.zeros(7)
        ua[MUSCLES.index(a)] = 0.7
        ub[MUSCLES.index(b)] = 0.7
        da, db = plant.pose(ua) - rest, plant.pose(ub) - rest
        dab = plant.pose(ua + ub) - rest
        assert np.abs(dab - da - db).max() > 2e-3, (a, b)


def test_activation_saturates(plant):
    """σ(u): the pose moves much more over u ∈ [0, 0.5] than over [0.5, 1]."""
    rest = plant.rest_pose
    for k in (0, 2, 5):
        u = np.zeros(7)
        u[k] = 0.5
        half = plant.pose(u)
        u[k] = 1.0
        full = plant.pose(u)
        assert np.abs(half - rest).max() > 1.5 * np.abs(full - half).max(), MUSCLES[k]


def test_reported_residual_matches_tolerance(plant):
    rng = np.random.default_rng(3)
    U = rng.uniform(size=(6, 7))
    eq = plant.settle_batch(U)
    res = plant.residuals.copy()
    for i, u in enumerate(U):
        r = plant.residual(eq.q[i].reshape(-1, 2), u)
        assert r == pytest.approx(res[i], rel=1e-6, abs=1e-12)
        assert r <= plant.ftol
    # a physical tolerance: the solve stops at it, it does not polish to round-off
    assert res.max() > 1e-3 * plant.ftol
    tight = CoupledFacePlant(ftol=1e-10, anchor_levels=1)
    P = tight.settle_batch(U).q
    assert tight.residuals.max() <= 1e-10
    # poses agree with the tight solve to about the tolerance (Hessian eigenvalues ≳ 1)
    assert 1e-9 < np.abs(P - eq.q).max() < 20 * plant.ftol
    # warm starts from a centre (the local search) obey the same tolerance
    W = U[0] + rng.choice([-0.01, 0.0, 0.01], size=(8, 7))
    Pn = plant.pose_batch_near(W, U[0])
    assert plant.residuals.max() <= plant.ftol
    for i in range(len(W)):
        assert plant.residual(Pn[i], np.clip(W[i], 0, 1)) <= plant.ftol


def test_gradient_hessian_and_sensitivity_match_finite_differences(plant):
    rng = np.random.default_rng(0)
    u = np.array([0.9, 0.2, 0.7, 1.0, 0.4, 0.8, 0.3])
    z = plant.pose(u[::-1]).ravel()[plant.free_dofs] + 2e-4 * rng.standard_normal(len(plant.free_dofs))
    g = plant.gradient(z, u)
    H = plant.hessian(z, u)
    assert abs(H - H.T).max() < 1e-10
    h = 1e-6
    for _ in range(3):
        v = rng.standard_normal(len(z))
        v /= np.linalg.norm(v)
        fd = (plant.energy(z + h * v, u) - plant.energy(z - h * v, u)) / (2 * h)
        assert fd == pytest.approx(g @ v, rel=1e-6, abs=1e-9)
        fdg = (plant.gradient(z + h * v, u) - plant.gradient(z - h * v, u)) / (2 * h)
        np.testing.assert_allclose(H @ v, fdg, rtol=1e-5, atol=1e-6 * np.abs(fdg).max())
    tight = CoupledFacePlant(ftol=1e-11, anchor_levels=1)
    u = np.array([0.3, 0.6, 0.45, 0.2, 0.7, 0.55, 0.35])
    zc = tight.pose(u).ravel()[tight.free_dofs]
    S = tight._sensitivity_b(zc[None], u[None])[0]
    for k in (0, 2, 5):
        du = np.zeros(7)
        du[k] = 1e-5
        fd = (tight.pose(u + du).ravel()[tight.free_dofs] - tight.pose(u - du).ravel()[tight.free_dofs]) / 2e-5
        np.testing.assert_allclose(S[:, k], fd, atol=1e-5 * np.abs(fd).max() + 1e-8)


def test_deterministic_and_batch_independent():
    u = np.array([0.33, 0.71, 0.05, 0.92, 0.48, 0.6, 0.15])
    a = CoupledFacePlant().pose(u)
    p = CoupledFacePlant()
    rng = np.random.default_rng(5)
    W = rng.uniform(size=(9, 7))
    Q = p.settle_batch(np.vstack([W, u])).q
    np.testing.assert_array_equal(Q[-1], a.ravel())
    np.testing.assert_array_equal(p.pose(u), a)
    np.testing.assert_array_equal(p.settle_batch(W[3:5]).q, Q[3:5])


def test_protocol_and_bad_input(plant):
    assert isinstance(plant, Plant)
    assert plant.muscles == MUSCLES and len(plant.config_names) == 326
    np.testing.assert_array_equal(plant.pose(np.zeros(7)), plant.rest_pose)
    with pytest.raises(ValueError, match="shape"):
        plant.pose(np.zeros(6))
    with pytest.raises(ValueError, match="saturation"):
        CoupledFacePlant(saturation=-1.0).check_params()
    with pytest.raises(ValueError, match="ftol"):
        CoupledFacePlant(ftol=0.5).check_params()
    with pytest.raises(ValueError, match="saturation"):
        CoupledFacePlant.check_config(saturation="high")
    with pytest.raises(TypeError):
        CoupledFacePlant.check_config(xtol=1e-10)
    with pytest.raises(ConvergenceError, match="did not converge"):
        CoupledFacePlant(max_iter=1, ftol=1e-10, anchor_levels=1).pose(np.ones(7))


def test_skin_terms_and_multi_rhs_solves_are_bitwise_the_general_forms(plant):
    """The speed-ups of the batched solver give the general forms' numbers bit for bit:
    skin_terms = element_terms without fibres (signs of zeros included), and one LAPACK call
    for many right-hand sides = one call per right-hand side."""
    from motorlab.plants.face.membrane import element_terms, skin_terms

    rng = np.random.default_rng(3)
    U = rng.uniform(size=(9, 7))
    U[:3] = np.round(U[:3])
    Z = plant._starts(U) + 1e-3 * rng.standard_normal((9, plant._nf))
    Z[0] = plant._z_rest                          # exact zeros in F's off-diagonal
    B, T = len(Z), len(plant.mesh.tris)
    F = plant._F(Z).reshape(B * T, 4)
    area = np.tile(plant._area, B)
    for order in (0, 1, 2):
        ref = element_terms(F, area, np.zeros((B * T, 2)), np.zeros(B * T, bool), np.ones(B * T),
                            plant.shear_modulus, plant.lame_lambda, 0.0, order, 0.0)
        got = skin_terms(F, area, plant.shear_modulus, plant.lame_lambda, order)
        for r, g in zip(ref, got):
            assert (r is None and g is None) or r.tobytes() == g.tobytes()
    _, P, C = plant._terms_b(Z, U, 2)
    cb = plant._factor_b(plant._hess_b(C[:1]))[0]
    G = plant._grad_b(Z, P)
    one = np.stack([plant._solve_b(cb, g) for g in G])
    assert one.tobytes() == plant._solve_many(cb, G).tobytes()


def test_tangent_only_and_flat_scatter_are_bitwise_the_general_forms(plant):
    """The Newton speed-ups give the general forms' numbers bit for bit: the tangent computed
    alone (``_tangent_b``, ``skin_tangent``) = the tangent of the full evaluation; order 1's
    energies and stresses = order 2's; the flat-gather scatters = the boolean-mask ones."""
    from motorlab.plants.face.membrane import skin_tangent, skin_terms

    rng = np.random.default_rng(11)
    for B in (1, 6, 31):
        U = rng.uniform(size=(B, 7))
        U[: B // 2] = np.round(U[: B // 2])
        Z = plant._starts(U) + 1e-3 * rng.standard_normal((B, plant._nf))
        E, P, C = plant._terms_b(Z, U, 2)
        E1, P1, C1 = plant._terms_b(Z, U, 1)
        assert C1 is None and E.tobytes() == E1.tobytes() and P.tobytes() == P1.tobytes()
        assert plant._tangent_b(Z, U).tobytes() == C.tobytes()
        assert plant._hess_b(C).tobytes() == _hess_b_reference(plant, C).tobytes()
        assert plant._grad_b(Z, P).tobytes() == _grad_b_reference(plant, Z, P).tobytes()
        F = plant._F(Z).reshape(-1, 4)
        area = np.tile(plant._area, B)
        assert skin_tangent(F, area, 1.0, 2.0).tobytes() == skin_terms(F, area, 1.0, 2.0, 2)[2].tobytes()


def _newton_reference(p: CoupledFacePlant, U: np.ndarray, Z0: np.ndarray):
    """``CoupledFacePlant._newton_b`` as it was before the tangent-only evaluations: every full
    step evaluated with its tangent (order 2), the first tangent from an order-2 evaluation."""
    Z = np.array(Z0, float, copy=True)
    B = len(Z)
    E, P, _ = p._terms_b(Z, U, 1)
    bad = ~np.isfinite(E)
    if bad.any():
        Z[bad] = p._z_rest
        E, P, _ = p._terms_b(Z, U, 1)
    g = _grad_b_reference(p, Z, P)
    res = np.abs(g).max(axis=1)
    iters = np.zeros(B, np.int64)
    active = np.flatnonzero(res > p.ftol)
    C = None
    for _ in range(p.max_iter):
        if len(active) == 0:
            break
        Za, Ua, ga = Z[active], U[active], g[active]
        Ca = p._terms_b(Za, Ua, 2)[2] if C is None else C
        cbs = p._factor_b(_hess_b_reference(p, Ca))
        step = -np.stack([p._solve_b(cb, gi) for cb, gi in zip(cbs, ga)])
        slope = (ga * step).sum(axis=1)
        Ea = E[active]
        alpha = np.ones(len(active))
        Zn, En = Za.copy(), np.full(len(active), np.inf)
        Zt = Za + step
        Et, Pn, Cn = p._terms_b(Zt, Ua, 2)
        ok = Et <= Ea + 1e-4 * slope + 1e-15 * np.abs(Ea)
        Zn[ok], En[ok] = Zt[ok], Et[ok]
        todo = np.flatnonzero(~ok)
        if len(todo):
            back = todo.copy()
            for _ls in range(40):
                alpha[todo] *= 0.5
                Zt = Za[todo] + alpha[todo, None] * step[todo]
                Et = p._terms_b(Zt, Ua[todo], 0)[0]
                ok = Et <= Ea[todo] + 1e-4 * alpha[todo] * slope[todo] + 1e-15 * np.abs(Ea[todo])
                Zn[todo[ok]], En[todo[ok]] = Zt[ok], Et[ok]
                todo = todo[~ok]
                if len(todo) == 0:
                    break
            assert len(todo) == 0
            _, Pb, Cb = p._terms_b(Zn[back], Ua[back], 2)
            Pn[back], Cn[back] = Pb, Cb
        gn = _grad_b_reference(p, Zn, Pn)
        Z[active], E[active], g[active] = Zn, En, gn
        iters[active] += 1
        res[active] = np.abs(gn).max(axis=1)
        keep = res[active] > p.ftol
        active, C = active[keep], Cn[keep]
    return Z, iters, res


def test_newton_is_bitwise_the_reference_newton(plant):
    """The batched Newton with tangents only where another step follows = the earlier Newton
    (every full step with its tangent), bit for bit: from the lattice starts, from the rest
    pose (many steps, line searches) and from perturbed starts (an inverted first step)."""
    rng = np.random.default_rng(12)
    U = rng.uniform(size=(12, 7))
    U[:4] = np.round(U[:4])
    starts = [plant._starts(U), np.broadcast_to(plant._z_rest, (12, plant._nf)).copy(),
              plant._starts(U) + 0.02 * rng.standard_normal((12, plant._nf))]
    calls = {"line search": 0}
    terms = plant._terms_b

    def counting(Z, U, order, tangent_only=False):
        calls["line search"] += order == 0          # only the backtracking evaluates order 0
        return terms(Z, U, order, tangent_only)

    n_steps = 0
    for Z0 in starts:
        plant._terms_b = counting
        try:
            got = plant._newton_b(U, Z0)
        finally:
            del plant._terms_b
        ref = _newton_reference(plant, U, Z0)
        for a, b in zip(got, ref):
            assert a.tobytes() == b.tobytes()
        n_steps += int(got[1].sum())
    assert n_steps > 3 * 12           # the starts take several Newton steps, not one each
    assert calls["line search"] > 0   # and some of them backtrack
