"""The selections' trial spec (``params.ch5.trial`` → the select stages' ``trial_laps``), checked
for its form alone — no task, no workspace, standard library only — so that the plan can refuse a
bad spec before anything runs (the tracking stages' ``PLAN_CHECKS``). Where the trial lies
(:func:`motorlab.stages.tracking_trial.trial_task`) is decided at run time, from the evaluation circle.
"""
from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

#: The fields of a trial spec given as a mapping.
TRIAL_FIELDS = ("laps", "radius_scale", "centre_shift", "direction", "phase")

_FORM = ("a number of laps of the evaluation circle (> 0), a mapping with any of "
         f"{', '.join(TRIAL_FIELDS)}, or a non-empty list of those")


def _number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(float(v))


def check_trial_spec(spec: Any) -> None:
    """ValueError naming what is wrong with a trial spec and what is allowed; None passes
    (the evaluation task's own laps)."""
    if spec is None:
        return
    if isinstance(spec, Sequence) and not isinstance(spec, (str, bytes)):
        if not spec:
            raise ValueError(f"trial: an empty list; allowed: {_FORM}")
        for i, part in enumerate(spec):
            if isinstance(part, Sequence) and not isinstance(part, (str, bytes)):
                raise ValueError(f"trial[{i}]: a list inside the list; allowed: {_FORM}")
            try:
                check_trial_spec(part)
            except ValueError as e:
                raise ValueError(str(e).replace("trial", f"trial[{i}]", 1)) from None
        return
    if _number(spec):
        spec = {"laps": spec}
    if not isinstance(spec, Mapping):
        raise ValueError(f"trial: {spec!r} is not allowed; allowed: {_FORM}")
    unknown = sorted(set(spec) - set(TRIAL_FIELDS))
    if unknown:
        raise ValueError(f"trial: unknown field(s) {unknown}; known: {list(TRIAL_FIELDS)}")
    laps = spec.get("laps")
    if laps is not None and not (_number(laps) and laps > 0):
        raise ValueError(f"trial.laps: a number > 0, got {laps!r}")
    scale = spec.get("radius_scale")
    if scale is not None and not (_number(scale) and scale > 0):
        raise ValueError(f"trial.radius_scale: > 0, got {scale!r}")
    shift = spec.get("centre_shift")
    if shift is not None and not (_number(shift) or (
            isinstance(shift, Sequence) and not isinstance(shift, str) and len(shift) == 2 and all(_number(x) for x in shift))):
        raise ValueError(f"trial.centre_shift: a number or two numbers, got {shift!r}")
    direction = spec.get("direction")
    if direction is not None and (isinstance(direction, bool) or direction not in (-1, 1)):
        raise ValueError(f"trial.direction: +1 or -1, got {direction!r}")
    phase = spec.get("phase")
    if phase is not None and not _number(phase):
        raise ValueError(f"trial.phase: a number (radians), got {phase!r}")
