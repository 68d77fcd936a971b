"""The reference formulation of the loop QP (:mod:`motorlab.controllers.qp`) in cvxpy:
stacked least squares ‖A u − b‖² with A = [√α R; √β I; √γ I], b = [√α v; 0; √γ u_prev],
solved by Clarabel with tight tolerances. Used by the tests and the benchmark
(``qp_vs_cvxpy``); ``motorlab.controllers.qp.CvxpyQP`` / ``solve_qp_cvxpy`` still name it."""
from __future__ import annotations

import numpy as np

from motorlab.controllers.qp import _stacked


class CvxpyQP:
    """Reference cvxpy formulation, compiled once per (d, m) and re-solved with new data.

    The problem is DPP (parameters A, b, lo, hi), so repeated solves skip canonicalisation.
    """

    def __init__(self, d: int, m: int, solver: str = "CLARABEL"):
        import cvxpy as cp  # motorlab: unkeyed (a reference solver for tests and benchmarks)

        self.d, self.m, self.solver = d, m, solver
        self._u = cp.Variable(m)
        self._A = cp.Parameter((d + 2 * m, m))
        self._b = cp.Parameter(d + 2 * m)
        self._lo = cp.Parameter(m)
        self._hi = cp.Parameter(m)
        self._prob = cp.Problem(cp.Minimize(cp.sum_squares(self._A @ self._u - self._b)),
                                [self._u >= self._lo, self._u <= self._hi])

    def solve(self, R, v, *, alpha=1.0, beta=0.0, gamma=0.0, u_prev=None, lo=0.0, hi=1.0,
              polish: bool = False, anchor=None):
        """Solve; with ``polish`` the interior-point answer is refined by an exact solve on the
        face of bounds it identifies as active (|u − bound| < 1e-6), as OSQP's polishing does.
        """
        m = self.m
        up = np.zeros(m) if u_prev is None else np.asarray(u_prev, dtype=float)
        A, b = _stacked(np.asarray(R, float), np.asarray(v, float), alpha, beta, gamma, up,
                        anchor)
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
                   solver: str = "CLARABEL", polish: bool = False, anchor=None) -> np.ndarray:
    """One-off reference solve of eq. 5.4 with cvxpy (see :class:`CvxpyQP`)."""
    R = np.asarray(R, dtype=float)
    return CvxpyQP(R.shape[0], R.shape[1], solver).solve(
        R, v, alpha=alpha, beta=beta, gamma=gamma, u_prev=u_prev, lo=lo, hi=hi, polish=polish,
        anchor=anchor)
