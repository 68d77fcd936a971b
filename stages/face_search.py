"""Greedy Kohl–Stone policy-gradient local search (thesis §3.3.1, Algorithm 1).

Policy U ∈ [0,1]^d (muscle activations). Value V(U) = −½ (err_avg + err_max) of the pose P_U
against the target (eq. 3.11); ``error_fn(pose) -> (err_avg, err_max)`` supplies the two errors,
so any ``pose_fn`` / error pair works (e.g. an analytic function in the tests).

One iteration (Algorithm 1, lines 6–29):
1. t random perturbations W_i = U + Δ_i, each Δ_ij drawn uniformly from {−ε, 0, +ε}; near the
   bounds from {0, +ε, −u_j} if u_j < ε and from {−ε, 0, 1 − u_j} if u_j > 1 − ε (so W_i stays in
   [0, 1]).
2. Per dimension n, the mean values Avg₋, Avg₀, Avg₊ of the W_i whose n-th perturbation is
   negative / zero / positive (grouped by the sign of the actual Δ, so −u_j = 0 counts as zero).
   An empty group's mean is taken as Avg₀ (or V(U) if that is empty too) — a choice the thesis
   does not need to make for t = 30 away from the bounds; at a bound it means "do not push out".
3. D_n = 0 if Avg₀ > Avg₋ and Avg₀ > Avg₊, else Avg₊ − Avg₋ (eq. 3.13).
4. Candidate U' = U + η D/‖D‖, clipped to [0, 1]. If V(U') < V(U): reject, nFails += 1,
   η ← η/√2; else accept U ← U', nFails ← 0, η ← η₀ (ties are accepted, as in Algorithm 1).
   ‖D‖ = 0, or a candidate that the clipping leaves equal to U, counts as a rejection.
5. Stop when nIter = max_iter or nFails = max_fails.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from numbers import Integral, Real
from typing import Callable

import numpy as np
from sklearn.base import BaseEstimator

from motorlab._sklearn import Interval


@dataclass
class LocalSearchResult:
    """Outcome of one run.

    u : (d,) final policy; value : V(u); iterations : loop iterations (Algorithm 1's nIter);
    evaluations : pose_fn calls (1 initial + t per iteration + 1 candidate per iteration);
    wall_s : seconds; stopped_by : "max_fails" | "max_iter"; value_history : (iterations+1,)
    V of the current policy after each iteration (entry 0 = start); u_history :
    (iterations+1, d); eta_history : (iterations,) step size used; accepted : (iterations,) bool;
    extra["errors"] : (avg, max) error_fn of the pose the search last accepted for u.
    """

    u: np.ndarray
    value: float
    iterations: int
    evaluations: int
    wall_s: float
    stopped_by: str
    value_history: np.ndarray
    u_history: np.ndarray
    eta_history: np.ndarray
    accepted: np.ndarray
    extra: dict = field(default_factory=dict)


class KohlStoneLocalSearch(BaseEstimator):
    """Algorithm 1 of the thesis (see module docstring).

    Parameters
    ----------
    n_perturbations : int — t, random policies per gradient estimate (thesis 30).
    epsilon : float — ε, perturbation size per dimension (thesis 0.01).
    eta0 : float — η₀, initial / reset step length (thesis 0.1).
    max_fails : int — stop after this many consecutive rejections (thesis 10).
    max_iter : int — iteration cap (thesis: maxIter, unspecified).
    accept_ties : bool — Algorithm 1 accepts a candidate unless V(U') < V(U), i.e. ties are
        accepted (True, the thesis). On a plant with exact plateaus (our face: a slack, weakly
        activated fibre has no effect) a converged policy can then wander on V = 0 until
        max_iter; False rejects ties (V(U') ≤ V(U)) and stops after max_fails instead.
    """

    _parameter_constraints = {   # scikit-learn's constraint system (pipeline.schema checks it)
        "n_perturbations": [Interval(Integral, 1, 100000, closed="both")],
        "epsilon": [Interval(Real, 1e-9, 0.5, closed="both")],
        "eta0": [Interval(Real, 1e-9, 10.0, closed="both")],
        "max_fails": [Interval(Integral, 1, 100000, closed="both")],
        "max_iter": [Interval(Integral, 1, 10 ** 7, closed="both")],
        "accept_ties": ["boolean"],
    }

    def __init__(self, *, n_perturbations: int = 30, epsilon: float = 0.01, eta0: float = 0.1,
                 max_fails: int = 10, max_iter: int = 1000, accept_ties: bool = True):
        self.n_perturbations = n_perturbations
        self.epsilon = epsilon
        self.eta0 = eta0
        self.max_fails = max_fails
        self.max_iter = max_iter
        self.accept_ties = accept_ties

    # -- pieces (public for tests) --------------------------------------------------------------
    def perturbations(self, u: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Δ (t, d) following the boundary rule of §3.3.1."""
        eps = self.epsilon
        t, d = self.n_perturbations, len(u)
        choice = rng.integers(0, 3, size=(t, d))                 # 0: minus, 1: zero, 2: plus
        minus = np.where(u < eps, -u, -eps)
        plus = np.where(u > 1.0 - eps, 1.0 - u, eps)
        return np.where(choice == 0, minus[None], np.where(choice == 2, plus[None], 0.0))

    @staticmethod
    def adjustment(delta: np.ndarray, values: np.ndarray, v_current: float) -> np.ndarray:
        """D (d,) from perturbations Δ (t, d) and their values (t,) — eq. 3.13."""
        d = delta.shape[1]
        D = np.zeros(d)
        for n in range(d):
            neg, zero, pos = delta[:, n] < 0, delta[:, n] == 0, delta[:, n] > 0
            a0 = values[zero].mean() if zero.any() else v_current
            am = values[neg].mean() if neg.any() else a0
            ap = values[pos].mean() if pos.any() else a0
            if zero.any() and a0 > am and a0 > ap:
                D[n] = 0.0
            else:
                D[n] = ap - am
        return D

    # -- run -------------------------------------------------------------------------------------
    def _improves(self, cand: np.ndarray, Vc: float, U: np.ndarray, V: float) -> bool:
        """Whether the candidate policy ``cand`` (value ``Vc``) replaces ``U`` (value ``V``). A
        step that clipping reduced to nothing is not an update (else a policy at a corner would
        "accept" the null step forever, since ties are accepted)."""
        better = (Vc >= V) if self.accept_ties else (Vc > V)
        return bool(better) and not np.array_equal(cand, U)

    def run(self, u0: np.ndarray, *, pose_fn: Callable[[np.ndarray], np.ndarray],
            error_fn: Callable[[np.ndarray], tuple[float, float]], rng: np.random.Generator,
            pose_batch_fn: Callable[[np.ndarray], np.ndarray] | None = None,
            pose_near_fn: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
            progress: Callable[[int, float], None] | None = None) -> LocalSearchResult:
        """Maximise V(U) = −½ Σ error_fn(pose_fn(U)) from u0 (clipped to [0, 1]).

        ``pose_batch_fn(W)`` (t, d) → poses, if given, evaluates the t perturbations at once.
        ``pose_near_fn(W, U)`` (t, d), (d,) → poses, if given, evaluates the perturbations *and*
        the candidate warm-started from the current policy U (a simulator continuing from its
        current state; poses then carry the solver's tolerance as noise). ``progress(iteration,
        value)`` is called after every iteration.
        """
        self._validate_params()   # on use, as scikit-learn's fit (the config was checked at compose)
        t0 = time.perf_counter()
        U = np.clip(np.asarray(u0, dtype=float), 0.0, 1.0)
        errors = tuple(error_fn(pose_fn(U)))      # (avg, max) of the current policy's pose
        V = float(-0.5 * (errors[0] + errors[1]))
        evals = 1
        eta = self.eta0
        n_iter, n_fails = 0, 0
        vh, uh, eh, acc = [V], [U.copy()], [], []
        while n_iter < self.max_iter and n_fails < self.max_fails:
            delta = self.perturbations(U, rng)
            W = U[None] + delta
            vals = _perturbation_values(W, U, error_fn, pose_fn, pose_batch_fn, pose_near_fn)
            evals += len(W)
            D = self.adjustment(delta, vals, V)
            norm = float(np.linalg.norm(D))
            eh.append(eta)
            accepted = False
            if norm > 0.0:
                cand = np.clip(U + eta * D / norm, 0.0, 1.0)
                ec = tuple(error_fn(pose_near_fn(cand[None], U)[0] if pose_near_fn is not None
                                    else pose_fn(cand)))
                Vc = float(-0.5 * (ec[0] + ec[1]))
                evals += 1
                accepted = self._improves(cand, Vc, U, V)
            if accepted:
                U, V, errors = cand, Vc, ec
                n_fails = 0
                eta = self.eta0
            else:
                n_fails += 1
                eta = eta / np.sqrt(2.0)
            acc.append(accepted)
            n_iter += 1
            vh.append(V)
            uh.append(U.copy())
            if progress is not None:
                progress(n_iter, V)
        return LocalSearchResult(
            u=U, value=V, iterations=n_iter, evaluations=evals,
            wall_s=time.perf_counter() - t0,
            stopped_by="max_fails" if n_fails >= self.max_fails else "max_iter",
            value_history=np.array(vh), u_history=np.array(uh), eta_history=np.array(eh),
            accepted=np.array(acc, dtype=bool), extra={"errors": errors})


def _perturbation_values(W: np.ndarray, U: np.ndarray,
                         error_fn: Callable[[np.ndarray], tuple[float, float]],
                         pose_fn: Callable[[np.ndarray], np.ndarray],
                         pose_batch_fn: Callable[[np.ndarray], np.ndarray] | None,
                         pose_near_fn: Callable[[np.ndarray, np.ndarray], np.ndarray] | None
                         ) -> np.ndarray:
    """(t,) values V = −½ (avg + max error) of the perturbed policies ``W`` (t, d): warm-started
    from ``U`` when the simulator can (``pose_near_fn``), else in one batch, else one by one."""
    def value(pose) -> float:
        e_avg, e_max = error_fn(pose)
        return float(-0.5 * (e_avg + e_max))

    if pose_near_fn is not None:
        return np.array([value(p) for p in pose_near_fn(W, U)])
    if pose_batch_fn is not None:
        return np.array([value(p) for p in pose_batch_fn(W)])
    return np.array([value(pose_fn(w)) for w in W])
