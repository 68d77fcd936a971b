"""The MuJoCo index finger of thesis chapters 4–5: :class:`Finger` = :class:`MjcfPlant` on
``finger.xml`` (via ``scene.xml`` or ``tablet.xml``) with the finger's own defaults.

Model, parameters and their sources: ``plants/finger/README.md``.
"""
from __future__ import annotations

from pathlib import Path
from typing import Literal

from sklearn.utils._param_validation import StrOptions

from plants.mjcf import MjcfPlant, workspace_figure

__all__ = ["Finger", "VARIANTS", "MUSCLES", "workspace_figure"]

HERE = Path(__file__).resolve().parent
#: variant → MJCF file (relative to the repository root)
VARIANTS: dict[str, str] = {
    "free": "plants/finger/scene.xml",      # fingertip free in 3-D (chapter 4, 3-D circle)
    "tablet": "plants/finger/tablet.xml",   # fingertip held on a horizontal plane (2-D circle)
}
MUSCLES = ("DI", "EDC", "FDP", "FDS", "LU", "PI")


class Finger(MjcfPlant):
    """Index finger, 4 DoF, six muscles (``DI, EDC, FDP, FDS, LU, PI``); q = fingertip (m).

    Parameters
    ----------
    variant : "free" or "tablet" — the fingertip moves freely, or is held on the horizontal
        plane through its rest position (thesis §5.1 2-D task).
    extra_gain_activations : list of dict — named activations for gain scheduling (thesis
        §5.4: EDC alone, EDC + lumbrical).
    The other parameters are those of :class:`plants.mjcf.MjcfPlant` (settling criterion,
    threads); model, site (``fingertip``), actuators (all six) and keyframe (``home``) are fixed.
    """

    _parameter_constraints = {
        "variant": [StrOptions(set(VARIANTS))],
        **{k: v for k, v in MjcfPlant._parameter_constraints.items()
           if k not in ("model", "site", "actuators", "keyframe")},
    }

    def __init__(self, *, variant: Literal["free", "tablet"] = "free", speed_tol: float = 5e-4,
                 act_tol: float = 1e-3, hold_time: float = 0.02, min_time: float = 0.05,
                 max_time: float = 3.0, chunk_time: float = 0.05, limit_margin: float = 0.01,
                 n_threads: int = 2,
                 extra_gain_activations: list[dict[str, float]] = [  # noqa: B006 (never mutated)
                     {"EDC": 1.0}, {"EDC": 1.0, "LU": 1.0}]):
        if variant not in VARIANTS:
            raise ValueError(f"Finger: variant={variant!r} is not one of {sorted(VARIANTS)}")
        self.variant = variant
        super().__init__(model=VARIANTS[variant], site="fingertip", actuators=list(MUSCLES),
                         keyframe="home", speed_tol=speed_tol, act_tol=act_tol,
                         hold_time=hold_time, min_time=min_time, max_time=max_time,
                         chunk_time=chunk_time, limit_margin=limit_margin, n_threads=n_threads,
                         extra_gain_activations=extra_gain_activations)
