"""The low-level controller's box-constrained QP (thesis eq. 5.2 / 5.3 / 5.4 / 5.7).

    u* = argmin_u  α‖R u − v‖² + β‖u‖² + γ‖u − u_prev‖²    s.t.  lo ≤ u ≤ hi

Two solvers:

* :func:`solve_qp` — the loop solver: block principal pivoting warm-started from the previous
  activation's active set (usually one small linear solve per control step), accepted only
  once the KKT conditions hold; if pivoting hits its iteration cap (possible when β = γ = 0
  makes the Hessian singular), an exact primal active-set method on the box
  (Nocedal & Wright, Alg. 16.3, specialised to bound constraints). Each iteration solves the
  equality-constrained subproblem on the free variables exactly (Cholesky when the free Hessian
  is positive definite, minimum-norm least squares otherwise, so β = γ = 0 with a rank-deficient
  R is handled), takes the longest feasible step, and releases the bound with the most
  negative multiplier once the step vanishes. It terminates in a finite number of iterations
  at a point satisfying the KKT conditions to machine precision — exact, not approximate. It is
  warm-started from the previous activation's active set, which in closed loop usually makes
  it finish in one or two iterations.
  :class:`BoxQP` is the same solver with the weights and bounds fixed (validated once; what
  the controller holds): in the strictly convex case (β + γ > 0) it runs the same pivoting
  with each active set's index bookkeeping precomputed, the face solve through the gufunc
  behind ``np.linalg.solve`` and the KKT check in plain Python — the same answers bit for bit,
  several times faster.
* :func:`solve_qp_cvxpy` / :class:`CvxpyQP` — the reference formulation in cvxpy (stacked
  least squares ‖A u − b‖² with A = [√α R; √β I; √γ I], b = [√α v; 0; √γ u_prev]), solved
  by Clarabel with tight tolerances. Used by the tests and the benchmark.

When the objective is not strictly convex (β = γ = 0 and R rank-deficient on the free set) the
minimiser is not unique; both solvers then return *a* minimiser and agree on the objective.
"""
from __future__ import annotations

import math
from functools import partial

import numpy as np

__all__ = ["solve_qp", "BoxQP", "solve_qp_cvxpy", "CvxpyQP", "qp_objective", "kkt_residual"]  # noqa: F822 (the last two: __getattr__)


def qp_objective(R, v, u, alpha, beta, gamma, u_prev, anchor=None) -> float:
    """Objective value of eq. 5.4 at u (β‖u − anchor‖² with an anchor, else β‖u‖²)."""
    r = R @ u - v
    a = u if anchor is None else u - np.asarray(anchor, dtype=float)
    return float(alpha * r @ r + beta * a @ a + gamma * (u - u_prev) @ (u - u_prev))


def _hessian_gradient(R, v, alpha, beta, gamma, u_prev, anchor=None):
    m = R.shape[1]
    # Objective is ½ uᵀHu + gᵀu + const with H = 2(αRᵀR + (β+γ)I), g = −2(αRᵀv + γ u_prev
    # [+ β u_anchor]); the factor 2 is dropped throughout (same minimiser).
    H = alpha * (R.T @ R)
    H.flat[:: m + 1] += beta + gamma
    g = -(alpha * (R.T @ v) + gamma * u_prev)
    if anchor is not None:
        g = g - beta * np.asarray(anchor, dtype=float)
    return H, g


def kkt_residual(R, v, u, alpha, beta, gamma, u_prev, lo, hi, anchor=None) -> float:
    """Max violation of the KKT conditions at u (0 at the exact solution)."""
    H, g = _hessian_gradient(R, v, alpha, beta, gamma, u_prev, anchor)
    grad = H @ u + g
    at_lo = u <= lo
    at_hi = u >= hi
    free = ~(at_lo | at_hi)
    viol = np.zeros_like(u)
    viol[free] = np.abs(grad[free])
    viol[at_lo] = np.maximum(0.0, -grad[at_lo])
    viol[at_hi] = np.maximum(0.0, grad[at_hi])
    infeas = np.maximum(0.0, np.maximum(lo - u, u - hi))
    return float(max(viol.max(initial=0.0), infeas.max(initial=0.0)))


def solve_qp(R: np.ndarray, v: np.ndarray, *, alpha: float = 1.0, beta: float = 0.0,
             gamma: float = 0.0, u_prev: np.ndarray | None = None,
             lo: np.ndarray | float = 0.0, hi: np.ndarray | float = 1.0,
             warm_start: bool = True, max_iter: int = 100,
             anchor: np.ndarray | None = None) -> np.ndarray:
    """Exact solution of eq. 5.4 (block principal pivoting, primal active-set fallback).

    Parameters
    ----------
    R : (d, m) activation-velocity matrix.
    v : (d,) velocity command.
    alpha, beta, gamma : non-negative blending weights (not required to sum to 1 here).
    u_prev : (m,) previous activation (the γ term's anchor and the warm start); zeros if None.
    lo, hi : (m,) or scalar box bounds, lo ≤ hi.
    warm_start : start pivoting from u_prev's active bounds (see Notes).
    max_iter : safety cap of the fallback; beyond it scipy's BVLS on the stacked form finishes.
    anchor : (m,) or None — the β term's anchor: β‖u − anchor‖² (the equilibrium
        activation u_eq, which pins the null space of R); None = the thesis's β‖u‖².

    Returns
    -------
    u : (m,) minimiser (deterministic; when β = γ = 0 and the minimiser is not unique, the
        one the pivoting path reaches — minimum-norm on its free face).

    Notes
    -----
    1. Block principal pivoting from the partition {at lo, free, at hi} of u_prev (or of the
       clipped unconstrained minimiser): solve each face exactly, flip all KKT violators,
       return once the KKT conditions hold to rounding.
    2. If pivoting does not settle (possible only with a singular Hessian, β = γ = 0), a
       primal active-set method: from a feasible point move to the current face's minimiser
       (or the first bound in the way); when the step vanishes free the bound with the most
       negative multiplier.
    Face minimisers: a linear solve of the free Hessian block when β + γ > 0 (positive
    definite), else minimum-norm least squares on R's free columns (handles rank deficiency).

    This is a thin wrapper: it normalises the arguments and calls :meth:`BoxQP.solve` of a
    cached :class:`BoxQP` for (m, α, β, γ, lo, hi). Loops should hold a :class:`BoxQP`.
    """
    R = np.asarray(R, dtype=float)
    v = np.asarray(v, dtype=float)
    m = R.shape[1]
    lo = np.full(m, lo, dtype=float) if np.ndim(lo) == 0 else np.asarray(lo, dtype=float)
    hi = np.full(m, hi, dtype=float) if np.ndim(hi) == 0 else np.asarray(hi, dtype=float)
    key = (m, float(alpha), float(beta), float(gamma), lo.tobytes(), hi.tobytes(),
           int(max_iter))
    qp = _BOXQP_CACHE.get(key)
    if qp is None:
        if len(_BOXQP_CACHE) >= 64:
            _BOXQP_CACHE.clear()
        qp = _BOXQP_CACHE[key] = BoxQP(m, alpha=alpha, beta=beta, gamma=gamma, lo=lo, hi=hi,
                                       max_iter=max_iter)
    up = None if u_prev is None else np.asarray(u_prev, dtype=float)
    an = None if anchor is None else np.asarray(anchor, dtype=float)
    return qp.solve(R, v, up, warm_start=warm_start, anchor=an)


_BOXQP_CACHE: dict[tuple, "BoxQP"] = {}
_amax = np.maximum.reduce
_isfinite = math.isfinite
try:  # the gufunc behind np.linalg.solve(a, b) for 1-D b: same result, without the wrapper
    from numpy.linalg._umath_linalg import solve1 as _gufunc_solve1

    _solve1 = partial(_gufunc_solve1, signature="dd->d")
    # float64 operands: type resolution picks that same "dd->d" loop, without parsing the
    # signature on every call (what BoxQP's pivoting runs, once H is known to be float64)
    _solve1_f64 = _gufunc_solve1
except ImportError:  # pragma: no cover - numpy without the private module
    _solve1 = _solve1_f64 = np.linalg.solve
_F64 = np.dtype(np.float64)
# np.dot: for the float64 products below (RᵀR with R C-contiguous, matrix·vector with a
# C-contiguous matrix or its transpose) it calls the same BLAS routines with the same
# arguments as the @ operator (syrk, gemv) — identical values, less per-call overhead
_dot = np.dot
_BPP_FAILED, _BPP_NOT_PD = 0, 1  # reasons _bpp_pd gives up (returned instead of an array)


class BoxQP:
    """The loop solver of eq. 5.4 for fixed weights and bounds (what :func:`solve_qp` runs).

    ``BoxQP(m, alpha=…, beta=…, gamma=…, lo=…, hi=…).solve(R, v, u_prev)`` returns exactly
    what ``solve_qp(R, v, alpha=…, …, u_prev=u_prev, lo=…, hi=…)`` returns. Everything that does
    not change between control steps — the weights, bounds and tolerances, and for every
    active set met so far its index gathers and bound values — is validated and built once,
    here; :meth:`solve` does no argument checking (R (d, m), v (d,) and u_prev (m,) float64
    arrays).

    Strictly convex case (β + γ > 0, lo < hi): block principal pivoting (Júdice & Pires 1994)
    warm-started from u_prev's active set, exactly as :func:`_bpp` does it — the same H and g,
    the same face solve H_FF u_F = −g_F − H_FB u_B (the gufunc ``np.linalg.solve`` calls, minus
    its Python wrapper), the same KKT tests and flipping rules — so the same result bit for
    bit. Other cases (β = γ = 0, fixed variables lo = hi, pivoting not settling) go to the
    general path (the previous implementation, unchanged).
    """

    def __init__(self, m: int, *, alpha: float = 1.0, beta: float = 0.0, gamma: float = 0.0,
                 lo: np.ndarray | float = 0.0, hi: np.ndarray | float = 1.0,
                 max_iter: int = 100):
        m = int(m)
        if m < 1:
            raise ValueError(f"BoxQP: m must be ≥ 1, got {m}")
        for name, w in (("alpha", alpha), ("beta", beta), ("gamma", gamma)):
            if not (np.isfinite(w) and w >= 0):
                raise ValueError(f"BoxQP: {name} must be a finite number ≥ 0, got {w!r}")
        lo = np.broadcast_to(np.asarray(lo, dtype=float), (m,)).copy()
        hi = np.broadcast_to(np.asarray(hi, dtype=float), (m,)).copy()
        self.m = m
        self.alpha, self.beta, self.gamma = float(alpha), float(beta), float(gamma)
        self.lo, self.hi = lo, hi
        self.max_iter = int(max_iter)
        self._lo_l, self._hi_l = lo.tolist(), hi.tolist()
        self._c = self.beta + self.gamma
        self._zeros = np.zeros(m)
        self._zeros_l = [0.0] * m
        self._span = 1.0 + float((hi - lo).max())
        self._tol_u = 1e-13 * self._span
        self._box_ok = not bool((lo >= hi).any())
        self._patterns: dict[tuple, tuple] = {}

    def solve(self, R: np.ndarray, v: np.ndarray, u_prev: np.ndarray | None = None, *,
              warm_start: bool = True, anchor: np.ndarray | None = None) -> np.ndarray:
        """Minimiser u (m,) of eq. 5.4 (see :func:`solve_qp`); a new array. ``anchor``
        (m,) float64: β‖u − anchor‖² instead of β‖u‖²."""
        # H = α RᵀR + (β+γ) I and −g = α Rᵀv + γ u_prev (the factor 2 dropped): the same
        # operations as _hessian_gradient, hence bit-for-bit the same values.
        m = self.m
        RT = R.T
        f64 = R.dtype == _F64 and R.flags.c_contiguous  # np.dot ≡ @ (the same BLAS calls)
        H = _dot(RT, R) if f64 else RT @ R
        H *= self.alpha
        Hf = H.reshape(m * m)  # a view
        Hf[:: m + 1] += self._c
        scale = max(float(_amax(np.abs(Hf))), 1e-300)
        if self._box_ok and self._c > 1e-9 * scale:
            lo_l, hi_l = self._lo_l, self._hi_l
            up_l = self._zeros_l if u_prev is None else u_prev.tolist()
            if f64 and v.dtype == _F64 and (u_prev is None or u_prev.dtype == _F64):
                # −g elementwise in Python floats: (Rᵀv)·α + γ·u_prev, the same IEEE operations
                # in the same order as `gneg *= α; gneg += γ * u_prev` (identical values)
                alpha, gamma = self.alpha, self.gamma
                gl = [a * alpha + gamma * b for a, b in zip(_dot(RT, v).tolist(), up_l)]
                if anchor is not None:
                    beta = self.beta
                    gl = [a + beta * c for a, c in zip(gl, anchor.tolist())]
                gneg = np.array(gl)
                solve = _solve1_f64
            else:  # other dtypes: the numpy expressions themselves
                gneg = RT @ v
                gneg *= self.alpha
                gneg += self.gamma * (self._zeros if u_prev is None else u_prev)
                if anchor is not None:
                    gneg += self.beta * anchor
                gl = None  # gradient as the numpy expression H u − (−g), in H's dtype
                solve = _solve1
            if u_prev is not None and warm_start:
                W = [-1 if x <= l else (1 if x >= h else 0)
                     for x, l, h in zip(up_l, lo_l, hi_l)]
            else:
                z = _solve1(H, gneg)
                if not _isfinite(sum(z.tolist())):
                    return self._general(R, v, u_prev, warm_start, True, anchor)
                W = [-1 if x <= l else (1 if x >= h else 0)
                     for x, l, h in zip(z.tolist(), lo_l, hi_l)]
            u = self._bpp_pd(H, gneg, gl, 1e-12 * scale * self._span, W, solve)
            if u.__class__ is np.ndarray:
                return u
            return self._general(R, v, u_prev, warm_start, u == _BPP_NOT_PD, anchor)
        # (the general path builds its own H and g from R, v, u_prev)
        return self._general(R, v, u_prev, warm_start, True, anchor)

    def _general(self, R, v, u_prev, warm_start, try_bpp, anchor=None):
        return _solve_general(R, v, alpha=self.alpha, beta=self.beta, gamma=self.gamma,
                              u_prev=u_prev, lo=self.lo, hi=self.hi, warm_start=warm_start,
                              max_iter=self.max_iter, try_bpp=try_bpp, anchor=anchor)

    def _pattern(self, key: tuple) -> tuple:
        """Per-active-set constants: (free indices, F×F and F×B gather indices, bound values
        on B, the full vector with the bound values on B, whether those bound values are all
        +0.0, and as lists the indices free / at the lower bound / at the upper bound)."""
        W = np.array(key, dtype=np.int8)
        F = np.flatnonzero(W == 0)
        B = np.flatnonzero(W != 0)
        ub = np.where(W < 0, self.lo, self.hi)
        u_full = np.where(W == 0, 0.0, ub)
        # flat indices into H of the F×F and F×B blocks: H.take(ix) = H[np.ix_(rows, cols)]
        # (same values, same C layout) at a fraction of the cost of 2-D fancy indexing.
        # ix_ff None: no free variable; ix_fb None: no bounded one.
        m = self.m
        uB = ub[B]
        pat = (F, F[:, None] * m + F[None, :] if F.size else None,
               F[:, None] * m + B[None, :] if B.size else None, uB, u_full,
               bool(B.size) and not (uB.any() or np.signbit(uB).any()),
               F.tolist(), np.flatnonzero(W < 0).tolist(), np.flatnonzero(W > 0).tolist())
        if len(self._patterns) >= 4096:
            self._patterns.clear()
        self._patterns[key] = pat
        return pat

    def _bpp_pd(self, H, gneg, gl, tol, W, solve=_solve1):
        """Block principal pivoting for positive-definite H: the same iteration as
        :func:`_bpp` with the same face solve (bit for bit), with the index bookkeeping of each
        active set precomputed. ``gl`` is ``gneg.tolist()`` (float64 H and −g: the gradient's
        entries H u − (−g) are then formed in Python floats, the same subtraction) or None;
        ``solve`` is the face solver (the gufunc behind ``np.linalg.solve``). Returns the
        verified KKT point (an array), or _BPP_FAILED (iteration cap) / _BPP_NOT_PD (the face
        solve was not finite).
        """
        m = self.m
        lo_l, hi_l, tol_u = self._lo_l, self._hi_l, self._tol_u
        pats = self._patterns
        best, backup = m + 1, 3
        mtol = -tol
        zl = self._zeros_l
        for _ in range(50):
            key = tuple(W)
            pat = pats.get(key)
            if pat is None:
                pat = self._pattern(key)
            F, ix_ff, ix_fb, uB, u_full, uB_zero, free, at_lo, at_hi = pat
            if ix_fb is None:  # all free: H_FF = H, −g_F = −g (the same values, no gathers)
                u = solve(H, gneg)
            else:
                u = u_full.copy()
                if ix_ff is not None:
                    # H_FF u_F = −g_F − H_FB u_B (as _bpp's face_solve with np.linalg.solve)
                    rhs = gneg[F]
                    if not uB_zero:  # (u_B = +0: H_FB u_B is +0 (H is finite here), and
                        # x − (+0) = x for every x: the subtraction changes nothing)
                        rhs -= _dot(H.take(ix_fb), uB) if gl is not None else H.take(ix_fb) @ uB
                    u[F] = solve(H.take(ix_ff), rhs)
            ul = u.tolist()
            if not _isfinite(sum(ul)):
                return _BPP_NOT_PD
            bad = []
            clip = False
            for i in free:  # primal feasibility of the free variables
                x = ul[i]
                if x < lo_l[i]:
                    if x < lo_l[i] - tol_u:
                        bad.append((i, -1))
                    else:
                        clip = True
                elif x > hi_l[i]:
                    if x > hi_l[i] + tol_u:
                        bad.append((i, 1))
                    else:
                        clip = True
            if ix_fb is not None:  # dual feasibility of the bound ones (sign of the gradient)
                if gl is None:  # other dtypes: grad[i] = Hu[i] − 0.0 = Hu[i] exactly
                    Hu, gq = (H @ u - gneg).tolist(), zl
                else:  # grad[i] = Hu[i] − gl[i]: (H @ u − gneg)[i], the same operation
                    Hu, gq = _dot(H, u).tolist(), gl
                for i in at_lo:
                    if Hu[i] - gq[i] < mtol:
                        bad.append((i, 0))
                for i in at_hi:
                    if Hu[i] - gq[i] > tol:
                        bad.append((i, 0))
            n = len(bad)
            if n == 0:
                if clip:
                    np.minimum(np.maximum(u, self.lo, out=u), self.hi, out=u)
                return u
            if n < best:
                best, backup = n, 3
            elif backup > 0:
                backup -= 1
            else:
                bad = [max(bad)]  # Murty's rule: only the largest infeasible index
            for i, w in bad:
                W[i] = w
        return _BPP_FAILED


def _solve_general(R: np.ndarray, v: np.ndarray, *, alpha: float = 1.0, beta: float = 0.0,
                   gamma: float = 0.0, u_prev: np.ndarray | None = None,
                   lo: np.ndarray | float = 0.0, hi: np.ndarray | float = 1.0,
                   warm_start: bool = True, max_iter: int = 100,
                   try_bpp: bool = True, anchor: np.ndarray | None = None) -> np.ndarray:
    """The general path of :func:`solve_qp` (the previous implementation, unchanged): any
    bounds, β = γ = 0 included. ``try_bpp=False`` skips block principal pivoting (the caller
    already ran it).
    """
    R = np.asarray(R, dtype=float)
    v = np.asarray(v, dtype=float)
    m = R.shape[1]
    lo = np.full(m, lo, dtype=float) if np.ndim(lo) == 0 else np.asarray(lo, dtype=float)
    hi = np.full(m, hi, dtype=float) if np.ndim(hi) == 0 else np.asarray(hi, dtype=float)
    up = np.zeros(m) if u_prev is None else np.asarray(u_prev, dtype=float)
    H, g = _hessian_gradient(R, v, alpha, beta, gamma, up, anchor)
    scale = max(float(np.abs(H).max()), 1e-300)
    pd = (beta + gamma) > 1e-9 * scale
    tol = 1e-12 * scale * (1.0 + float((hi - lo).max()))
    face_step = _face_step(R, v, H, g, pd)
    warm = u_prev is not None and warm_start
    eq = lo >= hi
    if try_bpp and not eq.any():
        u = _bpp_warm(R, v, H, g, lo, hi, up, warm, pd, tol, face_step)
        if u is not None:
            return u
    u, W, at_face_min = _primal_start(face_step, lo, hi, up, eq, warm)
    u = _primal_active_set(H, g, lo, hi, u, W, eq, at_face_min, tol, face_step, max_iter)
    if u is not None:
        return u
    # Cycling safeguard (never observed in tests): finish with BVLS on the stacked form.
    from scipy.optimize import lsq_linear

    A, b = _stacked(R, v, alpha, beta, gamma, up, anchor)
    return lsq_linear(A, b, bounds=(lo, hi), method="bvls", tol=1e-14).x


def _face_step(R, v, H, g, pd: bool):
    """The minimiser of the objective over the free coordinates F, as a step from u."""
    solve = np.linalg.solve

    def face_step(F, u):
        if pd:
            return solve(H[F][:, F], -(H[F] @ u + g[F]))
        # β = γ = 0: min ‖R_F p − (v − R u)‖ with minimum ‖p‖ (exact for rank-deficient R_F).
        return _min_norm_lstsq(R[:, F], v - R @ u)
    return face_step


def _bpp_warm(R, v, H, g, lo, hi, up, warm: bool, pd: bool, tol: float, face_step):
    """Block principal pivoting, warm-started from u_prev's active set (or the unconstrained
    minimiser's); only a verified KKT point, else None (→ the primal active-set method).

    With pd=False (and u_prev, lo < hi) this, :func:`_bpp` and :func:`_min_norm_lstsq` are
    mirrored operation by operation by the compiled control step
    (``controllers/_compiled_semidefinite.py``: ``qp_semidefinite``): a change here must be made there too
    (tests/controllers/test_compiled.py compares them bit for bit)."""
    m = lo.size
    solve = np.linalg.solve
    if warm:
        W0 = np.zeros(m, dtype=np.int8)
        W0[up <= lo] = -1
        W0[up >= hi] = 1
    else:
        z = face_step(np.arange(m), np.zeros(m))
        W0 = np.where(z <= lo, -1, np.where(z >= hi, 1, 0)).astype(np.int8)
    if pd:
        def face_solve(F, B, uB):
            rhs = -g[F]
            if B:
                rhs -= H[np.ix_(F, B)] @ uB
            return solve(H[np.ix_(F, F)], rhs)
    else:
        def face_solve(F, B, uB):
            r = v - R[:, B] @ uB if B else v
            return _min_norm_lstsq(R[:, F], r)
    return _bpp(H, g, lo, hi, W0, tol, face_solve, max_iter=50 if pd else 12)


def _primal_start(face_step, lo, hi, up, eq, warm: bool):
    """(u, working set W, at a face's minimiser) to start the primal active-set method from."""
    m = lo.size
    if warm:
        # Warm start: guess the previous activation's active set and jump to that face's
        # minimiser; accept it as the (feasible) start point if it lies inside the box.
        W = np.zeros(m, dtype=np.int8)
        W[up <= lo] = -1
        W[up >= hi] = 1
        W[eq] = -1
        base = np.where(W == -1, lo, np.where(W == 1, hi, 0.0))
        F = np.flatnonzero(W == 0)
        cand = base.copy()
        if F.size:
            cand[F] += face_step(F, base)
        if (cand >= lo).all() and (cand <= hi).all():
            return cand, W, True  # exact minimiser on this face: straight to the multipliers
    u = np.clip(face_step(np.arange(m), np.zeros(m)), lo, hi)
    W = np.zeros(m, dtype=np.int8)  # -1 at lower bound, +1 at upper bound, 0 free
    W[u <= lo] = -1
    W[u >= hi] = 1
    W[eq] = -1
    return u, W, False


def _primal_active_set(H, g, lo, hi, u, W, eq, at_face_min: bool, tol: float, face_step,
                       max_iter: int):
    """The primal active-set iterations from (u, W); the KKT point, or None after
    ``max_iter`` (cycling)."""
    for _ in range(max_iter):
        F = np.flatnonzero(W == 0)
        if at_face_min:
            at_face_min = False
            moving = False
        elif F.size:
            p = face_step(F, u)
            moving = np.abs(p).max() > 1e-14 * (1.0 + np.abs(u[F]).max())
        else:
            moving = False
        if not moving:
            grad = H @ u + g
            lam = -grad * W  # bound multipliers: +grad at lower bounds, −grad at upper
            lam[eq] = 0.0
            j = int(np.argmin(lam))
            if lam[j] >= -tol:
                return u
            W[j] = 0
            continue
        uF = u[F]
        # Ratio test: largest t ≤ 1 keeping lo ≤ uF + t p ≤ hi.
        room = np.where(p < 0, lo[F] - uF, hi[F] - uF)
        nz = p != 0
        ratios = np.full(F.size, np.inf)
        ratios[nz] = room[nz] / p[nz]
        k = int(np.argmin(ratios))
        if ratios[k] < 1.0:
            t = max(float(ratios[k]), 0.0)
            u[F] = uF + t * p
            j = F[k]
            if p[k] < 0:
                u[j], W[j] = lo[j], -1
            else:
                u[j], W[j] = hi[j], 1
        else:
            u[F] = uF + p
        np.clip(u, lo, hi, out=u)
    return None


def _min_norm_lstsq(A: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Minimum-norm least-squares solution of A x ≈ r (small A).

    Fast path through the Gram matrix, accepted only if its optimality condition checks out
    (wide A: A x = r with x in A's row space; tall A: Aᵀ(A x − r) = 0), else LAPACK's
    SVD-based lstsq (rank-deficient or badly conditioned A).
    """
    rows, cols = A.shape
    try:
        if cols >= rows:
            x = A.T @ np.linalg.solve(A @ A.T, r)
            res = A @ x - r
            ref = np.abs(r).max()
        else:
            x = np.linalg.solve(A.T @ A, A.T @ r)
            res = A.T @ (A @ x - r)
            ref = np.abs(A).max() * np.abs(r).max()
        if np.abs(res).max() <= 1e-11 * ref:
            return x
    except np.linalg.LinAlgError:
        pass
    return np.linalg.lstsq(A, r, rcond=None)[0]


def _bpp(H, g, lo, hi, W, tol, face_solve, max_iter: int = 50):
    """Block principal pivoting (Júdice & Pires 1994) for a box QP.

    Each iteration fixes the bounded variables of the partition W (−1 lower, +1 upper, 0 free),
    solves exactly for the free ones (``face_solve``; any face minimiser when H is only
    semidefinite), and moves *every* primal- or dual-infeasible variable to the other side at
    once; after 3 non-improving iterations it switches to single (Murty-rule) swaps, which
    terminate for positive-definite H. Returns a verified KKT point (hence a global
    minimiser), or None if ``max_iter`` is hit (the caller then runs the primal active-set
    method). Index bookkeeping is in plain Python (m ≤ ~10): cheaper than numpy calls here.
    """
    m = len(g)
    lo_l, hi_l = lo.tolist(), hi.tolist()
    tol_u = 1e-13 * (1.0 + max(h - l for l, h in zip(lo_l, hi_l)))
    W = [int(w) for w in W]
    best, backup = m + 1, 3
    rng_m = range(m)
    for _ in range(max_iter):
        F = [i for i in rng_m if W[i] == 0]
        B = [i for i in rng_m if W[i] != 0]
        ub = [lo_l[i] if W[i] < 0 else hi_l[i] for i in B]
        u = np.empty(m)
        if B:
            u[B] = ub
        if F:
            u[F] = face_solve(F, B, np.array(ub))
        grad = (H @ u + g).tolist()
        ul = u.tolist()
        bad = []
        for i in rng_m:
            w = W[i]
            if w == 0:
                if ul[i] < lo_l[i] - tol_u:
                    bad.append((i, -1))
                elif ul[i] > hi_l[i] + tol_u:
                    bad.append((i, 1))
            elif (w < 0 and grad[i] < -tol) or (w > 0 and grad[i] > tol):
                bad.append((i, 0))
        n = len(bad)
        if n == 0:
            return np.clip(u, lo, hi)
        if n < best:
            best, backup = n, 3
        elif backup > 0:
            backup -= 1
        else:
            bad = bad[-1:]  # Murty's rule: only the largest infeasible index
        for i, w in bad:
            W[i] = w
    return None


def _stacked(R, v, alpha, beta, gamma, u_prev, anchor=None):
    m = R.shape[1]
    I = np.eye(m)
    A = np.vstack([np.sqrt(alpha) * R, np.sqrt(beta) * I, np.sqrt(gamma) * I])
    a = np.zeros(m) if anchor is None else np.sqrt(beta) * np.asarray(anchor, dtype=float)
    b = np.concatenate([np.sqrt(alpha) * v, a, np.sqrt(gamma) * u_prev])
    return A, b


def __getattr__(name: str):
    # the cvxpy reference formulation lives in qp_reference.py (imported on first use)
    if name in ("CvxpyQP", "solve_qp_cvxpy"):
        from motorlab.controllers import qp_reference  # motorlab: unkeyed (tests, benchmarks)

        return getattr(qp_reference, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
