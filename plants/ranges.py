"""Design ranges against a plant's ctrlrange: the plant's own check (``design.low`` /
``design.high``, a plant's ``design_low`` / ``design_high``), used by the plants, by the
``design_range`` stage and — through :meth:`check_design_range` on a plant — by ``plan``."""
from __future__ import annotations

import math
from collections.abc import Sequence
from numbers import Real

import numpy as np


def _range_values(low, high) -> None:
    """Plant-free checks of ``design.low`` / ``design.high``: numbers, or one number per actuator
    (``high`` may be ``"auto"``). Raises ValueError naming the option and what is allowed."""
    for name, v in (("low", low), ("high", high)):
        if v is None or (name == "high" and isinstance(v, str) and v == "auto"):
            continue
        allowed = ("a number or a list of numbers (one per actuator)"
                   + (", or auto" if name == "high" else ""))
        vals = v if isinstance(v, (list, tuple, np.ndarray)) else [v]
        if len(vals) == 0 or not all(isinstance(x, (Real, np.floating, np.integer))
                                     and not isinstance(x, bool) for x in vals):
            raise ValueError(f"{name}: {v!r} is not allowed; allowed: {allowed}")
        if not all(math.isfinite(float(x)) for x in vals):
            raise ValueError(f"{name}: {v!r} is not finite; allowed: {allowed}")


def check_range(low, high, *, actuators: Sequence[str], ctrl_low, ctrl_high,
                keys: tuple[str, str] = ("design.low", "design.high")) -> tuple[np.ndarray, np.ndarray | str]:
    """``design.low`` / ``design.high`` against a plant: each a number or one number per actuator
    (``high`` may be ``"auto"``), ``ctrl_low <= low < high <= ctrl_high`` on every actuator.
    ``None`` means the ctrlrange. Returns ``(low, high)`` as (m,) arrays (``high`` may be
    ``"auto"``); raises ValueError with one line naming the option (``keys``), the value and what
    is allowed."""
    key = {"low": keys[0], "high": keys[1]}
    m = len(actuators)
    clo = np.asarray(ctrl_low, dtype=float).reshape(m)
    chi = np.asarray(ctrl_high, dtype=float).reshape(m)
    try:
        _range_values(low, high)
    except ValueError as e:
        name, _, rest = str(e).partition(": ")
        raise ValueError(f"{key.get(name, name)}: {rest}") from None
    rng_txt = ", ".join(f"{a} [{lo:g}, {hi:g}]" for a, lo, hi in zip(actuators, clo, chi))

    def arr(name: str, v, default: np.ndarray) -> np.ndarray:
        if v is None:
            return default.copy()
        a = np.asarray(v, dtype=float)
        if a.ndim == 0:
            return np.full(m, float(a))
        if a.shape != (m,):
            raise ValueError(f"{key[name]}: {_show(v)} has {a.size} entries; allowed: a "
                             f"number or {m} numbers, one per actuator ({', '.join(actuators)})")
        return a

    lo = arr("low", low, clo)
    auto = isinstance(high, str)
    hi = chi.copy() if auto else arr("high", high, chi)
    for name, a in (("low", lo), ("high", hi)):
        if auto and name == "high":
            continue
        below = np.flatnonzero(a < clo - 1e-12)
        above = np.flatnonzero(a > chi + 1e-12)
        bad = below if below.size else above
        if bad.size:
            j = int(bad[0])
            side = "below its ctrlrange's low end" if below.size else "above its ctrlrange's high end"
            raise ValueError(f"{key[name]}: {_show(low if name == 'low' else high)} puts "
                             f"{actuators[j]} at {a[j]:g}, {side}; allowed: within each "
                             f"actuator's ctrlrange ({rng_txt})")
    if not auto:
        bad = np.flatnonzero(hi <= lo)
        if bad.size:
            j = int(bad[0])
            raise ValueError(f"{key['high']}: {_show(high)} is not above {key['low']} ({_show(low)}) for "
                             f"{actuators[j]} ({hi[j]:g} <= {lo[j]:g}); allowed: low < high on "
                             f"every actuator, within its ctrlrange ({rng_txt})")
    elif np.any(lo >= chi):
        j = int(np.flatnonzero(lo >= chi)[0])
        raise ValueError(f"{key['low']}: {_show(low)} leaves no room above it for {actuators[j]} "
                         f"(ctrlrange high end {chi[j]:g}); allowed: low < ctrlrange high end")
    return lo, ("auto" if auto else hi)


def _show(v) -> str:
    if v is None:
        return "null (the ctrlrange)"
    if isinstance(v, np.ndarray):
        v = v.tolist()
    return repr(v) if isinstance(v, str) else str(v)


def check_plant_range(plant, low, high, *, keys: tuple[str, str] = ("design.low", "design.high"),
                      name: str | None = None) -> None:
    """``low`` / ``high`` against ``plant`` (its actuators and ctrlrange); ``high: auto`` needs a
    plant that reports joint limits. Raises ValueError in one line naming the option at fault."""
    from motorlab.plants.base import has_ability

    lo, hi = plant.activation_bounds()
    check_range(low, high, actuators=tuple(plant.muscles), ctrl_low=lo, ctrl_high=hi, keys=keys)
    if isinstance(high, str) and not has_ability(plant, "joint_limits"):
        raise ValueError(f"{keys[1]}: auto needs a plant that reports joint limits (MJCF plants: "
                         f"plant=finger, plant=mjcf); {name or type(plant).__name__} does not; allowed here: "
                         "a number or one number per actuator")
