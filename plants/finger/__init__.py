"""The MuJoCo index finger of thesis chapters 4–5: :class:`Finger` = :class:`MjcfPlant` on
the finger's bones, joints and tendons (``finger_body.xml``) with one of two muscle models
(``muscles_mujoco.xml``: MuJoCo muscles; ``muscles_thesis.xml``: the thesis's piecewise-linear
model), free (``scene*.xml``) or on the tablet (``tablet*.xml``), with the finger's own defaults.

Model, parameters and their sources: ``plants/finger/README.md``.
"""
from __future__ import annotations

from pathlib import Path
from typing import Literal

from motorlab._sklearn import StrOptions
from motorlab.plants.mjcf import MjcfPlant

__all__ = ["Finger", "VARIANTS", "MUSCLE_MODELS", "MODEL_FILES", "MUSCLES", "THESIS_MUSCLES"]

HERE = Path(__file__).resolve().parent
#: variant → MJCF file (relative to the repository root)
VARIANTS: dict[str, str] = {
    "free": "plants/finger/scene.xml",      # fingertip free in 3-D (chapter 4, 3-D circle)
    "tablet": "plants/finger/tablet.xml",   # fingertip held on a horizontal plane (2-D circle)
}
#: muscle model → the actuator file it adds to finger_body.xml
MUSCLE_MODELS: dict[str, str] = {
    "mujoco": "plants/finger/muscles_mujoco.xml",   # MuJoCo muscles (activation dynamics, Hill)
    "thesis": "plants/finger/muscles_thesis.xml",   # thesis §4.1: piecewise linear, no dynamics
}
#: (variant, muscles) → the MJCF the plant loads (relative to the repository root)
MODEL_FILES: dict[tuple[str, str], str] = {
    ("free", "mujoco"): VARIANTS["free"], ("tablet", "mujoco"): VARIANTS["tablet"],
    ("free", "thesis"): "plants/finger/scene_thesis.xml",
    ("tablet", "thesis"): "plants/finger/tablet_thesis.xml",
}
MUSCLES = ("DI", "EDC", "FDP", "FDS", "LU", "PI")
#: the thesis muscle model's numbers (README.md, "Thesis muscle model"); muscles_thesis.xml holds
#: them as MuJoCo parameters (tests check the two agree): slope k (N/m), slack length L_s (m),
#: shift at full activation s (m), damping b (N·s/m), tension cap (N). Tension
#: T = max(0, k (L − L_s + s u) + b V), at most the cap.
THESIS_MUSCLES: dict[str, dict[str, float]] = {
    "DI": dict(k=3860.0, slack=0.05342, shift=0.0101, damping=347.4, cap=195.0),
    "EDC": dict(k=464.0, slack=0.13886, shift=0.0979, damping=41.76, cap=227.0),
    "FDP": dict(k=490.0, slack=0.13375, shift=0.12249, damping=44.1, cap=300.0),
    "FDS": dict(k=618.0, slack=0.11134, shift=0.08088, damping=55.62, cap=250.0),
    "LU": dict(k=347.0, slack=0.11386, shift=0.05331, damping=31.23, cap=92.0),
    "PI": dict(k=570.0, slack=0.12265, shift=0.05636, damping=51.3, cap=160.0),
}


class Finger(MjcfPlant):
    """Index finger, 4 DoF, six muscles (``DI, EDC, FDP, FDS, LU, PI``); q = fingertip (m).

    Parameters
    ----------
    variant : "free" or "tablet" — the fingertip moves freely, or is held on the horizontal
        plane through its rest position (thesis §5.1 2-D task).
    muscle_model : "mujoco" or "thesis" — MuJoCo muscles (10 / 40 ms activation dynamics, Hill-type
        curves; the default) or the thesis's model (§4.1: tension piecewise linear in tendon
        length, shifted by activation, no activation state). Same bones, joints, tendons, site.
    extra_gain_activations : list of dict — named activations for gain scheduling (thesis
        §5.4: EDC alone, EDC + lumbrical).
    design_low, design_high : the finger's default design range (None: the ctrlrange, 0–1).
    The other parameters are those of :class:`motorlab.plants.mjcf.MjcfPlant` (settling criterion,
    threads); model, site (``fingertip``), actuators (all six) and keyframe (``home``) are fixed.
    """

    _parameter_constraints = {
        "variant": [StrOptions(set(VARIANTS))],
        "muscle_model": [StrOptions(set(MUSCLE_MODELS))],
        **{k: v for k, v in MjcfPlant._parameter_constraints.items()
           if k not in ("model", "site", "actuators", "keyframe")},
    }

    def __init__(self, *, variant: Literal["free", "tablet"] = "free",
                 muscle_model: Literal["mujoco", "thesis"] = "mujoco", speed_tol: float = 5e-4,
                 act_tol: float = 1e-3, hold_time: float = 0.02, min_time: float = 0.05,
                 max_time: float = 3.0, chunk_time: float = 0.05, limit_margin: float = 0.01,
                 n_threads: int = 2,
                 extra_gain_activations: list[dict[str, float]] = [  # noqa: B006 (never mutated)
                     {"EDC": 1.0}, {"EDC": 1.0, "LU": 1.0}],
                 design_low=None, design_high=None):
        self.variant = variant
        self.muscle_model = muscle_model
        self.speed_tol = speed_tol
        self.act_tol = act_tol
        self.hold_time = hold_time
        self.min_time = min_time
        self.max_time = max_time
        self.chunk_time = chunk_time
        self.limit_margin = limit_margin
        self.n_threads = n_threads
        self.extra_gain_activations = extra_gain_activations
        self.design_low = design_low
        self.design_high = design_high

    # MjcfPlant's parameters that the finger fixes
    site = "fingertip"
    actuators = MUSCLES
    keyframe = "home"

    @property
    def model(self) -> str:
        return MODEL_FILES[self.variant, self.muscle_model]

    def _build(self) -> None:
        if self.variant not in VARIANTS:
            raise ValueError(f"Finger: variant={self.variant!r} is not one of {sorted(VARIANTS)}")
        if self.muscle_model not in MUSCLE_MODELS:
            raise ValueError(f"Finger: muscle_model={self.muscle_model!r} is not one of "
                             f"{sorted(MUSCLE_MODELS)}")
        super()._build()
