"""The batched Newton solver of :class:`~motorlab.plants.face.coupled.CoupledFacePlant` (a mixin:
it reads the plant's energy terms ``_terms_b`` / ``_grad_b`` / ``_hess_b`` / ``_tangent_b``, its
banded Hessian pattern and ``ftol`` / ``max_iter``): one Newton over a batch of activations, one
banded Cholesky per sample, Armijo backtracking; chord iterations from a fixed factor for the
local search's warm starts (the module docstring of ``coupled.py`` has the stopping rule)."""
from __future__ import annotations

import numpy as np
from scipy.linalg import LinAlgError, cho_solve_banded, cholesky_banded

from motorlab.plants.base import ConvergenceError


class BatchedNewton:
    """Batched equilibrium solves of the coupled face (see the module docstring)."""

    def _factor_b(self, H: np.ndarray) -> list:
        AB = np.zeros((len(H), self._band + 1, self._nf))
        AB[:, self._b_row, self._b_col] = H[:, self._b_sel]
        return [self._factor_ab(ab) for ab in AB]

    def _factor_ab(self, ab: np.ndarray):
        diag = ab[self._band].copy()
        shift = 0.0
        for _ in range(12):
            try:
                return cholesky_banded(ab, lower=False, check_finite=False)
            except LinAlgError:
                shift = 1e-8 * float(np.max(np.abs(diag))) if shift == 0.0 else shift * 10.0
                ab[self._band] = diag + shift
        raise ConvergenceError("face Newton: Hessian could not be made positive definite")

    def _solve_b(self, cb, rhs: np.ndarray) -> np.ndarray:
        zp = cho_solve_banded((cb, False), rhs[self._perm], check_finite=False)
        return zp[self._iperm]

    def _solve_many(self, cb, rhs: np.ndarray) -> np.ndarray:
        """``_solve_b`` for each row of ``rhs`` (k, n_free) with one factor: one LAPACK call
        (``?pbtrs`` solves its right-hand sides column by column, so each row's solution is
        the one ``_solve_b`` gives, bit for bit — tested)."""
        zp = cho_solve_banded((cb, False), rhs[:, self._perm].T, check_finite=False)
        return zp.T[:, self._iperm]

    def _newton_b(self, U: np.ndarray, Z0: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Equilibria Z (B, n_free) of activations U (B, 7) from starts Z0: Newton with Armijo
        backtracking, stopping per sample when max |gradient| ≤ ftol (that iterate is returned).
        Returns Z, Newton iterations (B,), final residuals (B,)."""
        U = np.asarray(U, float)
        Z = np.array(Z0, float, copy=True)
        B = len(Z)
        E, P, _ = self._terms_b(Z, U, 1)
        bad = ~np.isfinite(E)
        if bad.any():                                           # fall back to the rest pose
            Z[bad] = self._z_rest
            E, P, _ = self._terms_b(Z, U, 1)
        g = self._grad_b(Z, P)
        res = np.abs(g).max(axis=1)
        iters = np.zeros(B, np.int64)
        active = np.flatnonzero(res > self.ftol)
        C = None
        for _ in range(self.max_iter):
            if len(active) == 0:
                break
            Za, Ua, ga = Z[active], U[active], g[active]
            Ca = self._tangent_b(Za, Ua) if C is None else C
            cbs = self._factor_b(self._hess_b(Ca))
            p = -np.stack([self._solve_b(cb, gi) for cb, gi in zip(cbs, ga)])
            Zn, En, Pn = self._line_search_b(Za, Ua, p, E[active], (ga * p).sum(axis=1))
            gn = self._grad_b(Zn, Pn)
            Z[active], E[active], g[active] = Zn, En, gn
            iters[active] += 1
            res[active] = np.abs(gn).max(axis=1)
            keep = res[active] > self.ftol
            active = active[keep]
            C = self._tangent_b(Zn[keep], Ua[keep]) if len(active) else None
        if len(active):
            u_bad = np.round(U[active[0]], 6).tolist()
            raise ConvergenceError(
                f"face Newton did not converge within max_iter={self.max_iter} iterations for "
                f"u={u_bad} (force residual {res[active[0]]:.3g} > ftol={self.ftol:g}); raise "
                "max_iter or ftol")
        return Z, iters, res

    def _line_search_b(self, Za: np.ndarray, Ua: np.ndarray, p: np.ndarray, Ea: np.ndarray,
                       slope: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Armijo backtracking along the Newton steps ``p`` from ``Za`` (energies ``Ea``, slopes
        g·p): the full step first, halved up to 40 times per sample until the energy decreases
        enough. Returns the new iterates, their energies and their stresses."""
        alpha = np.ones(len(Za))
        Zn = Za.copy()
        En = np.full(len(Za), np.inf)
        # the full step, with stress (usually accepted: no second evaluation); the tangent
        # (in _newton_b) only where another step follows (the last step's would be thrown away)
        Zt = Za + p
        Et, Pn, _ = self._terms_b(Zt, Ua, 1)
        ok = Et <= Ea + 1e-4 * slope + 1e-15 * np.abs(Ea)
        Zn[ok], En[ok] = Zt[ok], Et[ok]
        todo = np.flatnonzero(~ok)
        if len(todo):
            back = todo.copy()
            for _ls in range(40):
                alpha[todo] *= 0.5
                Zt = Za[todo] + alpha[todo, None] * p[todo]
                Et = self._terms_b(Zt, Ua[todo], 0)[0]
                ok = Et <= Ea[todo] + 1e-4 * alpha[todo] * slope[todo] + 1e-15 * np.abs(Ea[todo])
                Zn[todo[ok]] = Zt[ok]
                En[todo[ok]] = Et[ok]
                todo = todo[~ok]
                if len(todo) == 0:
                    break
            if len(todo):
                u_bad = np.round(Ua[todo[0]], 6).tolist()
                raise ConvergenceError(f"face Newton line search failed for u={u_bad}")
            Pn[back] = self._terms_b(Zn[back], Ua[back], 1)[1]
        return Zn, En, Pn

    def _chord_b(self, U: np.ndarray, Z0: np.ndarray, cb, max_iter: int = 4):
        """Chord (simplified Newton) iterations with one fixed factorised Hessian ``cb`` (the
        centre's): z ← z − H_c⁻¹ g(z) until max |g| ≤ ftol. Samples that do not get there in
        ``max_iter`` steps (or whose energy is not finite) continue with full Newton."""
        Z = np.array(Z0, float, copy=True)
        n = len(Z)
        iters = np.zeros(n, np.int64)
        res = np.full(n, np.inf)
        active = np.arange(n)
        for _ in range(max_iter + 1):
            E, P, _ = self._terms_b(Z[active], U[active], 1)
            fin = np.isfinite(E)
            g = self._grad_b(Z[active], P)
            r = np.where(fin, np.abs(g).max(axis=1), np.inf)
            res[active] = r
            keep = r > self.ftol
            if not keep.any() or _ == max_iter:
                active = active[keep]
                break
            act, g = active[keep], g[keep]
            step = self._solve_many(cb, g)
            Z[act] -= step
            iters[act] += 1
            active = act
        if len(active):                      # continue with full Newton (from the start if the
            fin = np.isfinite(res[active])   # chord iterate left the admissible set)
            Zs = np.where(fin[:, None], Z[active], Z0[active])
            Zf, itf, rf = self._newton_b(U[active], Zs)
            Z[active], iters[active], res[active] = Zf, iters[active] + itf, rf
        return Z, iters, res
