"""The compiled control step (controllers/_compiled.py) against the Python path it replaces.

Tolerance: none. The kernel performs the same floating-point operations as
``HierarchicalController.compute`` (the same BLAS / LAPACK calls with the same operands, the
same elementwise operations and reduction orders), and hands a step back to ``compute`` where
the two could choose differently (ties in a lookup; in the QP the primal active set, lstsq, a
near-singular Gram matrix). So whole closed-loop
rollouts — toy plant and MuJoCo finger, every chapter-5 preset, default and thesis-literal
chapter-5 options — must agree bit for bit: trajectories, activations, commands and gains.
A looser tolerance would hide exactly what matters here: a closed loop amplifies one ulp into
visible differences (an early version that let numba pick a different BLAS call for a one-row
product differed by 7e-3 in activation after 500 steps).
"""
import numpy as np
import pytest

pytest.importorskip("numba")

from motorlab.controllers import _compiled as K  # noqa: E402
from motorlab.controllers import _compiled_semidefinite as SD  # noqa: E402
from motorlab.controllers.interp import IDWInterpolator  # noqa: E402
from motorlab.controllers.qp import BoxQP  # noqa: E402
from motorlab.controllers.rollout import rollout  # noqa: E402
from motorlab.pipeline.config.presets import controller as controller_preset  # noqa: E402
from motorlab.plants.toy import ToyPlant  # noqa: E402
from motorlab.stages.identify import avm_table, gains_table  # noqa: E402
from motorlab.tasks import CircleTask, HoldTask, _reachable_centre  # noqa: E402

PRESETS = ("baseline", "variable_avm", "smoothed", "gain_scheduled", "passive")
#: conf/ch5/thesis.yaml's controller options (the defaults outside a pipeline are ch5=default's)
THESIS = dict(regulariser="norm", qp_units="si", model="one_step", kd_eff_max=None)
RECORD = ("fingertip", "velocity", "observed", "activation", "command", "velocity_command",
          "passive_command", "kp", "kd", "error")
STRICTLY_CONVEX = ("smoothed", "gain_scheduled", "passive")  # β + γ > 0: the kernel's QP
SEMIDEFINITE = ("baseline", "variable_avm")  # β = γ = 0: the general path's pivoting


def _both(plant, tables, eq, traj, name, seed=0, **over):
    out = []
    for compiled in (False, True):
        c = controller_preset(name, **over).attach(**tables)
        out.append(rollout(plant, c, traj, rng=np.random.default_rng(seed), equilibria=eq,
                           compiled=compiled))
    return out


def _assert_same(a, b, name):
    assert len(a["t"]) == len(b["t"])
    for k in RECORD:
        np.testing.assert_array_equal(a[k], b[k], err_msg=f"{name}: {k}")
    for k in ("avg_error_cm", "max_error_cm", "smoothness", "activation_std", "mean_activation"):
        assert a["metrics"][k] == b["metrics"][k], (name, k)
    assert a["diverged"] == b["diverged"]


def _toy_setup(n_lhs: int, seed: int = 1234):
    plant = ToyPlant()
    rng = np.random.default_rng(seed)
    avm = avm_table(plant=plant, n_locations=30, dt=0.003, rng=rng)
    gains = gains_table(plant=plant, avm=avm, n_lhs=n_lhs, n_extra=0, dt=0.003, rng=rng)
    U = rng.uniform(0.0, 1.0, size=(2000, plant.n_muscles))
    eq = {"u": U, "q": plant.equilibrium(U), "converged": np.ones(len(U), bool)}
    tables = dict(avm_table=avm, gains_table=gains, equilibria=eq,
                  bounds=plant.activation_bounds())
    return plant, tables, eq


@pytest.fixture(scope="module", params=[20, 120], ids=["gains-brute", "gains-tree"])
def toy_setup(request):
    """Gains tables of ≤ 256 entries (the brute-force lookup) and of > 512 (the k-d tree's)."""
    plant, tables, eq = _toy_setup(request.param)
    n = len(tables["gains_table"]["q"])
    assert (n <= 256) if request.param == 20 else (n > 512), n
    return plant, tables, eq


@pytest.mark.parametrize("over", [{}, THESIS], ids=["ch5-default", "ch5-thesis"])
@pytest.mark.parametrize("name", PRESETS)
def test_toy_rollouts_identical(toy_setup, name, over):
    plant, tables, eq = toy_setup
    traj = CircleTask(plane="q1q2", period=1.0).trajectory(eq)
    a, b = _both(plant, tables, eq, traj, name, **over)
    _assert_same(a, b, name)
    # the kernel ran (nearly) every step: β + γ > 0 (the strictly convex pivoting) and
    # β = γ = 0 (the semidefinite one, Gram-matrix face solves) alike
    assert b["timing"]["compiled_steps"] >= 0.9 * len(b["t"]), b["timing"]
    assert a["timing"]["compiled_steps"] == 0


@pytest.mark.parametrize("over", [dict(model="carry_over"), dict(ueq_k=30, kd_eff_min=0.5),
                                  dict(avm="fixed", qp_units="cm"), dict(kd_eff_max=0.4),
                                  dict(avm="fixed", regulariser="norm", kd_eff_min=0.3),
                                  dict(ueq_k=10, ueq_lead=0.05)],
                         ids=["carry_over", "ueq30-floor", "fixed-cm", "cap", "fixed-floor",
                              "ueq-lead"])
def test_toy_options_identical(toy_setup, over):
    plant, tables, eq = toy_setup
    if over.get("model") == "carry_over":  # the carry-over matrices, as identify gives them
        tables = _with_carry_over(tables)
    traj = CircleTask(plane="q1q2", period=1.0).trajectory(eq)
    a, b = _both(plant, tables, eq, traj, "passive", **over)
    _assert_same(a, b, str(over))
    assert b["timing"]["compiled_steps"] >= 0.9 * len(b["t"])


def _with_carry_over(tables):
    """The tables with carry-over matrices A (as identify gives them) in the avm table."""
    av = tables["avm_table"]
    d = len(av["q"][0])
    rng = np.random.default_rng(5)
    A = np.eye(d) + 0.05 * rng.standard_normal((len(av["q"]), d, d))
    return {**tables, "avm_table": {**av, "A": A, "A_init": A[0]}}


#: β = γ = 0 (and β + γ ≤ 1e-9·scale) with the controller's options: (preset, overrides)
SEMIDEFINITE_CASES = [
    ("variable_avm", dict(gains="scheduled")),
    ("variable_avm", dict(passive=True)),
    ("variable_avm", dict(gains="scheduled", passive=True)),
    ("baseline", dict(gains="scheduled", qp_units="cm")),
    ("variable_avm", dict(model="carry_over", passive=True)),
    ("baseline", dict(model="carry_over", kd_eff_min=0.3)),
    ("variable_avm", dict(passive=True, ueq_k=10, ueq_lead=0.05, kd_eff_max=0.4)),
    ("baseline", dict(qp_units="si", passive=True)),
    # β + γ > 0 but below 1e-9 of the Hessian's scale: still the general path (the γ u_prev
    # term in the gradient, the anchor β u_eq, c on the diagonal)
    ("variable_avm", dict(alpha=1 - 2e-12, beta=1e-12, gamma=1e-12, passive=True)),
]
SEMIDEFINITE_IDS = ["sched", "passive", "sched-passive", "fixed-sched-cm", "carry-passive",
                    "fixed-carry-floor", "ueq-lead-cap", "fixed-si-passive", "tiny-weights"]


def _semidefinite_share(over: dict) -> float:
    """The share of steps the kernel must run for a β = γ = 0 rollout: scheduled gains saturate
    the activations more often, and then the Python path more often leaves the Gram-matrix
    pivoting (iteration cap → primal active set; rank-deficient faces → lstsq): those steps
    are handed over (on the toy plant, whose AVM has rank-deficient faces, about 1 in 4)."""
    return 0.6 if over.get("gains") == "scheduled" else 0.9


@pytest.mark.parametrize("name, over", SEMIDEFINITE_CASES, ids=SEMIDEFINITE_IDS)
def test_toy_semidefinite_rollouts_identical(toy_setup, name, over):
    """β = γ = 0 (the QP of eq. 5.4 without activation or smoothness penalty): compiled, the
    same rollout bit for bit as the Python path (which main ran for every step)."""
    plant, tables, eq = toy_setup
    if over.get("model") == "carry_over":
        tables = _with_carry_over(tables)
    traj = CircleTask(plane="q1q2", period=1.0).trajectory(eq)
    a, b = _both(plant, tables, eq, traj, name, **over)
    _assert_same(a, b, f"{name} {over}")
    assert b["timing"]["compiled_steps"] >= _semidefinite_share(over) * len(b["t"]), b["timing"]


def test_toy_disturbances_and_hold_identical(toy_setup):
    plant, tables, eq = toy_setup
    traj = CircleTask(plane="q1q2", period=1.0, sensory_noise_cm=0.05, sensory_delay_ms=9,
                      motor_noise=0.02).trajectory(eq)
    _assert_same(*_both(plant, tables, eq, traj, "passive", seed=3), "disturbed")
    hold = HoldTask(n_points=2, seed=0, settle=0.1, duration=0.2, plane="q1q2").trajectory(eq)
    _assert_same(*_both(plant, tables, eq, hold, "gain_scheduled"), "hold")


def test_compiled_can_be_switched_off_and_on(toy_setup, monkeypatch):
    from motorlab.controllers.compiled_loop import CompiledLoop

    plant, tables, eq = toy_setup
    traj = CircleTask(plane="q1q2", period=0.3).trajectory(eq)
    c = controller_preset("passive").attach(**tables)
    monkeypatch.setenv("MOTORLAB_COMPILED", "0")
    assert rollout(plant, c, traj, equilibria=eq)["timing"]["compiled_steps"] == 0
    monkeypatch.setenv("MOTORLAB_COMPILED", "1")
    assert rollout(plant, c, traj, equilibria=eq)["timing"]["compiled_steps"] > 0
    # automatic: Python until the process has run AUTO_AFTER_STEPS Python steps, then compiled
    monkeypatch.delenv("MOTORLAB_COMPILED")
    monkeypatch.setattr(CompiledLoop, "_python_steps", 0)
    monkeypatch.setattr(CompiledLoop, "AUTO_AFTER_STEPS", len(traj) + 1)
    runs = [rollout(plant, c, traj, equilibria=eq) for _ in range(3)]
    assert [r["timing"]["compiled_steps"] > 0 for r in runs] == [False, False, True]
    for r in runs[1:]:
        _assert_same(runs[0], r, "auto")


# -- the MuJoCo finger -----------------------------------------------------------------------
@pytest.fixture(scope="module", params=["mujoco", "thesis", "tablet"])
def finger_setup(request):
    finger = pytest.importorskip("motorlab.plants.finger")
    kw = {"variant": "tablet"} if request.param == "tablet" else {"muscle_model": request.param}
    plant = finger.Finger(**kw)
    rng = np.random.default_rng(0)
    avm = avm_table(plant=plant, n_locations=20, rng=rng)
    gains = gains_table(plant=plant, avm=avm, n_lhs=20, n_extra=5, rng=rng)
    U = rng.uniform(0.0, 1.0, size=(600, len(plant.muscles)))
    E = plant.settle_batch(U)
    eq = {"u": U, "q": E.q, "converged": E.converged}
    tables = dict(avm_table=avm, gains_table=gains, equilibria=eq,
                  bounds=plant.activation_bounds())
    plane = "q1q2" if request.param == "tablet" else "q1q3"
    return plant, tables, eq, CircleTask(plane=plane, period=1.0).trajectory(eq)


@pytest.mark.parametrize("over", [{}, THESIS], ids=["ch5-default", "ch5-thesis"])
@pytest.mark.parametrize("name", PRESETS)
def test_finger_rollouts_identical(finger_setup, name, over):
    plant, tables, eq, traj = finger_setup
    a, b = _both(plant, tables, eq, traj, name, **over)
    _assert_same(a, b, name)
    assert b["timing"]["compiled_steps"] >= 0.9 * len(b["t"]), b["timing"]


@pytest.mark.parametrize("name, over", [c for c in SEMIDEFINITE_CASES
                                        if c[1].get("model") != "carry_over"],
                         ids=[i for i, c in zip(SEMIDEFINITE_IDS, SEMIDEFINITE_CASES)
                              if c[1].get("model") != "carry_over"])
def test_finger_semidefinite_rollouts_identical(finger_setup, name, over):
    plant, tables, eq, traj = finger_setup
    a, b = _both(plant, tables, eq, traj, name, **over)
    _assert_same(a, b, f"{name} {over}")
    assert b["timing"]["compiled_steps"] >= _semidefinite_share(over) * len(b["t"]), b["timing"]


# -- the kernel's parts against numpy / scipy / the Python classes -----------------------------
def test_add_reduce_is_numpys_sum():
    rng = np.random.default_rng(0)
    for n in (1, 2, 7, 8, 9, 15, 16, 17, 30, 64, 127, 128):
        for _ in range(200):
            w = rng.random(n) ** 3 * 10.0 ** rng.uniform(-3, 3)
            assert K.add_reduce(w) == np.add.reduce(w), n


@pytest.mark.parametrize("p", [2, 3, 4, 6])
def test_squared_distances_are_numpys_and_the_trees(p):
    from scipy.spatial import cKDTree

    rng = np.random.default_rng(p)
    X = rng.normal(size=(700, p)) * 0.03
    tree = cKDTree(X)
    out = np.empty(len(X))
    for _ in range(50):
        x = rng.normal(size=p) * 0.03
        diff = X - x
        K.sq_dists(X, x, K.MODE_BRUTE, out)
        np.testing.assert_array_equal(out, np.einsum("ij,ij->i", diff, diff))
        K.sq_dists(X, x, K.MODE_TREE, out)
        d, i = tree.query(x, 10)
        np.testing.assert_array_equal(np.sqrt(out[i]), d)


@pytest.mark.parametrize("n, k", [(40, 1), (40, 3), (200, 30), (256, 8), (5, 5), (900, 1),
                                  (900, 3), (900, 30)])
def test_idw_one_is_predict_one(n, k):
    rng = np.random.default_rng(n + k)
    X = rng.random((n, 3))
    Y = rng.normal(size=(n, 18))
    it = IDWInterpolator(k=k).fit(X, Y)
    mode = K.MODE_TREE if it._use_tree else K.MODE_BRUTE
    out = np.empty(18)
    handed_over = 0
    for x in np.concatenate([rng.random((150, 3)), X[:5]]):  # and exact hits
        if K.idw_one(it.X_, it._Yflat, x, it.k_, mode, it.exact_tol, out):
            np.testing.assert_array_equal(out, it.predict_one(x))
        else:
            handed_over += 1
    assert handed_over <= 3


def test_idw_one_hands_over_on_ties():
    X = np.array([[0.0, 0, 0], [1.0, 0, 0], [-1.0, 0, 0], [0, 2.0, 0]])
    Y = np.arange(8.0).reshape(4, 2)
    it = IDWInterpolator(k=2).fit(X, Y)
    out = np.empty(2)
    # the 2nd and 3rd nearest of x = (0.1, 0, 0)... are not tied; at x = 0 the 1st is exact,
    # at x = (0, 0, 0.5) samples 1 and 2 tie
    assert not K.idw_one(it.X_, it._Yflat, np.array([0.0, 0.0, 3.0]), 2, K.MODE_BRUTE,
                         it.exact_tol, out)
    assert K.idw_one(it.X_, it._Yflat, np.array([0.1, 0.0, 0.0]), 2, K.MODE_BRUTE,
                     it.exact_tol, out)
    np.testing.assert_array_equal(out, it.predict_one(np.array([0.1, 0.0, 0.0])))


def test_dot_mv_is_numpys_dot():
    rng = np.random.default_rng(1)
    for r, c in [(1, 1), (1, 5), (4, 1), (3, 2), (5, 5)]:
        for _ in range(300):
            A = rng.normal(size=(r, c))
            x = rng.normal(size=c)
            np.testing.assert_array_equal(K._dot_mv(A, x), np.dot(A, x))


def test_bpp_is_boxqp():
    rng = np.random.default_rng(2)
    qp = BoxQP(6, alpha=0.984, beta=0.014, gamma=0.002)
    n = 0
    for _ in range(400):
        R = rng.normal(size=(3, 6)) * 10.0 ** rng.uniform(-2, 1)
        v = rng.normal(size=3) * rng.uniform(0, 3)
        up = np.clip(rng.normal(0.5, 0.6, size=6), 0, 1)
        ref = qp.solve(R, v, up)
        H = np.dot(R.T, R) * qp.alpha
        H.flat[::7] += qp._c
        gneg = np.array([a * qp.alpha + qp.gamma * b for a, b in zip(np.dot(R.T, v), up)])
        scale = max(float(np.abs(H).max()), 1e-300)
        W = np.array([-1 if x <= 0 else (1 if x >= 1 else 0) for x in up], dtype=np.int64)
        u = np.empty(6)
        if K.bpp_pd(H, gneg, qp.lo, qp.hi, W, 1e-12 * scale * qp._span, qp._tol_u, u):
            np.testing.assert_array_equal(u, ref)
            n += 1
    assert n >= 390


def test_reachable_centre_is_the_exhaustive_search():
    from scipy.spatial import cKDTree

    def exhaustive(q, near, radius, axes, n_candidates=2000, n_ring=120):
        tree = cKDTree(q)
        _, idx = tree.query(near, k=min(n_candidates, len(q)))
        cand = q[np.atleast_1d(idx)]
        th = np.linspace(0.0, 2.0 * np.pi, n_ring, endpoint=False)
        ring = np.zeros((n_ring, q.shape[1]))
        ring[:, axes[0]] = radius * np.cos(th)
        ring[:, axes[1]] = radius * np.sin(th)
        d, _ = tree.query((cand[:, None, :] + ring[None]).reshape(-1, q.shape[1]))
        return cand[int(np.argmin(d.reshape(len(cand), n_ring).max(axis=1)))]

    rng = np.random.default_rng(0)
    for t in range(12):
        q = rng.normal(size=(int(rng.integers(50, 3000)), 3)) * [0.05, 0.014, 0.03]
        if t % 3 == 0:
            q = np.round(q, 3)  # ties between candidates
        near = np.median(q, axis=0)
        r = 0.0075 * rng.uniform(0.5, 2.0)
        axes = [(0, 1), (0, 2), (1, 2)][t % 3]
        np.testing.assert_array_equal(_reachable_centre(q, near, r, axes, 2000, 120),
                                      exhaustive(q, near, r, axes))


# -- the semidefinite QP (β + γ ≤ 1e-9·scale) against qp._solve_general ---------------------------
@pytest.fixture
def python_path_events(monkeypatch):
    """Where qp's general path leaves the Gram-matrix pivoting, as a list filled while it runs:
    "lstsq" (np.linalg.lstsq, the SVD), "cap" (_bpp's iteration cap → the primal active set),
    "near-singular" (a face's Gram matrix the kernel does not factorise, _gram_regular)."""
    from motorlab.controllers import qp as Q

    events: list[str] = []
    lstsq, bpp, min_norm = np.linalg.lstsq, Q._bpp, Q._min_norm_lstsq

    def lstsq_(*a, **k):
        events.append("lstsq")
        return lstsq(*a, **k)

    def bpp_(*a, **k):
        u = bpp(*a, **k)
        if u is None:
            events.append("cap")
        return u

    def min_norm_(A, r):
        G = A @ A.T if A.shape[1] >= A.shape[0] else A.T @ A
        if not (np.isfinite(G).all() and SD._gram_regular(np.ascontiguousarray(G))):
            events.append("near-singular")
        return min_norm(A, r)

    monkeypatch.setattr(np.linalg, "lstsq", lstsq_)
    monkeypatch.setattr(Q, "_bpp", bpp_)
    monkeypatch.setattr(Q, "_min_norm_lstsq", min_norm_)
    return events


def _boxes(m, rng):
    yield np.zeros(m), np.ones(m)
    lo = rng.uniform(-0.5, 0.3, size=m)
    yield lo, lo + rng.uniform(0.05, 1.5, size=m)
    yield np.full(m, -1.0), np.full(m, 2.0)


@pytest.mark.parametrize("d", [2, 3])
@pytest.mark.parametrize("weights", [(1.0, 0.0, 0.0), (1.0 - 1e-13, 0.0, 1e-13),
                                     (1.0 - 2e-13, 1e-13, 1e-13)],
                         ids=["beta=gamma=0", "tiny-gamma", "tiny-beta-anchored"])
def test_semidefinite_step_is_solve_general(d, weights, python_path_events):
    """The kernel's QP where BoxQP.solve takes the general path with pd=False, on random R
    (d × 6; rank-deficient: a zero column, two equal columns, rank one), v, u_prev and boxes:
    bit for bit _solve_general's (and BoxQP.solve's) minimiser wherever it does not hand over,
    and it hands over only where the Python path leaves the Gram-matrix pivoting."""
    from motorlab.controllers.qp import _solve_general

    alpha, beta, gamma = weights
    m = 6
    rng = np.random.default_rng(d)
    u = np.empty(m)
    counts = {K.OK: 0, K.FALLBACK: 0, 2: 0}
    for b_i, (lo, hi) in enumerate(_boxes(m, rng)):
        qp = BoxQP(m, alpha=alpha, beta=beta, gamma=gamma, lo=lo, hi=hi)
        for R, v, up in SD.semidefinite_problems(d, m, lo, hi, 300, 100 * d + b_i):
            anchor = lo + (hi - lo) * rng.random(m)
            anchored = int(beta > 0)
            del python_path_events[:]
            st = SD.semidefinite_step(R, v, up, anchor, anchored, alpha, beta, gamma, qp._c, lo,
                                     hi, qp._span, qp._tol_u, u)
            counts[st] += 1
            an = anchor if anchored else None
            ref = qp.solve(R, v, up, anchor=an)
            if st == K.OK:
                assert u.tobytes() == ref.tobytes(), (R, v, up, u, ref)
                gen = _solve_general(R, v, alpha=alpha, beta=beta, gamma=gamma, u_prev=up,
                                     lo=lo, hi=hi, anchor=an)
                assert u.tobytes() == gen.tobytes()
            elif st == K.FALLBACK:
                assert python_path_events, (R, v, up)  # the kernel handed over needlessly
    # (2: β + γ > 1e-9·scale — the tiny weights on the problems with R of scale ~1e-3)
    assert counts[2] <= (0 if beta + gamma == 0 else 0.3) * sum(counts.values()), counts
    assert counts[K.OK] >= 0.4 * (counts[K.OK] + counts[K.FALLBACK]), counts


def test_semidefinite_step_defers_to_the_strictly_convex_path():
    """β + γ above 1e-9·scale: status 2 — BoxQP.solve's strictly convex pivoting, not this."""
    R = np.random.default_rng(0).normal(size=(3, 6))
    st = SD.semidefinite_step(R, np.ones(3), np.full(6, 0.5), np.zeros(6), 0, 0.98, 0.01, 0.01,
                             0.02, np.zeros(6), np.ones(6), 2.0, 2e-13, np.empty(6))
    assert st == 2


@pytest.mark.parametrize("d", [2, 3])
def test_min_norm_lstsq_is_pythons(d, python_path_events):
    """min_norm_lstsq(R[:, F]) against qp._min_norm_lstsq on every face size, with zero and
    negative-zero entries and rank-deficient faces: the same bits where the Gram path is taken,
    a hand-over where the Python path goes on to lstsq (or the Gram matrix is near singular)."""
    from motorlab.controllers.qp import _min_norm_lstsq

    rng = np.random.default_rng(10 + d)
    ok = 0
    for t in range(3000):
        R = rng.normal(size=(d, 6)) * 10.0 ** rng.uniform(-3, 2)
        if t % 3 == 0:
            R[rng.random(R.shape) < 0.2] = 0.0
        if t % 5 == 0:
            R[rng.random(R.shape) < 0.2] *= -0.0
        if t % 7 == 0:
            R[:, 1] = R[:, 0]
        F = sorted(rng.choice(6, int(rng.integers(1, 7)), replace=False).tolist())
        A = R[:, F]  # F-contiguous, as in _bpp_warm's face_solve
        r = rng.normal(size=d) * 10.0 ** rng.uniform(-3, 1)
        x = np.empty(len(F))
        del python_path_events[:]
        ref = _min_norm_lstsq(A, r)
        if SD.min_norm_lstsq(np.ascontiguousarray(A.T), r, x):
            assert x.tobytes() == ref.tobytes(), (A, r)
            ok += 1
        else:
            assert python_path_events, (A, r)
    assert ok >= 2000


def test_matmul_mv_is_numpys_matmul():
    """_matmul_mv(A, x) against numpy's A @ x (matmul's dot, no-BLAS and gemv cases), for the
    layouts the pivoting meets: R[:, B] and R[:, F] (F-contiguous), their transposes, H."""
    rng = np.random.default_rng(3)
    for _ in range(3000):
        d = int(rng.integers(2, 4))
        R = rng.normal(size=(d, 6)) * 10.0 ** rng.uniform(-3, 2)
        R[rng.random(R.shape) < 0.15] = 0.0
        R[rng.random(R.shape) < 0.15] *= -0.0
        F = sorted(rng.choice(6, int(rng.integers(1, 7)), replace=False).tolist())
        A = R[:, F]
        x = rng.normal(size=len(F))
        x[rng.random(len(F)) < 0.3] = 0.0
        y = rng.normal(size=d)
        H = np.ascontiguousarray(R.T @ R)
        u = rng.random(6)
        for M, z in ((A, x), (A.T, y), (np.ascontiguousarray(A), x), (H, u)):
            assert SD._matmul_mv(M, z).tobytes() == (M @ z).tobytes(), (M, z)


def test_solve_or_none_hands_over_on_singular_gram():
    """No LinAlgError out of the kernel (numba would raise it inside compiled code): exactly
    or nearly singular Gram matrices, and non-finite ones, are handed over; a regular one is
    np.linalg.solve's answer."""
    out = np.empty(2)
    b = np.array([1.0, 2.0])
    for G in (np.array([[1.0, 2.0], [2.0, 4.0]]), np.zeros((2, 2)),
              np.array([[1.0, 1.0], [1.0, 1.0 + 1e-13]]), np.array([[1.0, np.nan], [0, 1]]),
              np.array([[np.inf, 0.0], [0.0, 1.0]])):
        assert not SD._solve_or_none(G, b, out)
    with pytest.raises(np.linalg.LinAlgError):
        np.linalg.solve(np.array([[1.0, 2.0], [2.0, 4.0]]), b)
    assert not SD._solve_or_none(np.zeros((1, 1)), np.ones(1), np.empty(1))
    G = np.array([[2.0, 0.3], [0.3, 1.0]])
    assert SD._solve_or_none(G, b, out)
    assert out.tobytes() == np.linalg.solve(G, b).tobytes()
    G3 = np.array([[1.0, 2.0, 3.0], [2.0, 4.0, 6.0], [3.0, 6.0, 9.0]])  # rank one
    assert not SD._solve_or_none(G3, np.ones(3), np.empty(3))


def test_semidefinite_agrees_here():
    """The once-per-process check CompiledLoop.build runs before the kernel solves the
    semidefinite QP (I_SEMIDEF) passes on this machine's BLAS."""
    for d in (2, 3):
        assert SD.semidefinite_agrees(d, 6, np.zeros(6), np.ones(6))


def test_one_process_compiles_the_kernel_at_a_time_and_the_others_carry_on_in_python(tmp_path):
    """While another process holds the kernel's compile lock, a rollout in automatic mode runs
    in Python at once (None: no wait, no second compile of the same code); compiled=True waits
    for the lock, then loads the kernel."""
    import fcntl
    import hashlib
    import os
    import subprocess
    import sys
    import tempfile
    from pathlib import Path

    where = hashlib.sha256(str(Path(K.__file__).resolve()).encode()).hexdigest()[:16]
    lock = Path(tempfile.gettempdir()) / f"motorlab-kernel-{where}.lock"
    code = ("import sys, time; from motorlab.controllers import _compiled as K; "
            "from motorlab.controllers.compiled_loop import _kernel; "
            "t = time.perf_counter(); k = _kernel(K, wait=sys.argv[1] == 'wait'); "
            "print(k is None, round(time.perf_counter() - t, 2))")
    fd = os.open(lock, os.O_CREAT | os.O_RDWR, 0o666)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        out = subprocess.run([sys.executable, "-c", code, "nowait"], capture_output=True, text=True,
                             timeout=120)
        assert out.returncode == 0, out.stderr
        assert out.stdout.split()[0] == "True", out.stdout   # not compiled here: Python this time
        waiter = subprocess.Popen([sys.executable, "-c", code, "wait"], stdout=subprocess.PIPE,
                                  stderr=subprocess.PIPE, text=True)
        import time

        time.sleep(3.0)
        assert waiter.poll() is None   # waiting for the lock
    finally:
        os.close(fd)   # releases the lock
    so, se = waiter.communicate(timeout=300)
    assert waiter.returncode == 0, se
    assert so.split()[0] == "False", so   # the kernel, once the lock was free
