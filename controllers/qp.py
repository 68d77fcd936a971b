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
* :func:`solve_qp_cvxpy` / :class:`CvxpyQP` — the reference formulation in cvxpy (stacked
  least squares ‖A u − b‖² with A = [√α R; √β I; √γ I], b = [√α v; 0; √γ u_prev]), solved
  by Clarabel with tight tolerances. Used by the tests and the benchmark.

When the objective is not strictly convex (β = γ = 0 and R rank-deficient on the free set) the
minimiser is not unique; both solvers then return *a* minimiser and agree on the objective.
"""
from __future__ import annotations

import numpy as np

__all__ = ["solve_qp", "solve_qp_cvxpy", "CvxpyQP", "qp_objective", "kkt_residual"]


def qp_objective(R, v, u, alpha, beta, gamma, u_prev) -> float:
    """Objective value of eq. 5.4 at u."""
    r = R @ u - v
    return float(alpha * r @ r + beta * u @ u + gamma * (u - u_prev) @ (u - u_prev))


def _hessian_gradient(R, v, alpha, beta, gamma, u_prev):
    m = R.shape[1]
    # Objective is ½ uᵀHu + gᵀu + const with H = 2(αRᵀR + (β+γ)I), g = −2(αRᵀv + γ u_prev);
    # the factor 2 is dropped throughout (same minimiser).
    H = alpha * (R.T @ R)
    H.flat[:: m + 1] += beta + gamma
    g = -(alpha * (R.T @ v) + gamma * u_prev)
    return H, g


def kkt_residual(R, v, u, alpha, beta, gamma, u_prev, lo, hi) -> float:
    """Max violation of the KKT conditions at u (0 at the exact solution)."""
    H, g = _hessian_gradient(R, v, alpha, beta, gamma, u_prev)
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
             warm_start: bool = True, max_iter: int = 100) -> np.ndarray:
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

    Returns
    -------
    u : (m,) minimiser (deterministic; when β = γ = 0 and the minimiser is not unique, the
        one the pivoting path reaches — minimum-norm on its free face).

    Notes
    -----
    1. Block principal pivoting (:func:`_bpp`) from the partition {at lo, free, at hi} of
       u_prev (or of the clipped unconstrained minimiser): solve each face exactly, flip all
       KKT violators, return once the KKT conditions hold to rounding.
    2. If pivoting does not settle (possible only with a singular Hessian, β = γ = 0), a
       primal active-set method: from a feasible point move to the current face's minimiser
       (or the first bound in the way); when the step vanishes free the bound with the most
       negative multiplier.
    Face minimisers: a linear solve of the free Hessian block when β + γ > 0 (positive
    definite), else minimum-norm least squares on R's free columns (handles rank deficiency).
    """
    R = np.asarray(R, dtype=float)
    v = np.asarray(v, dtype=float)
    m = R.shape[1]
    lo = np.full(m, lo, dtype=float) if np.ndim(lo) == 0 else np.asarray(lo, dtype=float)
    hi = np.full(m, hi, dtype=float) if np.ndim(hi) == 0 else np.asarray(hi, dtype=float)
    up = np.zeros(m) if u_prev is None else np.asarray(u_prev, dtype=float)
    H, g = _hessian_gradient(R, v, alpha, beta, gamma, up)
    scale = max(float(np.abs(H).max()), 1e-300)
    pd = (beta + gamma) > 1e-9 * scale
    tol = 1e-12 * scale * (1.0 + float((hi - lo).max()))
    solve = np.linalg.solve

    def face_step(F, u):
        # Minimiser of the objective over the free coordinates F, as a step from u.
        if pd:
            return solve(H[F][:, F], -(H[F] @ u + g[F]))
        # β = γ = 0: min ‖R_F p − (v − R u)‖ with minimum ‖p‖ (exact for rank-deficient R_F).
        return _min_norm_lstsq(R[:, F], v - R @ u)

    eq = lo >= hi
    if not eq.any():
        # Block principal pivoting, warm-started from u_prev's active set; it returns only a
        # verified KKT point (else None → the primal active-set method below).
        if u_prev is not None and warm_start:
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
        u = _bpp(H, g, lo, hi, W0, tol, face_solve, max_iter=50 if pd else 12)
        if u is not None:
            return u
    u = None
    at_face_min = False
    if u_prev is not None and warm_start:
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
            u = cand
            at_face_min = True  # exact minimiser on this face: go straight to the multipliers
    if u is None:
        u = np.clip(face_step(np.arange(m), np.zeros(m)), lo, hi)
        W = np.zeros(m, dtype=np.int8)  # -1 at lower bound, +1 at upper bound, 0 free
        W[u <= lo] = -1
        W[u >= hi] = 1
        W[eq] = -1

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

    # Cycling safeguard (never observed in tests): finish with BVLS on the stacked form.
    from scipy.optimize import lsq_linear

    A, b = _stacked(R, v, alpha, beta, gamma, up)
    return lsq_linear(A, b, bounds=(lo, hi), method="bvls", tol=1e-14).x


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


def _stacked(R, v, alpha, beta, gamma, u_prev):
    m = R.shape[1]
    I = np.eye(m)
    A = np.vstack([np.sqrt(alpha) * R, np.sqrt(beta) * I, np.sqrt(gamma) * I])
    b = np.concatenate([np.sqrt(alpha) * v, np.zeros(m), np.sqrt(gamma) * u_prev])
    return A, b


class CvxpyQP:
    """Reference cvxpy formulation, compiled once per (d, m) and re-solved with new data.

    The problem is DPP (parameters A, b, lo, hi), so repeated solves skip canonicalisation.
    """

    def __init__(self, d: int, m: int, solver: str = "CLARABEL"):
        import cvxpy as cp

        self.d, self.m, self.solver = d, m, solver
        self._u = cp.Variable(m)
        self._A = cp.Parameter((d + 2 * m, m))
        self._b = cp.Parameter(d + 2 * m)
        self._lo = cp.Parameter(m)
        self._hi = cp.Parameter(m)
        self._prob = cp.Problem(cp.Minimize(cp.sum_squares(self._A @ self._u - self._b)),
                                [self._u >= self._lo, self._u <= self._hi])

    def solve(self, R, v, *, alpha=1.0, beta=0.0, gamma=0.0, u_prev=None, lo=0.0, hi=1.0,
              polish: bool = False):
        """Solve; with ``polish`` the interior-point answer is refined by an exact solve on the
        face of bounds it identifies as active (|u − bound| < 1e-6), as OSQP's polishing does.
        """
        m = self.m
        up = np.zeros(m) if u_prev is None else np.asarray(u_prev, dtype=float)
        A, b = _stacked(np.asarray(R, float), np.asarray(v, float), alpha, beta, gamma, up)
        self._A.value, self._b.value = A, b
        self._lo.value = np.broadcast_to(np.asarray(lo, float), (m,)).copy()
        self._hi.value = np.broadcast_to(np.asarray(hi, float), (m,)).copy()
        opts = {}
        if self.solver == "CLARABEL":
            opts = dict(tol_gap_abs=1e-11, tol_gap_rel=1e-11, tol_feas=1e-11,
                        tol_ktratio=1e-9, max_iter=400)
        self._prob.solve(solver=self.solver, **opts)
        lo_, hi_ = self._lo.value, self._hi.value
        u = np.clip(np.asarray(self._u.value, dtype=float), lo_, hi_)
        if polish:
            at_lo, at_hi = u - lo_ < 1e-6, hi_ - u < 1e-6
            u = np.where(at_lo, lo_, np.where(at_hi, hi_, u))
            F = np.flatnonzero(~(at_lo | at_hi))
            if F.size:
                fixed = np.setdiff1d(np.arange(m), F)
                z = np.linalg.lstsq(A[:, F], b - A[:, fixed] @ u[fixed], rcond=None)[0]
                if np.all(z >= lo_[F]) and np.all(z <= hi_[F]):
                    u[F] = z
        return u


def solve_qp_cvxpy(R, v, *, alpha=1.0, beta=0.0, gamma=0.0, u_prev=None, lo=0.0, hi=1.0,
                   solver: str = "CLARABEL", polish: bool = False) -> np.ndarray:
    """One-off reference solve of eq. 5.4 with cvxpy (see :class:`CvxpyQP`)."""
    R = np.asarray(R, dtype=float)
    return CvxpyQP(R.shape[0], R.shape[1], solver).solve(
        R, v, alpha=alpha, beta=beta, gamma=gamma, u_prev=u_prev, lo=lo, hi=hi, polish=polish)
