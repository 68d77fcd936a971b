"""System identification for the hierarchical controller (thesis §5.1.1, §5.2, §5.4).

Everything here talks to a plant only through ``get_state / set_state / step / config /
config_velocity / reset / activation_bounds`` of :class:`motorlab.plants.base.Plant`, and restores the
plant's state after probing it.

Conventions
-----------
* Controller step Δt (``dt``, s) — thesis: 3 ms.
* AVM ``R`` (d, m): column i = velocity change (m/s) after one controller step with muscle i
  fully on, minus that with zero activation (Algorithm 2). "Fully on" is the upper activation
  bound and "zero" the lower bound; if the bounds are not [0, 1] the column is divided by
  (hi − lo) so that R·u stays the velocity change of activation u.
* Gains: ``kp`` (1/s·step, multiplies position error in m → velocity change in m/s) and ``kd``
  in the thesis's convention *before* ×Δt/2: the velocity term of eq. 5.1 is
  ``kd·(Δt/2)·(q̇_r − q̇)``. :func:`estimate_gains` solves for the effective coefficient
  ``kd_eff = kd·Δt/2`` and reports both.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from motorlab.controllers.interp import IDWInterpolator
from motorlab.controllers.steps import check_control_step

__all__ = [
    "DURATIONS_MS", "identify_avm", "estimate_gains", "settle", "maximin_lhs",
    "avm_locations", "gains_locations", "extra_gain_activations", "GainsEstimate",
    "state_config", "avm_interpolator", "identify_carry_over", "pulse_response",
]

#: Thesis §5.4: cumulative application times (ms) of each gains-location activation.
DURATIONS_MS: tuple[int, ...] = (50, 100, 200, 300, 400, 600, 800, 1000, 1300, 1600, 2000)


def _bounds(plant) -> tuple[np.ndarray, np.ndarray]:
    lo, hi = plant.activation_bounds()
    return np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)


def identify_avm(plant, state: np.ndarray, dt: float = 0.003,
                 probe_steps: int = 1) -> np.ndarray:
    """Algorithm 2: the activation-velocity matrix at a plant state.

    Parameters
    ----------
    plant : Plant.
    state : plant state (as returned by ``plant.get_state()``) to probe from.
    dt : controller step (s).
    probe_steps : int ≥ 1 — hold each probe activation for this many controller steps and
        divide the velocity difference by it (1 = the thesis's Algorithm 2). Not in the
        thesis: with muscle activation dynamics (the finger's 10 ms rise) one 3 ms step sees
        only the start of a muscle's effect, so R under-predicts what a held activation does
        per step; a 2–3-step probe gives the per-step average over the activation's rise.

    Returns
    -------
    R : (d, m) — column i = (q̇ after ``probe_steps`` steps with u = e_i (fully on) − q̇ after
        as many steps with u = 0) / probe_steps, divided by (hi_i − lo_i).
    """
    if not (isinstance(probe_steps, (int, np.integer)) and not isinstance(probe_steps, bool)
            and probe_steps >= 1):
        raise ValueError(f"identify_avm: probe_steps must be an integer ≥ 1, got "
                         f"{probe_steps!r}")
    check_control_step(plant, dt, "the AVM probe step (params.dt)")
    lo, hi = _bounds(plant)
    m = lo.size
    n = int(probe_steps)
    dt = dt * n
    plant.set_state(state)
    plant.step(lo.copy(), dt)
    qd0 = np.asarray(plant.config_velocity(), dtype=float)
    R = np.empty((qd0.size, m))
    for i in range(m):
        u = lo.copy()
        u[i] = hi[i]
        plant.set_state(state)
        plant.step(u, dt)
        R[:, i] = (np.asarray(plant.config_velocity(), dtype=float) - qd0) / (hi[i] - lo[i])
    plant.set_state(state)
    return R / n if n > 1 else R


def identify_carry_over(plant, state: np.ndarray, dt: float = 0.003,
                        probe_steps: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Algorithm 2 with one more step: the AVM R and the carry-over matrix A of the one-step
    model (beyond the thesis)::

        q̇_{t+1} − q̇⁰_{t+1} = A (q̇_t − q̇⁰_t) + R (u_t − lo)

    (q̇⁰: the response with every muscle at its lower bound). The thesis's eq. 5.1 is A = I: a
    step's activation changes the velocity within that step and the change persists. From
    the same probes as :func:`identify_avm` — u = e_i (fully on) for one probe of
    ``probe_steps`` controller steps, then the lower bound for as long — the deviations after
    the first probe are the columns of R (ΔV₁ = R), those after the second A ΔV₁ = ΔV₂, and
    A = ΔV₂ ΔV₁⁺ (least squares over the m ≥ d muscles). On muscles with activation dynamics
    the velocity keeps rising after the pulse (A > I: activation carries over); on a plant
    whose velocity decays (a velocity source) A < I.

    Returns
    -------
    R : (d, m) — exactly :func:`identify_avm`'s (the same probes, bit for bit).
    A : (d, d).
    """
    if not (isinstance(probe_steps, (int, np.integer)) and not isinstance(probe_steps, bool)
            and probe_steps >= 1):
        raise ValueError(f"identify_carry_over: probe_steps must be an integer ≥ 1, got "
                         f"{probe_steps!r}")
    check_control_step(plant, dt, "the AVM probe step (params.dt)")
    lo, hi = _bounds(plant)
    m = lo.size
    n = int(probe_steps)
    h = dt * n
    plant.set_state(state)
    plant.step(lo.copy(), h)
    qd0 = np.asarray(plant.config_velocity(), dtype=float)
    plant.step(lo.copy(), h)
    qd0b = np.asarray(plant.config_velocity(), dtype=float)
    V1 = np.empty((qd0.size, m))
    V2 = np.empty((qd0.size, m))
    for i in range(m):
        u = lo.copy()
        u[i] = hi[i]
        plant.set_state(state)
        plant.step(u, h)
        V1[:, i] = (np.asarray(plant.config_velocity(), dtype=float) - qd0) / (hi[i] - lo[i])
        plant.step(lo.copy(), h)
        V2[:, i] = (np.asarray(plant.config_velocity(), dtype=float) - qd0b) / (hi[i] - lo[i])
    plant.set_state(state)
    A = np.linalg.lstsq(V1.T, V2.T, rcond=None)[0].T
    return (V1 / n if n > 1 else V1), A


def pulse_response(plant, state: np.ndarray, i: int, dt: float = 0.003,
                   n_steps: int = 10) -> np.ndarray:
    """Velocity deviation (n_steps, d) after a one-step pulse of muscle ``i`` (fully on for
    one controller step, then the lower bound), relative to the all-lower-bound response,
    per unit activation: row 0 is R e_i. What :func:`identify_carry_over`'s model predicts as
    A^k R e_i (and the thesis's one-step model as R e_i for every k)."""
    lo, hi = _bounds(plant)
    plant.set_state(state)
    base = []
    for _ in range(n_steps):
        plant.step(lo.copy(), dt)
        base.append(np.asarray(plant.config_velocity(), dtype=float).copy())
    u = lo.copy()
    u[i] = hi[i]
    plant.set_state(state)
    out = []
    for k in range(n_steps):
        plant.step(u if k == 0 else lo.copy(), dt)
        out.append(np.asarray(plant.config_velocity(), dtype=float) - base[k])
    plant.set_state(state)
    return np.asarray(out) / (hi[i] - lo[i])


@dataclass(frozen=True)
class GainsEstimate:
    """Result of :func:`estimate_gains` (Algorithm 3) at one state.

    kp : float — position gain; kd : float — velocity gain before ×Δt/2 (thesis convention);
    kd_eff : float — kd·Δt/2, the coefficient actually multiplying (q̇_r − q̇);
    residual : float — ‖V̂ − [ΔQ ΔQ̇][kp; kd_eff]‖ (m/s); rel_residual : residual / ‖V̂‖.
    """

    kp: float
    kd: float
    kd_eff: float
    residual: float
    rel_residual: float


def estimate_gains(plant, state: np.ndarray, R: np.ndarray, dt: float = 0.003,
                   A: np.ndarray | None = None) -> GainsEstimate:
    """Algorithm 3: PD gains at a plant state by non-negative least squares.

    For each muscle i: apply u = e_i (fully on) for one controller step from ``(q, q̇)`` to reach
    ``(q̃_i, q̃̇_i)``; the ideal feedback command that would produce e_i is ``v̂_i = R e_i``
    (R = the controller's AVM at q). Stack Δq_i = q̃_i − q, Δq̇_i = q̃̇_i − q̇, v̂_i over i and
    solve ``min ‖[ΔQ ΔQ̇] [kp; kd_eff] − V̂‖`` with kp, kd_eff ≥ 0 (scipy.optimize.nnls).

    Closed form on the linear toy plant (the test oracle)
    -----------------------------------------------------
    With state x = [q − q0, q̇] and the exact zero-order-hold step of length h = Δt,
    ``x⁺ = A_h x + B_h u`` (``ToyPlant._discrete(h)``; sub-stepping composes to the same map),
    so for u = e_i::

        Δq_i = [(A_h − I) x]_q + (B_h)_q e_i,     Δq̇_i = [(A_h − I) x]_q̇ + (B_h)_q̇ e_i,

    and, with R = true_avm(h) = (B_h)_q̇ (what Algorithm 2 identifies), v̂_i = (B_h)_q̇ e_i.
    Writing a = stack(Δq_i), b = stack(Δq̇_i), y = stack(v̂_i), the NNLS solution is the
    unconstrained least-squares solution of the 2×2 normal equations

        [a·a  a·b] [kp    ]   [a·y]
        [a·b  b·b] [kd_eff] = [b·y]

    when both entries are ≥ 0, otherwise the better of the one-column fits
    (max(0, a·y/a·a), 0) and (0, max(0, b·y/b·b)).

    Degenerate case. At rest at the origin ((A_h − I)x = 0) with the toy's isotropic K, D,
    (B_h)_q = c·(B_h)_q̇ for a scalar c (≈ Δt/2), so a = c·b and y = b: every
    (kp, kd_eff) with c·kp + kd_eff = 1, kp, kd_eff ≥ 0 fits exactly. We then return the
    minimum-norm solution in column-normalised coordinates (equal contributions):
    kp = 1/(2c), kd_eff = 1/2 (so kd = 1/Δt · (Δt/2)/c ≈ kp in the thesis convention).

    With the carry-over model (``A`` (d, d)) the controller asks the QP for
    R u = v − (A − I) q̇, so the feedback command that produces e_i is
    v̂_i = R e_i + (A − I) q̇ (A = None or I: the thesis's v̂_i = R e_i).

    Returns
    -------
    GainsEstimate (kd reported before ×Δt/2: kd = kd_eff·2/Δt).
    """
    check_control_step(plant, dt, "the gains probe step (params.dt)")
    from scipy.optimize import nnls

    lo, hi = _bounds(plant)
    m = lo.size
    plant.set_state(state)
    q = np.asarray(plant.config(), dtype=float).copy()
    qd = np.asarray(plant.config_velocity(), dtype=float).copy()
    dQ, dQd, V = [], [], []
    for i in range(m):
        u = lo.copy()
        u[i] = hi[i]
        plant.set_state(state)
        plant.step(u, dt)
        dQ.append(np.asarray(plant.config(), dtype=float) - q)
        dQd.append(np.asarray(plant.config_velocity(), dtype=float) - qd)
        V.append(R @ u if A is None else R @ u + (A @ qd - qd))
    plant.set_state(state)
    A = np.column_stack([np.concatenate(dQ), np.concatenate(dQd)])
    y = np.concatenate(V)
    # Column scaling keeps NNLS well conditioned (Δq ~ Δt·Δq̇); undone afterwards.
    s = np.linalg.norm(A, axis=0)
    s[s == 0] = 1.0
    As = A / s
    x, res = nnls(As, y)
    # Tie-break for a degenerate fit (Δq ∥ Δq̇, e.g. from rest when the passive dynamics are
    # isotropic: every point of a segment is an exact NNLS minimiser and NNLS would return a
    # rounding-dependent vertex): take the minimum-norm minimiser in column-normalised
    # coordinates, i.e. position and velocity terms contribute equally.
    sv = np.linalg.svd(As, compute_uv=False)
    if sv[-1] <= 1e-9 * sv[0]:
        x_mn = np.linalg.lstsq(As, y, rcond=1e-9)[0]
        if np.all(x_mn >= 0):
            x = x_mn
    x = x / s
    ny = float(np.linalg.norm(y))
    return GainsEstimate(kp=float(x[0]), kd=float(x[1] * 2.0 / dt), kd_eff=float(x[1]),
                         residual=float(res), rel_residual=float(res / ny) if ny > 0 else 0.0)


def _speed_tol(plant, tol: float | None) -> float:
    if tol is not None:
        return float(tol)
    for name in ("settle_tol", "speed_tol"):  # toy: settle_tol; MjcfPlant: speed_tol (m/s)
        val = getattr(plant, name, None)
        if val:
            return float(val)
    return 1e-4


def settle(plant, u: np.ndarray, *, chunk: float = 0.05, max_time: float = 2.0,
           tol: float | None = None) -> tuple[np.ndarray, bool, float]:
    """Reset the plant and apply constant u in ``chunk``-second pieces until |q̇| < tol.

    Returns (state, converged, time_s). ``tol`` defaults to ``plant.settle_tol`` or
    ``plant.speed_tol`` (m/s), else 1e-4 m/s. The plant is left at the returned state.
    (Only the configuration speed is checked, at ``chunk`` boundaries: a cheaper criterion
    than a plant's own ``settle``, enough to pick stationary probe locations.)
    """
    tol = _speed_tol(plant, tol)
    plant.reset()
    t = 0.0
    while t < max_time - 1e-12:
        h = min(chunk, max_time - t)
        plant.step(u, h)
        t += h
        if np.linalg.norm(plant.config_velocity()) < tol:
            return plant.get_state(), True, t
    return plant.get_state(), False, t


def maximin_lhs(n: int, lo: np.ndarray, hi: np.ndarray, rng: np.random.Generator,
                n_candidates: int = 20) -> np.ndarray:
    """Maximin Latin hypercube: the best of ``n_candidates`` random LHS designs by minimum
    pairwise distance (in unit-cube coordinates), scaled to [lo, hi]. Shape (n, m)."""
    from scipy.spatial.distance import pdist
    from scipy.stats import qmc

    lo = np.asarray(lo, float)
    hi = np.asarray(hi, float)
    m = lo.size
    best, best_d = None, -1.0
    for _ in range(max(1, n_candidates)):
        X = qmc.LatinHypercube(d=m, seed=rng).random(n)
        d = float(pdist(X).min()) if n > 1 else 0.0
        if d > best_d:
            best, best_d = X, d
    return lo + best * (hi - lo)


def avm_locations(plant, *, n: int, rng: np.random.Generator, max_time: float = 2.0,
                  tol: float | None = None, progress: Callable | None = None):
    """Stationary configurations for the AVM table (thesis §5.2: 154 of them).

    Choice (the thesis does not say how its 154 activations were picked): a maximin Latin
    hypercube of ``n`` activations over the activation box; each is applied from the reset
    state until the plant is stable (:func:`settle`), and the settled *state* is kept.

    Returns
    -------
    U : (n, m) activations; states : list of n plant states; converged : (n,) bool.
    """
    lo, hi = _bounds(plant)
    U = maximin_lhs(n, lo, hi, rng)
    states, conv = [], np.zeros(n, dtype=bool)
    for j, u in enumerate(U):
        s, c, _ = settle(plant, u, max_time=max_time, tol=tol)
        states.append(s)
        conv[j] = c
        if progress is not None:
            progress(1)
    plant.reset()
    return U, states, conv


def extra_gain_activations(plant, n: int, rng: np.random.Generator) -> np.ndarray:
    """The M extra gains-location activations (thesis: EDC alone or EDC + lumbrical).

    ``plant.extra_gain_activations`` is a list of dicts muscle-name → value, e.g.
    ``[{"EDC": 1}, {"EDC": 1, "LU": 1}]``. Activation j uses pattern j mod len(list), scaled by
    one random level s ~ U(0.1, 1) per activation (so the pattern's ratio is kept and the sweep
    covers weak to full contraction), then clipped into the activation box. A plant without
    the attribute (or with an empty list) gets none: shape (0, m).
    """
    lo, hi = _bounds(plant)
    patterns = list(getattr(plant, "extra_gain_activations", None) or [])
    if n <= 0 or not patterns:
        return np.zeros((0, lo.size))
    names = list(plant.muscles)
    U = np.tile(lo, (n, 1))
    levels = rng.uniform(0.1, 1.0, size=n)
    for j in range(n):
        for name, val in patterns[j % len(patterns)].items():
            if name not in names:
                raise ValueError(f"extra_gain_activations names unknown muscle {name!r}; "
                                 f"muscles are {names}")
            i = names.index(name)
            U[j, i] = lo[i] + levels[j] * float(val) * (hi[i] - lo[i])
    return np.clip(U, lo, hi)


def gains_locations(plant, *, U: np.ndarray, durations_ms: Sequence[float] = DURATIONS_MS,
                    tol: float | None = None, progress: Callable | None = None):
    """Position-velocity locations for the gains table (thesis §5.4).

    Each activation row of U is applied from the reset state cumulatively up to each of
    ``durations_ms``; the state at every checkpoint is a location. Once the plant is stable
    (|q̇| < tol) at a checkpoint, that location is kept and the activation is abandoned.

    Returns
    -------
    states : list of plant states; source : (N,) int row of U; t_ms : (N,) float checkpoint.
    """
    tol = _speed_tol(plant, tol)
    durations = np.asarray(sorted(durations_ms), dtype=float)
    states, src, tms = [], [], []
    for j, u in enumerate(np.asarray(U, dtype=float)):
        plant.reset()
        t_prev = 0.0
        for t in durations:
            plant.step(u, (t - t_prev) / 1000.0)
            t_prev = t
            states.append(plant.get_state())
            src.append(j)
            tms.append(t)
            if np.linalg.norm(plant.config_velocity()) < tol:
                break
        if progress is not None:
            progress(1)
    plant.reset()
    return states, np.asarray(src, dtype=np.int64), np.asarray(tms, dtype=float)


def state_config(plant, state) -> tuple[np.ndarray, np.ndarray]:
    """(q, q̇) of a stored plant state (sets and leaves the plant at that state)."""
    plant.set_state(state)
    return (np.asarray(plant.config(), dtype=float).copy(),
            np.asarray(plant.config_velocity(), dtype=float).copy())


def avm_interpolator(q: np.ndarray, R: np.ndarray, k: int = 3) -> IDWInterpolator:
    """IDW k-NN interpolator of AVMs (n, d, m) by position q (n, d)."""
    return IDWInterpolator(k=k).fit(q, R)
