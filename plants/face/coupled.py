"""CoupledFacePlant: the mid-face membrane with overlapping, coupled muscle sheets.

Same 163-node mesh, the same neo-Hookean skin and the same seven muscle names as
:class:`motorlab.plants.face.FacePlant`, with three changes that give the thesis's difficulty (§3.1):

* **Overlapping sheets.** A triangle can carry up to four fibre layers of different muscles:
  the frontalis reaches down over the brow, where it overlaps the corrugator; the orbicularis
  oculi ring (``oom_lower_*``) covers the lower lid *and* the lower part of the upper lid, where
  it overlaps the levator palpebrae (``lps_*``). Overlapping fibres pull the same triangle in
  different directions, so the muscles interact (the pose is not a sum of per-muscle effects).
* **Saturating activation.** The rest length of a fibre is ℓ = 1 − s·g·σ(u) with σ a logistic
  normalised to σ(0) = 0, σ(1) = 1 (steepness κ = ``saturation``, centre u₀ = ``onset``; κ → 0
  is today's linear shift): the pose responds strongly in the middle of the activation range and
  little near u = 1, where the boundary poses of table 3.2 live.
* **A physical solver tolerance.** Newton stops when the largest nodal force residual is below
  ``ftol`` (energy units per atlas unit; μ = 1) and returns that iterate *without* a final step,
  as a tolerance-limited simulator does. Poses are therefore accurate to about ``ftol`` (the
  Hessian's smallest eigenvalue is ≈ 1), and the local search's finite differences see that
  noise. ``last_residual`` / ``residuals`` report the residual of each solve.

Solves are batched: one Newton over a batch of activations assembles all elements of all
samples at once (numpy), with one banded Cholesky per sample. Warm starts come from the full
anchor lattice ({0, 1}^7 by default), solved once per parameter set in a fixed order, or, for
``pose_batch_near``, from the equilibrium and sensitivity at a centre activation (the local
search's current policy) — the same u can then give poses that differ by the solver tolerance
depending on the centre, which is the documented solver noise.
"""
from __future__ import annotations

import itertools
from numbers import Integral, Real
from pathlib import Path

import numpy as np

from motorlab._sklearn import Interval
from motorlab._threads import one_thread as _one_thread
from motorlab.plants.base import ConvergenceError, Equilibria
from motorlab.plants.face.membrane import fibre_law, skin_tangent, skin_terms
from motorlab.plants.face.mesh import MUSCLES
from motorlab.plants.face.newton import BatchedNewton
from motorlab.plants.face.plant import FacePlant
from motorlab.plants.face.sheets import OVERLAPS, coupled_layout  # noqa: F401 (part of this module's API)

_DEFAULTS = dict(shear_modulus=1.0, lame_lambda=2.0, fibre_stiffness=20.0, fibre_exponent=8.0,
                 max_shortening=0.4, muscle_gains=(0.8, 0.8, 1.5, 1.5, 1.5, 1.5, 1.5),
                 lid_tether=0.3, saturation=3.0, ftol=1e-5, anchor_levels=2, max_iter=60)


def _logistic(x):
    return 0.5 * (1.0 + np.tanh(0.5 * np.asarray(x, float)))


class CoupledFacePlant(BatchedNewton, FacePlant):
    """Mid-face membrane with overlapping coupled sheets, saturating activation and a physical
    force tolerance (module docstring; plants/face/README.md, "face_coupled").

    Parameters (beyond :class:`FacePlant`'s shear_modulus, lame_lambda, fibre_stiffness,
    fibre_exponent, max_shortening, muscle_gains, lid_tether, anchor_levels, max_iter)
    ----------
    saturation : float — κ, steepness of the activation curve σ(u) (0 = linear).
    onset : float — u₀, centre of the logistic σ (0 = purely saturating; > 0 a recruitment onset).
    ftol : float — Newton stops when max |nodal force residual| ≤ ftol (no final step).
    """

    _parameter_constraints = {
        **{k: v for k, v in FacePlant._parameter_constraints.items() if k != "xtol"},
        "saturation": [Interval(Real, 0.0, 20.0, closed="both")],
        "onset": [Interval(Real, 0.0, 0.9, closed="both")],
        "ftol": [Interval(Real, 1e-12, 1e-2, closed="both")],
        "anchor_levels": [Interval(Integral, 1, 3, closed="both")],
    }

    def __init__(self, *, shear_modulus: float = 1.0, lame_lambda: float = 2.0,
                 fibre_stiffness: float = 20.0, fibre_exponent: float = 8.0,
                 max_shortening: float = 0.4,
                 muscle_gains: tuple[float, ...] | None = (0.8, 0.8, 1.5, 1.5, 1.5, 1.5, 1.5),
                 lid_tether: float = 0.3, saturation: float = 10.0, onset: float = 0.35,
                 ftol: float = 1e-3, anchor_levels: int = 2, max_iter: int = 60):
        self.shear_modulus = shear_modulus
        self.lame_lambda = lame_lambda
        self.fibre_stiffness = fibre_stiffness
        self.fibre_exponent = fibre_exponent
        self.max_shortening = max_shortening
        self.muscle_gains = muscle_gains
        self.lid_tether = lid_tether
        self.saturation = saturation
        self.onset = onset
        self.ftol = ftol
        self.anchor_levels = anchor_levels
        self.max_iter = max_iter

    #: FacePlant's Newton step tolerance: not a parameter here (``ftol`` decides convergence)
    xtol = 1e-10

    def _build(self) -> None:
        super()._build()
        self.last_residual = float("nan")

    # -- set-up ------------------------------------------------------------------------------
    def _setup(self) -> None:
        super()._setup()
        mus, fib = coupled_layout(self.mesh)
        self.fibre_layers, self.fibre_dirs = mus, fib          # (K, T), (K, T, 2)
        self._layer_has = mus >= 0
        self._layer_m = np.where(mus >= 0, mus, 0)
        self._gain = self._shorten.copy()                      # s·g per muscle (7,)
        # per fibre layer, the constants of _terms_b: triangles, directions (and their two
        # components), muscles, gains s·g of those muscles, areas, a ⊗ a
        self._layer_data = []
        for k in range(mus.shape[0]):
            tk = np.flatnonzero(self._layer_has[k])
            if len(tk) == 0:
                continue
            a = self._layer_dirs_k(k)[tk]
            m = self._layer_m[k, tk]
            self._layer_data.append((tk, a, a[:, 0].copy(), a[:, 1].copy(), m, self._gain[m][None],
                                     self._area[tk][None], a[:, :, None] * a[:, None, :]))
        self._area_tiles: dict[int, np.ndarray] = {}
        self._scatter_cache: dict[tuple[str, int], tuple[np.ndarray, np.ndarray]] = {}

    def sheet_triangles(self, k: int) -> np.ndarray:
        """Triangles carrying a fibre layer of muscle k."""
        return np.flatnonzero((self.fibre_layers == k).any(axis=0))

    def sheet_nodes(self, k: int) -> np.ndarray:
        return np.unique(self.mesh.tris[self.sheet_triangles(k)])

    # -- activation ----------------------------------------------------------------------------
    def _sat(self, u: np.ndarray) -> np.ndarray:
        """σ(u) = (L(κ(u − u₀)) − L(−κu₀)) / (L(κ(1 − u₀)) − L(−κu₀)), L the logistic: σ(0) = 0,
        σ(1) = 1; u₀ = 0 is a saturating curve (∝ tanh(κu/2)), u₀ > 0 adds a recruitment onset
        (sigmoid); κ = 0 is linear."""
        k, u0 = self.saturation, self.onset
        if k == 0.0:
            return u
        lo, hi = _logistic(-k * u0), _logistic(k * (1.0 - u0))
        return (_logistic(k * (u - u0)) - lo) / (hi - lo)

    def _dsat(self, u: np.ndarray) -> np.ndarray:
        k, u0 = self.saturation, self.onset
        if k == 0.0:
            return np.ones_like(u)
        lo, hi = _logistic(-k * u0), _logistic(k * (1.0 - u0))
        L = _logistic(k * (u - u0))
        return k * L * (1.0 - L) / (hi - lo)

    # -- batched energy terms ------------------------------------------------------------------
    def _F(self, Z: np.ndarray) -> np.ndarray:
        B = len(Z)
        X = np.broadcast_to(self._x_rest, (B, len(self._x_rest))).copy()
        X[:, self.free_dofs] = Z
        xe = X[:, self._edof]                                   # (B, T, 6)
        return (self._G[None] @ xe[..., None])[..., 0]          # (B, T, 4)

    def _terms_b(self, Z: np.ndarray, U: np.ndarray, order: int, tangent_only: bool = False):
        """Per-sample energies (B,), stresses P (B, T, 4), tangents C (B, T, 4, 4).

        ``tangent_only`` (with order 2): C alone, ``(None, None, C)`` — the same arithmetic for
        C (bit for bit: every C entry is computed from the same values by the same operations
        in the same order), without the energies and stresses; Newton needs the tangent only
        where it takes another step."""
        B, T = len(Z), len(self.mesh.tris)
        F = self._F(Z)
        Ff = F.reshape(B * T, 4)
        # the skin alone (element_terms without fibres: its fibre terms are exact zeros)
        if tangent_only:
            W, P, C = None, None, skin_tangent(Ff, self._area_b(B), self.shear_modulus,
                                               self.lame_lambda)
        else:
            W, P, C = skin_terms(Ff, self._area_b(B), self.shear_modulus, self.lame_lambda, order)
        sat = self._sat(U)                                      # (B, 7)
        kf, c = self.fibre_stiffness, self.fibre_exponent
        Wt = None if W is None else W.reshape(B, T)
        for tk, a, a0, a1, m, gm, Ar, aa in self._layer_data:
            Fk = F[:, tk]                                       # (B, n, 4)
            v = np.stack([Fk[..., 0] * a0 + Fk[..., 1] * a1,
                          Fk[..., 2] * a0 + Fk[..., 3] * a1], axis=-1)
            lf = np.sqrt((v * v).sum(-1))
            rest = 1.0 - gm * sat[:, m]
            e = np.maximum(lf - rest, 0.0)
            if c == 0.0:
                psi, dpsi, d2psi = fibre_law(e, c)
            else:                        # fibre_law's values; exp(c e) only for the tangent
                ce = c * e
                em = np.expm1(ce)
                psi = None if tangent_only else (em - ce) / c ** 2
                dpsi = em / c
                d2psi = np.exp(ce) if order >= 2 else None
            if not tangent_only:
                Wf = kf * psi * Ar
                Wt[:, tk] += Wf
            if order >= 1:
                lfs = np.where(lf > 0, lf, 1.0)
                n = v / lfs[..., None]
                dl = (n[..., :, None] * a[None, :, None, :]).reshape(B, len(tk), 4)
                if not tangent_only:
                    Pt = P.reshape(B, T, 4)
                    Pt[:, tk] += (kf * dpsi * Ar)[..., None] * dl
                if order >= 2:
                    act = (e > 0).astype(float)
                    proj = (np.eye(2) - n[..., :, None] * n[..., None, :]) / lfs[..., None, None]
                    d2l = (proj[..., :, None, :, None] * aa[None, :, None, :, None, :]).reshape(
                        B, len(tk), 4, 4)
                    Ct = C.reshape(B, T, 4, 4)
                    Ct[:, tk] += (kf * Ar)[..., None, None] * (
                        (act * d2psi)[..., None, None] * dl[..., :, None] * dl[..., None, :]
                        + dpsi[..., None, None] * d2l)
        if tangent_only:
            return None, None, C.reshape(B, T, 4, 4)
        E = Wt.sum(axis=1) + self._tether_b(Z)
        return E, (None if P is None else P.reshape(B, T, 4)), (None if C is None else C.reshape(B, T, 4, 4))

    def _tangent_b(self, Z: np.ndarray, U: np.ndarray) -> np.ndarray:
        """Tangents C (B, T, 4, 4): ``_terms_b(Z, U, 2)[2]`` bit for bit, at about two thirds
        of its cost."""
        return self._terms_b(Z, U, 2, tangent_only=True)[2]

    def _area_b(self, B: int) -> np.ndarray:
        """The rest areas tiled B times (cached: the batch sizes repeat)."""
        a = self._area_tiles.get(B)
        if a is None:
            if len(self._area_tiles) > 64:
                self._area_tiles.clear()
            a = self._area_tiles[B] = np.tile(self._area, B)
        return a

    def _layer_dirs_k(self, k: int) -> np.ndarray:
        return self.fibre_dirs[k]

    def _tether_b(self, Z: np.ndarray) -> np.ndarray:
        if self.lid_tether == 0.0:
            return np.zeros(len(Z))
        d = Z[:, self._tether_dofs] - self._z_rest[self._tether_dofs]
        return 0.5 * self.lid_tether * (d * d).sum(axis=1)

    def _scatter(self, B: int, kind: str) -> tuple[np.ndarray, np.ndarray]:
        """Flat gather and bin indices for a batch of B: the kept entries of the element
        gradients (``kind="g"``, (B, T·6) → (B, n_free)) or Hessians (``"h"``, (B, T·36) →
        (B, nnz)). The gather is ``X[:, keep].ravel()`` as one flat ``take`` (a boolean mask
        on axis 1 gives a transposed copy that ``ravel`` copies again): the same values in the
        same order, so ``np.bincount`` sums them in the same order (bit-identical; cached, the
        batch sizes repeat)."""
        key = (kind, B)
        hit = self._scatter_cache.get(key)
        if hit is None:
            keep, inv, width = ((self._g_keep, self._g_idx, self._nf) if kind == "g"
                                else (self._h_keep, self._h_inv, self._nnz))
            pos = np.flatnonzero(keep)
            gather = (pos[None] + len(keep) * np.arange(B)[:, None]).ravel()
            bins = (inv[None] + width * np.arange(B)[:, None]).ravel()
            if len(self._scatter_cache) > 128:
                self._scatter_cache.clear()
            hit = self._scatter_cache[key] = (gather, bins)
        return hit

    def _grad_b(self, Z: np.ndarray, P: np.ndarray) -> np.ndarray:
        B, nf = len(Z), self._nf
        ge = (self._GT[None] @ P[..., None])[..., 0].reshape(-1)         # (B·T·6,)
        gather, bins = self._scatter(B, "g")
        g = np.bincount(bins, weights=ge[gather], minlength=B * nf).reshape(B, nf)
        if self.lid_tether != 0.0:
            t = self._tether_dofs
            g[:, t] += self.lid_tether * (Z[:, t] - self._z_rest[t])
        return g

    def _hess_b(self, C: np.ndarray) -> np.ndarray:
        B = len(C)
        He = (self._GT[None] @ C @ self._G[None]).reshape(-1)           # (B·T·36,)
        gather, bins = self._scatter(B, "h")
        data = np.bincount(bins, weights=He[gather], minlength=B * self._nnz).reshape(B, self._nnz)
        if self.lid_tether != 0.0:
            data[:, self._diag_pos[self._tether_dofs]] += self.lid_tether
        return data

    # single-sample views used by FacePlant's public energy/gradient/hessian
    def _terms(self, z, u, order):
        raise NotImplementedError   # not used: energy/gradient/hessian are overridden below

    def energy(self, z, u) -> float:
        return float(self._terms_b(np.asarray(z, float)[None], self._check(u)[None], 0)[0][0])

    def gradient(self, z, u) -> np.ndarray:
        z = np.asarray(z, float)[None]
        _, P, _ = self._terms_b(z, self._check(u)[None], 1)
        return self._grad_b(z, P)[0]

    def hessian(self, z, u):
        from scipy.sparse import csr_matrix

        _, _, C = self._terms_b(np.asarray(z, float)[None], self._check(u)[None], 2)
        return csr_matrix((self._hess_b(C)[0], self._pat_c, self._indptr), shape=(self._nf, self._nf))

    def _sensitivity_b(self, Z: np.ndarray, U: np.ndarray, return_factors: bool = False):
        """dz/du (B, n_free, 7) at equilibria Z (implicit function theorem)."""
        B, T = len(Z), len(self.mesh.tris)
        C = self._tangent_b(Z, U)
        cbs = self._factor_b(self._hess_b(C))
        F = self._F(Z)
        dsat = self._dsat(U)
        sat = self._sat(U)
        kf, c = self.fibre_stiffness, self.fibre_exponent
        dPm = np.zeros((len(MUSCLES), B, T, 4))
        for k in range(self.fibre_layers.shape[0]):
            tk = np.flatnonzero(self._layer_has[k])
            if len(tk) == 0:
                continue
            a = self.fibre_dirs[k][tk]
            Fk = F[:, tk]
            v = np.stack([Fk[..., 0] * a[:, 0] + Fk[..., 1] * a[:, 1],
                          Fk[..., 2] * a[:, 0] + Fk[..., 3] * a[:, 1]], axis=-1)
            lf = np.sqrt((v * v).sum(-1))
            m = self._layer_m[k, tk]
            rest = 1.0 - self._gain[m][None] * sat[:, m]
            e = lf - rest
            # right derivative (u only tightens fibres): a fibre exactly at its threshold counts
            d2psi = np.where(e > -1e-12, fibre_law(np.maximum(e, 0.0), c)[2], 0.0)
            n = v / np.where(lf > 0, lf, 1.0)[..., None]
            dl = (n[..., :, None] * a[None, :, None, :]).reshape(B, len(tk), 4)
            # ∂P/∂u_m = k_f ψ''(e) · s_m σ'(u_m) · n⊗a · area
            w = kf * d2psi * self._gain[m][None] * dsat[:, m] * self._area[tk][None]
            for mm in np.unique(m):
                sel = m == mm
                dPm[mm][:, tk[sel]] += w[:, sel, None] * dl[:, sel]
        S = np.empty((B, self._nf, len(MUSCLES)))
        # (evaluated at z_rest so that the tether term, which does not depend on u, vanishes)
        G = np.stack([self._grad_b(np.broadcast_to(self._z_rest, Z.shape), dPm[mm])
                      for mm in range(len(MUSCLES))], axis=1)          # (B, 7, n_free)
        for b in range(B):
            S[b] = -self._solve_many(cbs[b], G[b]).T
        return (S, cbs) if return_factors else S

    # -- anchors -------------------------------------------------------------------------------
    def _fill_anchors(self) -> None:
        """Solve the whole lattice {0, 1/(L−1), …, 1}^7 once, level by level (a key's parent
        lowers its last non-zero level by one), in a fixed order: the warm starts never depend
        on which poses were asked for first."""
        if self._anchors.get("complete"):
            return
        L = self.anchor_levels
        keys = sorted(itertools.product(range(L), repeat=len(MUSCLES)), key=lambda k: (sum(k), k))
        root = (0,) * len(MUSCLES)
        z0 = self._z_rest[None]
        self._anchors[root] = (self._z_rest.copy(),
                               self._sensitivity_b(z0, np.zeros((1, len(MUSCLES))))[0])
        by_level: dict[int, list] = {}
        for k in keys[1:]:
            by_level.setdefault(sum(k), []).append(k)
        for lev in sorted(by_level):
            ks = by_level[lev]
            A = np.array(ks, float) / max(L - 1, 1)
            Z0 = []
            for k, a in zip(ks, A):
                nz = [i for i, v in enumerate(k) if v > 0]
                parent = list(k)
                parent[nz[-1]] -= 1
                zp, Sp = self._anchors[tuple(parent)]
                Z0.append(zp + Sp @ (a - np.asarray(parent, float) / max(L - 1, 1)))
            Z, _, _ = self._newton_b(A, np.array(Z0))
            S = self._sensitivity_b(Z, A)
            for i, k in enumerate(ks):
                self._anchors[k] = (Z[i], S[i])
        self._anchors["complete"] = True

    def _starts(self, U: np.ndarray) -> np.ndarray:
        self._fill_anchors()
        L = self.anchor_levels
        K = np.rint(U * (L - 1)).astype(int) if L > 1 else np.zeros_like(U, dtype=int)
        Z0 = np.empty((len(U), self._nf))
        for i, (k, u) in enumerate(zip(K, U)):
            za, S = self._anchors[tuple(int(v) for v in k)]
            Z0[i] = za + S @ (u - k / max(L - 1, 1))
        return Z0

    # -- public API ----------------------------------------------------------------------------
    def _check_batch(self, U) -> np.ndarray:
        U = np.atleast_2d(np.asarray(U, dtype=float))
        if U.ndim != 2 or U.shape[1] != len(MUSCLES):
            raise ValueError(f"activations must have shape (n, {len(MUSCLES)}), got {U.shape}")
        if not np.all(np.isfinite(U)):
            raise ValueError("activation must be finite")
        return np.clip(U, 0.0, 1.0)

    def _solve_batch(self, U: np.ndarray, Z0: np.ndarray | None = None, chunk: int = 64):
        # thousands of tiny stacked matmuls / banded solves: BLAS threads only oversubscribe
        with _one_thread():
            return self._solve_batch_(U, Z0, chunk)

    def _solve_batch_(self, U: np.ndarray, Z0: np.ndarray | None, chunk: int):
        n = len(U)
        Q = np.empty((n, 2 * self.n_nodes))
        steps = np.zeros(n, np.int64)
        res = np.zeros(n)
        for i in range(0, n, chunk):
            Ui = U[i:i + chunk]
            Zs = self._starts(Ui) if Z0 is None else Z0[i:i + chunk]
            Z, it, r = self._newton_b(Ui, Zs)
            X = np.broadcast_to(self._x_rest, (len(Z), len(self._x_rest))).copy()
            X[:, self.free_dofs] = Z
            Q[i:i + len(Z)], steps[i:i + len(Z)], res[i:i + len(Z)] = X, it, r
        if not np.all(np.isfinite(Q)):
            raise ConvergenceError("face solve produced non-finite positions")
        self.residuals = res
        self.last_residual = float(res[-1]) if n else float("nan")
        return Q, steps, res

    def _solve_pose(self, u: np.ndarray) -> tuple[np.ndarray, int]:
        Q, steps, _ = self._solve_batch(u[None])
        return Q[0].reshape(self.n_nodes, 2), int(steps[0])

    def settle_batch(self, U: np.ndarray, progress=None) -> Equilibria:
        U = self._check_batch(U)
        Q, steps, _ = self._solve_batch(U)
        if progress is not None:
            progress(len(U))
        return Equilibria(q=Q, converged=np.ones(len(U), bool), steps=steps)

    def pose_batch_near(self, W: np.ndarray, center: np.ndarray) -> np.ndarray:
        """Equilibria (n, 163, 2) of activations W (n, 7) warm-started from the equilibrium and
        sensitivity at ``center`` (7,) — the local search's perturbations around its policy."""
        W = self._check_batch(W)
        c = self._check(center)
        with _one_thread():
            if self._center is None or not np.array_equal(self._center[0], c):
                hit = None
                if self._last is not None:        # the centre is usually the accepted candidate
                    rows = np.flatnonzero((self._last[0] == c[None]).all(axis=1))
                    hit = self._last[1][rows[0]] if len(rows) else None
                if hit is not None:
                    zc = hit
                elif self._center is None:        # first centre: from the anchor lattice
                    zc = self._solve_batch_(c[None], None, 64)[0][0][self.free_dofs]
                else:                             # a new centre: from the previous one
                    c0, z0, S0, _ = self._center
                    zc = self._solve_batch_(c[None], (z0 + S0 @ (c - c0))[None], 64)[0][0][self.free_dofs]
                S, cbs = self._sensitivity_b(zc[None], c[None], return_factors=True)
                self._center = (c.copy(), zc, S[0], cbs[0])
            _, zc, Sc, cb = self._center
            Z0 = zc[None] + (W - c[None]) @ Sc.T
            Z, _, res = self._chord_b(W, Z0, cb)
        self._last = (W.copy(), Z)
        self.residuals = res
        self.last_residual = float(res[-1])
        X = np.broadcast_to(self._x_rest, (len(Z), len(self._x_rest))).copy()
        X[:, self.free_dofs] = Z
        return X.reshape(len(W), self.n_nodes, 2)

    def reset(self) -> None:
        """Back to the rest pose; also forgets the warm-start centre of ``pose_batch_near`` (a
        search case starts from a fresh simulator)."""
        super().reset()
        self._center = None
        self._last = None

    def residual(self, pose: np.ndarray, u: np.ndarray) -> float:
        """max |nodal force residual| of a pose (163, 2) under activation u."""
        z = np.asarray(pose, float).ravel()[self.free_dofs]
        return float(np.abs(self.gradient(z, u)).max())

    def model_files(self) -> list[Path]:
        return super().model_files() + [Path(__file__)]

    @classmethod
    def check_config(cls, **params) -> tuple[tuple[str, ...], list[Path]]:
        import inspect

        from motorlab._sklearn import validate_parameter_constraints

        inspect.signature(cls).bind(**params)
        validate_parameter_constraints(cls._parameter_constraints, params, caller_name=cls.__name__)
        gains = params.get("muscle_gains", _DEFAULTS["muscle_gains"])
        if gains is not None and len(gains) != len(MUSCLES):
            raise ValueError(f"muscle_gains must have {len(MUSCLES)} entries, got {len(gains)}")
        here = Path(__file__)
        return MUSCLES, [here.with_name("mesh.py"), here.with_name("membrane.py"), here]
