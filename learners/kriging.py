"""Universal kriging with a power-exponential correlation (thesis eqs. 2.11–2.12, 3.1–3.7).

Model per output column y (n,)::

    y(u) = φ(u)ᵀ β + Z(u),   Cov Z(w), Z(u) = σ² R(w, u),
    R(w, u) = Π_j exp(−θ_j |w_j − u_j|^ρ),   0 < ρ ≤ 2          (eq. 3.3)

Predictor (BLUP, eq. 3.1): ŷ(u) = φ(u)ᵀβ̂ + r(u)ᵀ R⁻¹ (Y − Φβ̂), β̂ the GLS estimate (eq. 3.2).
It interpolates the training data exactly (up to the tiny ``nugget`` added to R's diagonal).

Trend. The thesis writes φ(u) = [u_1, …, u_k] (§3.2.1, no constant). ``trend="linear"`` (the
default) uses φ(u) = [1, u] — DACE's regpoly1 and SMT's ``poly='linear'``, which the thesis's
MATLAB code most likely used; ``"linear_no_intercept"`` is the literal reading; ``"constant"`` is
ordinary kriging.

Correlation parameters.
* ``theta_mode="per_input"``: one θ_j per input; ``"shared"``: θ_j = θ for all j (thesis §3.2.3:
  one θ over the 98 pose inputs of the inverse model).
* ``output_params="shared"``: one (θ, ρ) for every output column. Then all outputs share R, one
  Cholesky serves them all and the MLE maximises the *sum* of the per-output concentrated
  log-likelihoods (each output keeps its own β̂ and σ̂²). This is the forward model of §3.2.2 (the
  thesis reports one θ = 0.669 for all inputs and one ρ = 1.95). ``"per_output"``: an independent
  (θ, ρ) and MLE per output (the inverse model: seven predictors, seven (θ, ρ)).
* ``optimizer="manual"`` uses ``theta``/``rho`` as given; ``"mle"`` minimises
  Σ_o [n log σ̂_o²(ψ)] + n_o log det R(ψ) (eqs. 3.6–3.7) over ψ = (log θ, ρ) with scipy L-BFGS-B
  (a quasi-Newton method, as in the thesis) using the analytic gradient
  ∂f/∂ψ = Σ_ij W_ij ∂R_ij/∂ψ, W = n_o R⁻¹ − Σ_o α_o α_oᵀ / σ̂_o², α_o = R⁻¹(y_o − Φβ̂_o),
  starting from ``theta``/``rho``. ρ stays fixed when ``rho_bounds`` has equal ends.

Inputs may be min-max scaled to [0, 1] first (``input_scaling="minmax"``, thesis §3.2.3).
Outputs may be clamped (``clip=(0, 1)``, thesis §3.2.3). The fitted model is plain numpy arrays
and floats (skops-serialisable; no callables, no SMT objects).
"""
from __future__ import annotations

import os
from numbers import Integral, Real
from typing import Literal

import numpy as np
from scipy.linalg import cholesky, solve_triangular
from scipy.linalg.lapack import dpotri
from scipy.optimize import minimize
from sklearn.base import BaseEstimator, RegressorMixin
from sklearn.utils.validation import check_is_fitted, validate_data

from motorlab._sklearn import Interval, StrOptions
from motorlab._threads import one_thread as _one_thread

#: threads for the shared-θ power sums (None: min(2, the CPUs this process may use)); a thread
#: count, not a hyperparameter — results do not depend on it
POWER_SUM_THREADS: int | None = None
_POOLS: dict = {}


def _threads() -> int:
    if POWER_SUM_THREADS is not None:
        return max(1, int(POWER_SUM_THREADS))
    try:
        cpus = len(os.sched_getaffinity(0))
    except AttributeError:          # not on Linux
        cpus = os.cpu_count() or 1
    return max(1, min(2, cpus))


def _pool(k: int):
    """A process-wide pool of k threads (kept: a fit evaluates the sums dozens of times)."""
    pool = _POOLS.get(k)
    if pool is None:
        from concurrent.futures import ThreadPoolExecutor

        pool = _POOLS[k] = ThreadPoolExecutor(max_workers=k, thread_name_prefix="kriging-sums")
    return pool


def _trend_matrix(X: np.ndarray, trend: str) -> np.ndarray:
    if trend == "linear":
        return np.hstack([np.ones((len(X), 1)), X])
    if trend == "linear_no_intercept":
        return X.copy()
    if trend == "constant":
        return np.ones((len(X), 1))
    raise ValueError(f"trend must be 'linear', 'linear_no_intercept' or 'constant', got {trend!r}")


class _PairData:
    """Log absolute coordinate differences of all training pairs i < j (n_pairs, d)."""

    def __init__(self, X: np.ndarray):
        n = len(X)
        self.n = n
        self.iu = np.triu_indices(n, k=1)
        D = np.abs(X[self.iu[0]] - X[self.iu[1]])             # (n_pairs, d)
        self.zero = D == 0
        with np.errstate(divide="ignore"):
            self.logD = np.where(self.zero, 0.0, np.log(np.where(self.zero, 1.0, D)))

    def powers(self, rho: float) -> np.ndarray:
        """|D|^ρ (n_pairs, d) with 0^ρ = 0."""
        return np.where(self.zero, 0.0, np.exp(rho * self.logD))

    _BLOCK = 2048

    def power_sums(self, rho: float, with_log: bool) -> tuple[np.ndarray, np.ndarray | None]:
        """Σ_j |D_j|^ρ and (with_log) Σ_j |D_j|^ρ log|D_j| per pair (n_pairs,), computed in
        cache-sized row blocks without the (n_pairs, d) temporaries of :meth:`powers` — the
        shared-θ likelihood needs only these sums (0^ρ = 0, 0·log 0 = 0).

        The blocks are split between ``_threads()`` threads (numpy releases the GIL in its
        loops): each pair's sums are computed by the same operations whichever thread or block
        holds its row, so the result does not depend on the thread count (tested)."""
        cache = self.__dict__.setdefault("_sums", {})
        hit = cache.get(float(rho))
        if hit is not None and (hit[1] is not None or not with_log):
            return hit       # the optimiser revisits ρ (a bound, a θ-only step, every group's start)
        if not hasattr(self, "_logD_z"):
            # zeros → a log so negative that exp(ρ·log) underflows to exactly 0 for ρ ≥ 1e-3
            self._logD_z = np.where(self.zero, -1e6, self.logD)
        n = len(self._logD_z)
        sp = np.empty(n)
        sl = np.empty(n) if with_log else None
        starts = list(range(0, n, self._BLOCK))
        k = min(_threads(), len(starts))
        if k <= 1:
            self._block_sums(rho, starts, sp, sl)
        else:
            parts = [starts[i::k] for i in range(k)]
            list(_pool(k).map(lambda part: self._block_sums(rho, part, sp, sl), parts))
        if len(cache) >= 16:
            cache.pop(next(iter(cache)))
        cache[float(rho)] = (sp, sl)
        return sp, sl

    def _block_sums(self, rho: float, starts: list[int], sp: np.ndarray,
                    sl: np.ndarray | None) -> None:
        """:meth:`power_sums` of the row blocks beginning at ``starts``, into sp / sl."""
        L = self._logD_z
        buf = np.empty((min(self._BLOCK, len(L)), L.shape[1]))
        for i in starts:
            blk = L[i:i + self._BLOCK]
            b = buf[:len(blk)]
            np.multiply(blk, rho, out=b)
            np.exp(b, out=b)
            sp[i:i + len(blk)] = b.sum(axis=1)
            if sl is not None:
                np.multiply(b, self.logD[i:i + len(blk)], out=b)
                sl[i:i + len(blk)] = b.sum(axis=1)

    def full(self, v: np.ndarray, diag: float) -> np.ndarray:
        M = np.empty((self.n, self.n))
        M[self.iu] = v
        M.T[self.iu] = v
        np.fill_diagonal(M, diag)
        return M


def _nll(Phi: np.ndarray, Y: np.ndarray, pairs: _PairData, theta: np.ndarray, rho: float,
         nugget: float, theta_shared: bool, grad: bool):
    """Concentrated −log-likelihood f (eq. 3.6 summed over the columns of Y) and ∂f/∂(log θ, ρ)."""
    n, m = Y.shape
    if theta_shared:      # only per-pair sums are needed: Σ_j |D_j|^ρ (and its ρ-derivative)
        sp, sl = pairs.power_sums(rho, grad)
        s = theta[0] * sp
    else:
        Dp = pairs.powers(rho)                                # (n_pairs, d)
        th = theta
        s = Dp @ th
    rv = np.exp(-s)
    R = pairs.full(rv, 1.0 + nugget)
    try:
        L = cholesky(R, lower=True, check_finite=False)
    except np.linalg.LinAlgError:
        return None
    Ft = solve_triangular(L, Phi, lower=True, check_finite=False)
    Yt = solve_triangular(L, Y, lower=True, check_finite=False)
    Q, G = np.linalg.qr(Ft)
    beta = solve_triangular(G, Q.T @ Yt, check_finite=False)
    res = Yt - Ft @ beta
    sigma2 = np.maximum((res ** 2).sum(axis=0) / n, 1e-300)
    logdet = 2.0 * np.log(np.diag(L)).sum()
    f = n * np.log(sigma2).sum() + m * logdet
    out = {"f": f, "L": L, "beta": beta, "sigma2": sigma2, "res": res}
    if grad:
        A = solve_triangular(L.T, res, lower=False, check_finite=False)   # α = R⁻¹(Y − Φβ)
        Rinv, info = dpotri(L, lower=1)                       # R⁻¹ from the one Cholesky factor
        if info != 0:
            return None
        Rinv = np.tril(Rinv) + np.tril(Rinv, -1).T            # dpotri fills the lower triangle
        W = m * Rinv - (A / sigma2) @ A.T
        Wp = 2.0 * W[pairs.iu]                                # symmetric off-diagonal pairs
        WR = Wp * rv                                          # ∂R_p = −R_p ∂s_p
        if theta_shared:
            g_logtheta = np.array([-(WR @ sp) * theta[0]])
            ds_drho = theta[0] * sl
        else:
            g_logtheta = -(WR @ Dp) * theta
            ds_drho = (Dp * pairs.logD) @ th                  # 0·log 0 := 0 (logD set to 0)
        g_rho = -(WR @ ds_drho)
        out["grad"] = np.concatenate([g_logtheta, [g_rho]])
    return out


class KrigingRegressor(RegressorMixin, BaseEstimator):
    """Universal kriging regressor, one predictor per output column (see module docstring).

    Parameters
    ----------
    trend : {"linear", "linear_no_intercept", "constant"} — regression functions φ.
    theta : float or sequence — correlation scale(s) θ (manual value / MLE start).
    rho : float — correlation power ρ ∈ (0, 2] (manual value / MLE start).
    theta_mode : {"per_input", "shared"} — one θ per input dimension or one for all.
    output_params : {"shared", "per_output"} — one (θ, ρ) for all outputs, or one per output.
    optimizer : {"manual", "mle"} — use theta/rho as given, or maximum likelihood.
    theta_bounds, rho_bounds : (low, high) — MLE search box (θ > 0, 0 < ρ ≤ 2).
    nugget : float — added to R's diagonal for conditioning (relative to unit variance).
    input_scaling : {"none", "minmax"} — scale each input to [0, 1] by the training range.
    clip : (low, high) or None — clamp predictions (thesis inverse model: (0, 1)).
    max_iter : int — L-BFGS-B iteration cap per optimisation.
    n_starts : int — MLE starts: the given (theta, rho), then n_starts − 1 shared-θ starts
        spread log-uniformly inside theta_bounds (deterministic); the best optimum is kept.
    """

    # scikit-learn's constraint format (checked by Motorlab at config composition and, in fit,
    # by ``_validate_params``); the bounds pairs' ordering is checked in ``_validate_params_``.
    _parameter_constraints = {
        "trend": [StrOptions({"linear", "linear_no_intercept", "constant"})],
        "theta": [Interval(Real, 1e-8, 1e8, closed="both"), "array-like"],
        "rho": [Interval(Real, 1e-3, 2.0, closed="both")],
        "theta_mode": [StrOptions({"per_input", "shared"})],
        "output_params": [StrOptions({"shared", "per_output"})],
        "optimizer": [StrOptions({"manual", "mle"})],
        "theta_bounds": ["array-like"],
        "rho_bounds": ["array-like"],
        "nugget": [Interval(Real, 0.0, 1.0, closed="both")],
        "input_scaling": [StrOptions({"none", "minmax"})],
        "clip": ["array-like", None],
        "max_iter": [Interval(Integral, 1, 10000, closed="both")],
        "n_starts": [Interval(Integral, 1, 100, closed="both")],
    }

    def __init__(self, *, trend: Literal["linear", "linear_no_intercept", "constant"] = "linear",
                 theta: float | tuple[float, ...] = 1.0, rho: float = 2.0,
                 theta_mode: Literal["per_input", "shared"] = "per_input",
                 output_params: Literal["shared", "per_output"] = "shared",
                 optimizer: Literal["manual", "mle"] = "mle",
                 theta_bounds: tuple[float, float] = (1e-4, 1e3),
                 rho_bounds: tuple[float, float] = (0.1, 2.0), nugget: float = 1e-10,
                 input_scaling: Literal["none", "minmax"] = "none",
                 clip: tuple[float, float] | None = None, max_iter: int = 200,
                 n_starts: int = 1):
        self.trend = trend
        self.theta = theta
        self.rho = rho
        self.theta_mode = theta_mode
        self.output_params = output_params
        self.optimizer = optimizer
        self.theta_bounds = theta_bounds
        self.rho_bounds = rho_bounds
        self.nugget = nugget
        self.input_scaling = input_scaling
        self.clip = clip
        self.max_iter = max_iter
        self.n_starts = n_starts

    # -- helpers -----------------------------------------------------------------------------
    def _validate_params_(self) -> None:
        """scikit-learn's check of ``_parameter_constraints``, then the pairs' ordering."""
        self._validate_params()
        lo, hi = self.rho_bounds
        if not (0.0 < lo <= hi <= 2.0):
            raise ValueError(f"rho_bounds must satisfy 0 < low <= high <= 2, got {self.rho_bounds}")
        tlo, thi = self.theta_bounds
        if not (0.0 < tlo <= thi):
            raise ValueError(f"theta_bounds must satisfy 0 < low <= high, got {self.theta_bounds}")

    def _initial_theta(self, d: int) -> np.ndarray:
        t = np.atleast_1d(np.asarray(self.theta, dtype=float))
        if self.theta_mode == "shared":
            if t.size != 1:
                raise ValueError("theta_mode='shared' needs a scalar theta")
            return t.copy()
        if t.size == 1:
            return np.full(d, t[0])
        if t.size != d:
            raise ValueError(f"theta has {t.size} entries but X has {d} features")
        return t.copy()

    def _scale(self, X: np.ndarray) -> np.ndarray:
        return (X - self.x_offset_) / self.x_scale_

    def _fit_group(self, Phi, Y, pairs):
        theta0 = self._initial_theta(pairs.logD.shape[1])
        shared = self.theta_mode == "shared"
        rho0 = float(self.rho)
        if self.optimizer == "manual":
            res = _nll(Phi, Y, pairs, theta0, rho0, self.nugget, shared, grad=False)
            if res is None:
                raise np.linalg.LinAlgError("kriging correlation matrix is not positive definite; "
                                            "increase nugget or theta")
            return theta0, rho0, res, 0
        # constant columns (e.g. fixed mesh nodes) have σ̂² = 0 and would swamp the likelihood
        span = np.ptp(Y, axis=0)
        live = span > 1e-12 * max(1.0, float(np.abs(Y).max()))
        Yl = Y[:, live] if live.any() else Y
        tlo, thi = self.theta_bounds
        rlo, rhi = self.rho_bounds
        x0 = np.concatenate([np.log(np.clip(theta0, tlo, thi)), [np.clip(rho0, rlo, rhi)]])
        bounds = [(np.log(tlo), np.log(thi))] * len(theta0) + [(rlo, rhi)]
        scale = 1.0 / (Yl.shape[0] * Yl.shape[1])
        state = {"best": None}

        def fun(x):
            r = _nll(Phi, Yl, pairs, np.exp(x[:-1]), float(x[-1]), self.nugget, shared, grad=True)
            if r is None or not np.isfinite(r["f"]):
                return 1e10, np.zeros_like(x)
            if state["best"] is None or r["f"] < state["best"][0]:
                state["best"] = (r["f"], x.copy())
            return r["f"] * scale, r["grad"] * scale

        # deterministic multistart: the given start, then θ-starts spread log-uniformly over
        # the bounds (ρ from the given start)
        starts = [x0]
        if self.n_starts > 1:
            grid = np.linspace(np.log(tlo), np.log(thi), self.n_starts + 1)[1:-1]
            for g in grid:
                starts.append(np.concatenate([np.full(len(theta0), g), [x0[-1]]]))
        nit = 0
        for xs in starts[: self.n_starts]:
            opt = minimize(fun, xs, jac=True, method="L-BFGS-B", bounds=bounds,
                           options={"maxiter": self.max_iter, "ftol": 1e-12, "gtol": 1e-9})
            nit += int(opt.nit)
        if state["best"] is None:
            raise np.linalg.LinAlgError("kriging MLE: no evaluable (theta, rho); increase nugget")
        xb = state["best"][1]
        theta, rho = np.exp(xb[:-1]), float(xb[-1])
        res = _nll(Phi, Y, pairs, theta, rho, self.nugget, shared, grad=False)
        res["f"] = state["best"][0]          # likelihood over the non-constant columns
        return theta, rho, res, nit

    # -- estimator API -------------------------------------------------------------------------
    def fit(self, X, y):
        """Fit on X (n, d) and y (n,) or (n, m). Returns self.

        BLAS runs on one thread here: the matrices are small (n ≈ 350) and on a shared 2-core
        machine OpenBLAS's threads spin against other jobs (a 350 × 8 QR took seconds)."""
        with _one_thread():
            return self._fit(X, y)

    def _fit(self, X, y):
        self._validate_params_()
        X, y = validate_data(self, X, y, multi_output=True, y_numeric=True, dtype=np.float64,
                             ensure_min_samples=2)
        self.single_output_ = y.ndim == 1
        Y = y[:, None] if y.ndim == 1 else y
        n, d = X.shape
        if self.input_scaling == "minmax":
            lo, hi = X.min(axis=0), X.max(axis=0)
            self.x_offset_ = lo
            self.x_scale_ = np.where(hi > lo, hi - lo, 1.0)
        else:
            self.x_offset_ = np.zeros(d)
            self.x_scale_ = np.ones(d)
        Xs = self._scale(X)
        Phi = _trend_matrix(Xs, self.trend)
        if Phi.shape[1] >= n:
            raise ValueError(f"trend={self.trend!r} has {Phi.shape[1]} regression functions but "
                             f"there are only {n} training points; use more data or "
                             "trend='constant'")
        pairs = _PairData(Xs)
        m = Y.shape[1]
        groups = [np.arange(m)] if self.output_params == "shared" else [np.array([o]) for o in range(m)]
        n_th = 1 if self.theta_mode == "shared" else d
        self.theta_ = np.empty((len(groups), n_th))
        self.rho_ = np.empty(len(groups))
        self.beta_ = np.empty((Phi.shape[1], m))
        self.gamma_ = np.empty((n, m))
        self.sigma2_ = np.empty(m)
        self.neg_log_likelihood_ = np.empty(len(groups))
        self.n_iter_ = np.zeros(len(groups), dtype=int)
        self.output_group_ = np.empty(m, dtype=int)
        for k, cols in enumerate(groups):
            theta, rho, res, nit = self._fit_group(Phi, Y[:, cols], pairs)
            self.theta_[k], self.rho_[k] = theta, rho
            self.beta_[:, cols] = res["beta"]
            self.gamma_[:, cols] = solve_triangular(res["L"].T, res["res"], lower=False)
            self.sigma2_[cols] = res["sigma2"]
            self.neg_log_likelihood_[k] = res["f"]
            self.n_iter_[k] = max(nit, 1)      # "manual" counts as one evaluation
            self.output_group_[cols] = k
        self.X_train_ = Xs
        return self

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.target_tags.multi_output = True
        tags.target_tags.single_output = True
        return tags

    def correlation(self, X: np.ndarray, group: int = 0) -> np.ndarray:
        """r(x) (n_query, n_train) for already-scaled inputs X and correlation group ``group``."""
        th = self.theta_[group]
        th = np.full(self.n_features_in_, th[0]) if th.size == 1 else th
        s = np.zeros((len(X), len(self.X_train_)))
        rho = self.rho_[group]
        for j in range(self.n_features_in_):
            s += th[j] * np.abs(X[:, j, None] - self.X_train_[None, :, j]) ** rho
        return np.exp(-s)

    def predict(self, X) -> np.ndarray:
        """Predictions (n_query,) or (n_query, m)."""
        check_is_fitted(self, "gamma_")
        X = validate_data(self, X, reset=False, dtype=np.float64)
        Xs = self._scale(X)
        out = _trend_matrix(Xs, self.trend) @ self.beta_
        for k in range(len(self.rho_)):
            cols = np.flatnonzero(self.output_group_ == k)
            out[:, cols] += self.correlation(Xs, k) @ self.gamma_[:, cols]
        if self.clip is not None:
            out = np.clip(out, self.clip[0], self.clip[1])
        return out[:, 0] if self.single_output_ else out
