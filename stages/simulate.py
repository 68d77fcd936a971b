"""Simulate stage: equilibria of a plant for a design of constant activations."""
from __future__ import annotations

import numpy as np

from motorlab.plants.base import SETTLE_REASONS, has_ability
from motorlab.stages.common import null_progress


def _bounds(plant, U: np.ndarray, bounds: dict | None = None) -> np.ndarray:
    lo, hi = plant.activation_bounds() if bounds is None else (np.asarray(bounds["low"], dtype=float),
                                                                np.asarray(bounds["high"], dtype=float))
    if U.ndim != 2 or U.shape[1] != len(plant.muscles):
        raise ValueError(f"design has shape {U.shape}, but the plant has {len(plant.muscles)} "
                         f"actuators ({', '.join(plant.muscles)})")
    return lo + np.clip(U, 0.0, 1.0) * (hi - lo)


def equilibria(*, design: np.ndarray, plant, bounds: dict | None = None, chunk: int = 2000,
               progress=null_progress) -> dict:
    """Settle every activation of ``design`` (n, m) in [0, 1], mapped onto the box ``bounds``
    (the ``design_range`` stage's ``low`` / ``high``, control units; default the plant's
    ctrlrange, which is also the stage's default): ``u = low + design (high - low)``.

    Returns a dict of per-sample arrays (the engine concatenates them over shards): ``u`` (n, m),
    ``q`` (n, dim q) in metres, ``converged`` (n,) bool, ``steps`` (n,) int, ``reason`` (n,)
    int8 (why the row ended, an index into :data:`motorlab.plants.base.SETTLE_REASONS`: 0 settled,
    1 moving at the cap, 2 oscillating at the cap; plants that do not tell get 0 / 1 from
    ``converged``), and ``at_limit`` (n,) bool where the plant can tell (MJCF plants).
    Unconverged samples are kept but flagged; stages downstream use ``converged`` to select. A
    sample whose state is not finite (reason ``unstable``) raises (the stage fails and is not
    cached) — NaNs never enter the data set.
    """
    U = _bounds(plant, np.asarray(design, dtype=float), bounds)
    n = U.shape[0]
    qs, conv, steps, limits, reasons = [], [], [], [], []
    has_limits = has_ability(plant, "joint_limits")
    with progress(total=n, desc="settle") as bar:
        for i in range(0, n, chunk):
            if has_limits:
                eq, states = plant.settle_states(U[i:i + chunk])
                limits.append(np.asarray(plant.limit_mask(states), dtype=bool))
            else:
                eq = plant.settle_batch(U[i:i + chunk])
            if not np.all(np.isfinite(eq.q)):
                bad = int(np.count_nonzero(~np.all(np.isfinite(eq.q), axis=1)))
                from motorlab.plants.base import UnstableSimulation

                raise UnstableSimulation(f"{bad} sample(s) in rows {i}..{i + len(eq.q) - 1} gave a "
                                         "non-finite state (reason: unstable)")
            qs.append(eq.q)
            conv.append(eq.converged)
            steps.append(eq.steps)
            r = getattr(eq, "reason", None)
            reasons.append(np.asarray(r, dtype=np.int8) if r is not None else
                           np.where(np.asarray(eq.converged, dtype=bool), 0,
                                    SETTLE_REASONS.index("moving")).astype(np.int8))
            bar.update(len(eq.q))
    out = {"u": U, "q": np.concatenate(qs), "converged": np.concatenate(conv).astype(bool),
           "steps": np.concatenate(steps).astype(np.int64), "reason": np.concatenate(reasons)}
    if has_limits:
        out["at_limit"] = np.concatenate(limits)   # equilibrium rests on a joint limit
    return out


def targets(*, data: dict, n: int, rng: np.random.Generator) -> dict:
    """Test targets as the thesis builds them: the mean of a random training configuration and the
    three that follow it in sampling order (converged samples only)."""
    from motorlab.stages.design import test_targets

    ok = np.asarray(data["converged"], dtype=bool)
    q = np.asarray(data["q"])[ok]
    out = test_targets(q=q, n=n, rng=rng)
    return {"q": np.asarray(out["q"], dtype=float), "start": np.asarray(out["start"], dtype=np.int64)}
