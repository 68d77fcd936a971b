"""FacePlant: the quasistatic mid-face membrane as a Plant (thesis §3.1).

``pose(u)`` minimises the membrane energy (plants/face/membrane.py) over the free node
coordinates with Newton's method: analytic gradient, sparse Hessian assembled on a fixed CSR
pattern, factorised by a banded Cholesky after a reverse Cuthill–McKee reordering (the Cholesky
doubles as the positive-definiteness test: a failed factorisation adds a growing diagonal shift),
Armijo backtracking that also rejects inverted triangles.

Determinism. The warm start never depends on call history: activation space is covered by a
lattice of *anchors* ({0, 1/(L−1), …, 1}^7 with L = ``anchor_levels``); the first time an anchor is
needed its equilibrium is solved cold from the rest pose and stored together with its sensitivity
dx/du (one extra banded solve). A query u starts from ``x(a) + dx/du(a)·(u − a)`` at its nearest
anchor a. So the same u always runs the same arithmetic and returns bit-identical poses, whatever
was solved before; caching only saves time.
"""
from __future__ import annotations

from numbers import Integral, Real
from pathlib import Path

import numpy as np
from scipy.linalg import LinAlgError, cho_solve_banded, cholesky_banded
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import reverse_cuthill_mckee
from sklearn.base import BaseEstimator

from motorlab._component import BuiltOnFirstUse
from motorlab._sklearn import Interval
from motorlab._threads import one_thread
from motorlab.plants.base import ConvergenceError, Equilibria
from motorlab.plants.face.membrane import element_operators, element_terms, fibre_law
from motorlab.plants.face.mesh import MUSCLES, FaceMesh, build_face_mesh

#: parameters → anchor lattice solutions, shared by equal FacePlants (a few parameter sets kept)
_ANCHOR_CACHE: dict[tuple, dict[tuple[int, ...], tuple[np.ndarray, np.ndarray]]] = {}
_ANCHOR_CACHE_MAX = 4


def _shared_anchors(params: dict) -> dict[tuple[int, ...], tuple[np.ndarray, np.ndarray]]:
    key = tuple((k, tuple(v) if isinstance(v, (list, tuple, np.ndarray)) else v)
                for k, v in sorted(params.items()))
    if key not in _ANCHOR_CACHE:
        if len(_ANCHOR_CACHE) >= _ANCHOR_CACHE_MAX:
            _ANCHOR_CACHE.pop(next(iter(_ANCHOR_CACHE)))
        _ANCHOR_CACHE[key] = {}
    return _ANCHOR_CACHE[key]


class FacePlant(BuiltOnFirstUse, BaseEstimator):
    """Quasistatic hyperelastic mid-face membrane, 163 nodes, 7 muscles (no dynamics).

    Parameters
    ----------
    shear_modulus : float — neo-Hookean μ (energy per unit rest area; the unit of stress).
    lame_lambda : float — neo-Hookean λ (areal compressibility), same units as μ.
    fibre_stiffness : float — k_f of the tension-only muscle fibres, in units of μ.
    fibre_exponent : float — c of the exponential passive fibre curve (0 = linear spring).
    max_shortening : float — fibre rest length at full activation is 1 − max_shortening.
    muscle_gains : tuple of 7 floats or None — per-muscle multiplier of max_shortening
        (order of ``muscles``); None = all ones.
    lid_tether : float — stiffness of zero-length springs holding the free eyelid-margin nodes
        to their rest positions (the globe and tarsal/levator attachments that keep the lid
        margin from simply following the brow); energy units per atlas unit².
    anchor_levels : int — warm-start lattice levels per muscle (1 = rest pose only).
    max_iter : int — Newton iteration cap per solve (ConvergenceError beyond it).
    xtol : float — converged when a full Newton step is below xtol (atlas units, ∞-norm).
    """

    _parameter_constraints = {
        "shear_modulus": [Interval(Real, 1e-6, 1e6, closed="both")],
        "lame_lambda": [Interval(Real, 0.0, 1e6, closed="both")],
        "fibre_stiffness": [Interval(Real, 0.0, 1e6, closed="both")],
        "fibre_exponent": [Interval(Real, 0.0, 50.0, closed="both")],
        "max_shortening": [Interval(Real, 0.0, 0.9, closed="both")],
        "muscle_gains": ["array-like", None],
        "lid_tether": [Interval(Real, 0.0, 1e3, closed="both")],
        "anchor_levels": [Interval(Integral, 1, 5, closed="both")],
        "max_iter": [Interval(Integral, 1, 500, closed="both")],
        "xtol": [Interval(Real, 1e-15, 1e-3, closed="both")],
    }

    timestep: float = 0.0

    def __init__(self, *, shear_modulus: float = 1.0, lame_lambda: float = 2.0,
                 fibre_stiffness: float = 20.0, fibre_exponent: float = 8.0,
                 max_shortening: float = 0.4,
                 muscle_gains: tuple[float, ...] | None = (0.8, 0.8, 1.5, 1.5, 1.5, 1.5, 1.5),
                 lid_tether: float = 0.3, anchor_levels: int = 3,
                 max_iter: int = 60, xtol: float = 1e-10):
        self.shear_modulus = shear_modulus
        self.lame_lambda = lame_lambda
        self.fibre_stiffness = fibre_stiffness
        self.fibre_exponent = fibre_exponent
        self.max_shortening = max_shortening
        self.muscle_gains = muscle_gains
        self.lid_tether = lid_tether
        self.anchor_levels = anchor_levels
        self.max_iter = max_iter
        self.xtol = xtol

    def _build(self) -> None:
        """Check the parameters, build the mesh and its operators (on first use; see
        :mod:`motorlab._component`)."""
        self._validate_params()   # _parameter_constraints (raises naming the parameter)
        muscle_gains, max_shortening = self.muscle_gains, self.max_shortening
        self.mesh: FaceMesh = build_face_mesh()
        self.muscles: tuple[str, ...] = MUSCLES
        n = len(self.mesh.nodes)
        self.n_nodes = n
        self.config_names: tuple[str, ...] = tuple(
            f"{c}{i}" for i in range(n) for c in ("x", "y"))
        gains = np.ones(len(MUSCLES)) if muscle_gains is None else np.asarray(muscle_gains, float)
        if gains.shape != (len(MUSCLES),):
            raise ValueError(f"muscle_gains must have {len(MUSCLES)} entries, got {gains.shape}")
        self._shorten = max_shortening * gains            # (7,)
        self._setup()
        # Anchors are a fixed function of the parameters: instances with the same parameters
        # (one per pipeline stage) share them, so the lattice is solved once per process.
        self._anchors = _shared_anchors(self.get_params())
        self.reset()

    # -- set-up ------------------------------------------------------------------------------
    def _setup(self) -> None:
        m = self.mesh
        self._area, self._G = element_operators(m.nodes, m.tris)
        self._GT = np.ascontiguousarray(self._G.transpose(0, 2, 1))
        self._x_rest = m.nodes.ravel().copy()
        fixed_dof = np.repeat(m.fixed, 2)
        self.free_dofs = np.flatnonzero(~fixed_dof)
        nf = len(self.free_dofs)
        self._nf = nf
        g2f = -np.ones(2 * self.n_nodes, int)
        g2f[self.free_dofs] = np.arange(nf)
        edof = np.stack([2 * m.tris[:, k] + c for k in range(3) for c in range(2)], axis=1)
        self._edof = edof                                          # (T, 6)
        fe = g2f[edof]                                             # free index or −1
        self._g_keep = fe.ravel() >= 0
        self._g_idx = fe.ravel()[self._g_keep]
        r = np.repeat(fe[:, :, None], 6, axis=2).ravel()
        c = np.repeat(fe[:, None, :], 6, axis=1).ravel()
        self._h_keep = (r >= 0) & (c >= 0)
        key = r[self._h_keep] * nf + c[self._h_keep]
        ukey, self._h_inv = np.unique(key, return_inverse=True)
        self._nnz = len(ukey)
        self._pat_r, self._pat_c = ukey // nf, ukey % nf
        # CSR structure (row-major unique keys are already sorted by row, then column)
        self._indptr = np.searchsorted(self._pat_r, np.arange(nf + 1))
        pattern = csr_matrix((np.ones(self._nnz), self._pat_c, self._indptr), shape=(nf, nf))
        perm = reverse_cuthill_mckee(pattern, symmetric_mode=True).astype(int)
        iperm = np.empty(nf, int)
        iperm[perm] = np.arange(nf)
        self._perm, self._iperm = perm, iperm
        pr, pc = iperm[self._pat_r], iperm[self._pat_c]
        upper = pr <= pc
        self._band = int(np.max(pc[upper] - pr[upper]))
        self._b_sel = np.flatnonzero(upper)
        self._b_row = self._band + pr[upper] - pc[upper]
        self._b_col = pc[upper]
        tm = m.tri_muscle
        self._has_fibre = tm >= 0
        self._tri_muscle = np.where(tm >= 0, tm, 0)
        self._muscle_tris = [np.flatnonzero(tm == k) for k in range(len(MUSCLES))]
        self._z_rest = self._x_rest[self.free_dofs].copy()
        self._diag_pos = np.flatnonzero(self._pat_r == self._pat_c)   # pattern index of (i, i)
        assert len(self._diag_pos) == nf
        rim = np.zeros(self.n_nodes, bool)
        rim[m.rim] = True
        self._tether_dofs = g2f[np.flatnonzero(np.repeat(rim & ~m.fixed, 2))]

    # -- energy ------------------------------------------------------------------------------
    def _full(self, z: np.ndarray) -> np.ndarray:
        x = self._x_rest.copy()
        x[self.free_dofs] = z
        return x

    def _rest_len(self, u: np.ndarray) -> np.ndarray:
        return 1.0 - self._shorten[self._tri_muscle] * u[self._tri_muscle]

    def _terms(self, z: np.ndarray, u: np.ndarray, order: int):
        x = self._full(z)
        xe = x[self._edof]                                       # (T, 6)
        F = (self._G @ xe[:, :, None])[:, :, 0]
        return element_terms(F, self._area, self.mesh.fibre, self._has_fibre, self._rest_len(u),
                             self.shear_modulus, self.lame_lambda, self.fibre_stiffness, order,
                             self.fibre_exponent)

    def _tether_energy(self, z: np.ndarray) -> float:
        if self.lid_tether == 0.0:
            return 0.0
        d = z[self._tether_dofs] - self._z_rest[self._tether_dofs]
        return 0.5 * self.lid_tether * float(d @ d)

    def _grad(self, z: np.ndarray, P: np.ndarray) -> np.ndarray:
        g = self._grad_from_P(P)
        if self.lid_tether != 0.0:
            t = self._tether_dofs
            g[t] += self.lid_tether * (z[t] - self._z_rest[t])
        return g

    def energy(self, z: np.ndarray, u: np.ndarray) -> float:
        """Total energy at free coordinates z (n_free,) under activation u (7,)."""
        z = np.asarray(z, float)
        W, _, _ = self._terms(z, self._check(u), 0)
        return float(W.sum()) + self._tether_energy(z)

    def gradient(self, z: np.ndarray, u: np.ndarray) -> np.ndarray:
        """∂E/∂z (n_free,)."""
        z = np.asarray(z, float)
        _, P, _ = self._terms(z, self._check(u), 1)
        return self._grad(z, P)

    def hessian(self, z: np.ndarray, u: np.ndarray) -> csr_matrix:
        """∂²E/∂z² as a scipy.sparse CSR matrix (n_free × n_free)."""
        _, _, C = self._terms(np.asarray(z, float), self._check(u), 2)
        return csr_matrix((self._hess_data(C), self._pat_c, self._indptr),
                          shape=(self._nf, self._nf))

    def _grad_from_P(self, P: np.ndarray) -> np.ndarray:
        ge = (self._GT @ P[:, :, None]).ravel()
        return np.bincount(self._g_idx, weights=ge[self._g_keep], minlength=self._nf)

    def _hess_data(self, C: np.ndarray) -> np.ndarray:
        He = (self._GT @ C @ self._G).ravel()
        data = np.bincount(self._h_inv, weights=He[self._h_keep], minlength=self._nnz)
        if self.lid_tether != 0.0:
            data[self._diag_pos[self._tether_dofs]] += self.lid_tether
        return data

    # -- linear algebra ------------------------------------------------------------------------
    def _factor(self, hdata: np.ndarray):
        """Banded Cholesky of the (RCM-permuted) Hessian; diagonal shift if not positive definite."""
        ab = np.zeros((self._band + 1, self._nf))
        ab[self._b_row, self._b_col] = hdata[self._b_sel]
        diag = ab[self._band].copy()
        shift = 0.0
        for _ in range(12):
            try:
                return cholesky_banded(ab, lower=False, check_finite=False), shift
            except LinAlgError:
                shift = 1e-8 * float(np.max(np.abs(diag))) if shift == 0.0 else shift * 10.0
                ab[self._band] = diag + shift
        raise ConvergenceError("face Newton: Hessian could not be made positive definite")

    def _solve(self, cb: np.ndarray, rhs: np.ndarray) -> np.ndarray:
        zp = cho_solve_banded((cb, False), rhs[self._perm], check_finite=False)
        return zp[self._iperm]

    # -- Newton --------------------------------------------------------------------------------
    def _newton(self, u: np.ndarray, z0: np.ndarray) -> tuple[np.ndarray, int]:
        z = z0.copy()
        W, P, C = self._terms(z, u, 2)
        E = W.sum() + self._tether_energy(z)
        if not np.isfinite(E):
            z = self._x_rest[self.free_dofs].copy()            # fall back to the rest pose
            W, P, C = self._terms(z, u, 2)
            E = W.sum()
        for it in range(1, self.max_iter + 1):
            g = self._grad(z, P)
            cb, _ = self._factor(self._hess_data(C))
            p = -self._solve(cb, g)
            step = float(np.max(np.abs(p)))
            if not np.isfinite(step):
                break
            if step < self.xtol:
                return z + p, it
            slope = float(g @ p)
            alpha = 1.0
            for _ in range(40):
                zn = z + alpha * p
                Wn, Pn, Cn = self._terms(zn, u, 2)
                En = Wn.sum() + self._tether_energy(zn)
                if En <= E + 1e-4 * alpha * slope + 1e-15 * abs(E):
                    break
                alpha *= 0.5
            else:
                break
            z, E, P, C = zn, En, Pn, Cn
        raise ConvergenceError(
            f"face Newton did not converge within max_iter={self.max_iter} iterations for "
            f"u={np.round(u, 6).tolist()} (last step {step:.3g} > xtol={self.xtol:g}); "
            "raise max_iter or reduce max_shortening/fibre_stiffness")

    def _du_sensitivity(self, z: np.ndarray, u: np.ndarray) -> np.ndarray:
        """dz/du (n_free, 7) at an equilibrium z (implicit function theorem)."""
        x = self._full(z)
        F = (self._G @ x[self._edof][:, :, None])[:, :, 0]
        W, P, C = element_terms(F, self._area, self.mesh.fibre, self._has_fibre,
                                self._rest_len(u), self.shear_modulus, self.lame_lambda,
                                self.fibre_stiffness, 2, self.fibre_exponent)
        cb, _ = self._factor(self._hess_data(C))
        # ∂P/∂u_m = k_f ψ''(e) · s_m · 1[e>0] · n⊗a · area on the muscle's triangles
        fib = self.mesh.fibre
        v = np.stack([F[:, 0] * fib[:, 0] + F[:, 1] * fib[:, 1],
                      F[:, 2] * fib[:, 0] + F[:, 3] * fib[:, 1]], axis=1)
        lf = np.linalg.norm(v, axis=1)
        e = np.where(self._has_fibre, lf - self._rest_len(u), 0.0)
        n = v / np.where(lf > 0, lf, 1.0)[:, None]
        dl = np.einsum("ti,tj->tij", n, fib).reshape(-1, 4)
        S = np.zeros((self._nf, len(MUSCLES)))
        for k, tris in enumerate(self._muscle_tris):
            dP = np.zeros_like(P)
            t = tris[e[tris] > 0]
            d2psi = fibre_law(e[t], self.fibre_exponent)[2]
            dP[t] = (self.fibre_stiffness * d2psi * self._shorten[k] * self._area[t])[:, None] * dl[t]
            S[:, k] = -self._solve(cb, self._grad_from_P(dP))
        return S

    def _anchor(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Nearest lattice anchor a of u, its equilibrium z(a) and sensitivity dz/du(a)."""
        L = self.anchor_levels
        key = tuple(int(k) for k in np.rint(u * (L - 1))) if L > 1 else (0,) * len(u)
        za, S = self._anchor_solution(key)
        return np.asarray(key, float) / max(L - 1, 1), za, S

    def _anchor_solution(self, key: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
        # An anchor is solved from its lattice parent (the last non-zero level lowered by one),
        # linearly extrapolated; the root (u = 0) is the rest pose, an exact equilibrium. The
        # chain is a fixed function of the key, so the result does not depend on call order.
        if key not in self._anchors:
            L = self.anchor_levels
            a = np.asarray(key, float) / max(L - 1, 1)
            nz = [i for i, k in enumerate(key) if k > 0]
            if not nz:
                za = self._z_rest.copy()
            else:
                parent = list(key)
                parent[nz[-1]] -= 1
                zp, Sp = self._anchor_solution(tuple(parent))
                ap = np.asarray(parent, float) / max(L - 1, 1)
                za, _ = self._newton(a, zp + Sp @ (a - ap))
            self._anchors[key] = (za, self._du_sensitivity(za, a))
        return self._anchors[key]

    def _solve_pose(self, u: np.ndarray) -> tuple[np.ndarray, int]:
        with one_thread():   # small banded solves: BLAS threads only wait on each other (motorlab/_threads.py)
            a, za, S = self._anchor(u)
            z, iters = self._newton(u, za + S @ (u - a))
        pose = self._full(z).reshape(self.n_nodes, 2)
        if not np.all(np.isfinite(pose)):
            raise ConvergenceError(f"face solve produced non-finite positions for u={u.tolist()}")
        return pose, iters

    # -- public API ----------------------------------------------------------------------------
    def _check(self, u) -> np.ndarray:
        u = np.asarray(u, dtype=float)
        if u.shape != (len(MUSCLES),):
            raise ValueError(f"activation must have shape ({len(MUSCLES)},), got {u.shape}")
        if not np.all(np.isfinite(u)):
            raise ValueError("activation must be finite")
        return np.clip(u, 0.0, 1.0)

    def pose(self, u: np.ndarray) -> np.ndarray:
        """Equilibrium node positions (163, 2) in atlas units for activation u (7,) in [0,1]."""
        return self._solve_pose(self._check(u))[0]

    def pose_batch(self, U: np.ndarray, progress=None) -> np.ndarray:
        """Equilibria (n, 163, 2) for activations U (n, 7)."""
        q = self.settle_batch(U, progress).q
        return q.reshape(len(q), self.n_nodes, 2)

    @property
    def rest_pose(self) -> np.ndarray:
        """Rest node positions (163, 2)."""
        return self.mesh.nodes.copy()

    def activation_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return np.zeros(len(MUSCLES)), np.ones(len(MUSCLES))

    def reset(self) -> None:
        self._x = self._x_rest.copy()

    def get_state(self) -> np.ndarray:
        return self._x.copy()

    def set_state(self, state: np.ndarray) -> None:
        state = np.asarray(state, dtype=float)
        if state.shape != (2 * self.n_nodes,):
            raise ValueError(f"face state must have shape ({2 * self.n_nodes},), got {state.shape}")
        self._x = state.copy()

    def config(self) -> np.ndarray:
        """Current pose flattened (326,) as (x0, y0, x1, y1, …)."""
        return self._x.copy()

    def config_velocity(self) -> np.ndarray:
        return np.zeros(2 * self.n_nodes)

    def step(self, u: np.ndarray, duration: float) -> None:
        """Quasistatic: jump to the equilibrium of u (duration is ignored)."""
        self._x = self.pose(u).ravel()

    def settle(self, u: np.ndarray) -> tuple[np.ndarray, bool, int]:
        """(pose.ravel() (326,), True, Newton iterations); raises ConvergenceError on failure."""
        pose, iters = self._solve_pose(self._check(u))
        self._x = pose.ravel()
        return pose.ravel(), True, iters

    def settle_batch(self, U: np.ndarray, progress=None) -> Equilibria:
        U = np.atleast_2d(np.asarray(U, float))
        q = np.empty((len(U), 2 * self.n_nodes))
        steps = np.zeros(len(U), dtype=np.int64)
        for i, u in enumerate(U):
            pose, steps[i] = self._solve_pose(self._check(u))
            q[i] = pose.ravel()
        if progress is not None:
            progress(len(U))
        return Equilibria(q=q, converged=np.ones(len(U), bool), steps=steps)

    def model_files(self) -> list[Path]:
        return [Path(__file__).with_name("mesh.py"), Path(__file__).with_name("membrane.py")]

    @classmethod
    def check_config(cls, **params) -> tuple[tuple[str, ...], list[Path]]:
        """Plan-time check without building the mesh or solving (:class:`motorlab.plants.base.Plant`):
        (actuator names, model files)."""
        import inspect

        from motorlab._sklearn import validate_parameter_constraints

        inspect.signature(cls).bind(**params)  # TypeError naming an unknown parameter
        validate_parameter_constraints(cls._parameter_constraints, params, caller_name=cls.__name__)
        gains = params.get("muscle_gains", (0.8, 0.8, 1.5, 1.5, 1.5, 1.5, 1.5))
        if gains is not None and len(gains) != len(MUSCLES):
            raise ValueError(f"muscle_gains must have {len(MUSCLES)} entries, got {len(gains)}")
        return MUSCLES, [Path(__file__).with_name("mesh.py"), Path(__file__).with_name("membrane.py")]

