"""Automatic selection of controller hyperparameters on a trial task (thesis §5.1.1, §5.3.1).

The thesis picks (K_P, K_D) "from a user-specified set of possibilities, based on which values
gave the best performance on a trial task", and (α, β, γ) "using the same automatic selection
procedure". Here: every candidate is a dict of constructor overrides; each is run closed-loop on
the trial trajectory from the same start state; the best is the one with the lowest average
tracking error (cm) among those that did not diverge (ties → the earlier candidate);
diverged candidates are kept in the table, flagged, and never win. With a ``tolerance`` τ > 0
(used for the smoothing, whose purpose is smoother activations) the best is instead the
smoothest (lowest mean |Δu|) of the candidates whose average error is within (1 + τ) × the
lowest.
"""
from __future__ import annotations

import itertools
from typing import Callable, Sequence

import numpy as np
import pandas as pd

from motorlab.controllers.rollout import rollout

__all__ = ["select_parameters", "gain_candidates", "smoothing_candidates",
           "schedule_candidates", "FAILED_CM", "grid_edges", "extend_grid"]

#: Error recorded for a candidate whose rollout failed before its first step.
FAILED_CM = 1e9


def gain_candidates(kp: Sequence[float], kd: Sequence[float]) -> list[dict]:
    """Grid of {kp, kd} candidates (kd before ×Δt/2)."""
    return [{"kp": float(a), "kd": float(b)} for a, b in itertools.product(kp, kd)]


def smoothing_candidates(weights: Sequence[Sequence[float]]) -> list[dict]:
    """[(α, β, γ), …] → [{alpha, beta, gamma}, …] (each triple must sum to 1)."""
    return [{"alpha": float(a), "beta": float(b), "gamma": float(g)} for a, b, g in weights]


def schedule_candidates(gains_scale: Sequence[float], kd_scale: Sequence[float],
                        weights: Sequence[Sequence[float]] | None = None) -> list[dict]:
    """Grid of {gains_scale, kd_scale[, alpha, beta, gamma]} for a gain-scheduled controller:
    the level and the damping of Algorithm 3's gains, optionally crossed with smoothing
    weights (each triple must sum to 1)."""
    base = [{"gains_scale": float(a), "kd_scale": float(b)}
            for a, b in itertools.product(gains_scale, kd_scale)]
    if not weights:
        return base
    return [{**c, **w} for c, w in itertools.product(base, smoothing_candidates(weights))]


def select_parameters(*, plant, controller, trajectory, candidates: list[dict],
                      tables: dict, equilibria: dict | None = None,
                      rng: np.random.Generator | None = None, start: str = "equilibrium",
                      progress: Callable | None = None,
                      tolerance: float = 0.0,
                      hold_trajectory=None, memo: dict | None = None) -> tuple[dict, pd.DataFrame]:
    """Evaluate each candidate override on the trial trajectory; return (best, table).

    Parameters
    ----------
    plant, controller : the plant and an (unattached or attached) HierarchicalController whose
        other hyperparameters are kept.
    trajectory : trial :class:`motorlab.tasks.Trajectory`.
    candidates : list of dicts of constructor overrides.
    tables : kwargs for ``controller.attach`` (avm_table, gains_table, equilibria, bounds).
    equilibria : start-state equilibrium data (see :func:`motorlab.controllers.rollout.initial_state`).
    rng : Generator; every candidate gets a child with the same seed (common random numbers).
    tolerance : float ≥ 0 — relative slack on the average error within which the smoothest
        candidate wins (0 = the most accurate wins).
    hold_trajectory : a trial :class:`tasks.Trajectory` of still targets (a
        :class:`motorlab.tasks.HoldTask` on other points than the evaluation's) or None. Given, each
        candidate also runs it, and the score (``avg_error_cm``) is the sum of the two average
        errors (``track_error_cm`` + ``hold_error_cm`` columns): the trial then asks for
        holding as well as tracking. None: the tracking error alone (the thesis).
    memo : a dict kept by the caller across calls on the same plant, tables, trajectories and
        start (one selection stage's coordinate steps), or None. A candidate whose controller
        has the same parameters as one run before (e.g. a coordinate step's current choice) takes
        that run's metrics instead of running again: a rollout without disturbances is a
        function of the controller's parameters, so the row is the same bit for bit. With
        disturbances the common random numbers' seed is part of the entry.

    Returns
    -------
    best : dict — the winning overrides; table : DataFrame with one row per candidate
        (override columns, avg_error_cm, max_error_cm, smoothness, mean_activation, diverged,
        rank) in candidate order.
    """
    if not candidates:
        raise ValueError("select_parameters: candidates is empty")
    if not (isinstance(tolerance, (int, float)) and np.isfinite(tolerance) and tolerance >= 0):
        raise ValueError(f"select_parameters: tolerance must be a finite float ≥ 0, got "
                         f"{tolerance!r}")
    seed = None if rng is None else int(rng.integers(2**63 - 1))
    rows = []
    noisy = trajectory.disturbances.active or (
        hold_trajectory is not None and hold_trajectory.disturbances.active)
    for cand in candidates:
        params = {**controller.get_params(), **cand}
        entry = None if memo is None else _memo_entry(type(controller), params, seed if noisy else None)
        if entry is not None and entry in memo:
            rows.append({**cand, **memo[entry]})
            if progress is not None:
                progress(1)
            continue
        c = type(controller)(**params).attach(**tables)
        sub = None if seed is None else np.random.default_rng(seed)
        rec = rollout(plant, c, trajectory, rng=sub, start=start, equilibria=equilibria)
        met = rec["metrics"]
        row = {**cand, **{k: met[k] for k in ("avg_error_cm", "max_error_cm", "smoothness",
                                                "mean_activation", "diverged")}}
        if hold_trajectory is not None:
            sub = None if seed is None else np.random.default_rng(seed)
            hm = rollout(plant, c, hold_trajectory, rng=sub, start=start,
                         equilibria=equilibria)["metrics"]
            te, he = met["avg_error_cm"], hm["avg_error_cm"]
            row["track_error_cm"], row["hold_error_cm"] = te, he
            row["avg_error_cm"] = (te + he) if te is not None and he is not None else None
            row["hold_smoothness"] = hm["smoothness"]
            row["diverged"] = bool(met["diverged"] or hm["diverged"])
        rows.append(row)
        if entry is not None:
            memo[entry] = {k: v for k, v in row.items() if k not in cand}
        if progress is not None:
            progress(1)
    df = pd.DataFrame(rows)
    # A candidate that failed before any step has no error: 1e9 cm keeps the table finite.
    for col in ("avg_error_cm", "max_error_cm", "mean_activation"):
        df[col] = pd.to_numeric(df[col], errors="coerce").fillna(FAILED_CM)
    score = df["avg_error_cm"].where(~df["diverged"], np.inf)
    df["rank"] = score.rank(method="first").astype(int)
    sc = score.to_numpy()
    i = int(np.argmin(sc))
    if tolerance > 0 and np.isfinite(sc[i]):
        near = np.flatnonzero(sc <= sc[i] * (1.0 + tolerance))
        sm = df["smoothness"].to_numpy(dtype=float)[near]
        i = int(near[np.argmin(np.where(np.isfinite(sm), sm, np.inf))])
    df["selected"] = np.arange(len(df)) == i
    best = dict(candidates[i])
    return best, df


def _memo_entry(cls, params: dict, seed) -> bytes | None:
    """The memo key of a controller of class ``cls`` with ``params`` (exact: pickled values,
    so 1 and 1.0 or two float32/float64 arrays are different entries), or None when a value
    cannot be pickled (then the candidate runs)."""
    import pickle

    try:
        return pickle.dumps((cls.__module__, cls.__qualname__, sorted(params.items()), seed))
    except Exception:
        return None


def grid_edges(candidates: list[dict], best: dict,
               keys: Sequence[str] | None = None) -> dict[str, str]:
    """Which numeric grid axes the selected candidate ``best`` sits on the edge of:
    {key: "low" | "high"} for every key (default: every numeric key of the candidates) with at
    least 3 distinct values among ``candidates`` whose selected value is the smallest or the
    largest of them (a 2-value axis has only edges, so it is not flagged)."""
    out = {}
    for k in (keys or list(best)):
        vals = sorted({float(c[k]) for c in candidates if k in c
                       and isinstance(c[k], (int, float)) and not isinstance(c[k], bool)})
        if len(vals) < 3 or k not in best:
            continue
        v = float(best[k])
        if v == vals[0]:
            out[k] = "low"
        elif v == vals[-1]:
            out[k] = "high"
    return out


def extend_grid(values: Sequence[float], side: str, *, floor: float = 0.0) -> list[float]:
    """One more value beyond the ``side`` ("low" | "high") end of a sorted numeric axis, by
    the ratio of its two end values (geometric grids) or their difference (grids through 0);
    a low extension never goes below ``floor``. Returns the new values only ([] if none)."""
    v = sorted(float(x) for x in set(values))
    if side == "high":
        a, b = v[-2], v[-1]
        new = b * (b / a) if a > 0 else b + (b - a)
    else:
        a, b = v[0], v[1]
        new = a * (a / b) if a > 0 else a - (b - a)
        if new < floor or new == a:
            return []
    return [float(new)]
