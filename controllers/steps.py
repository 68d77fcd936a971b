"""The control step against the plant's integrator step (shared by identification and rollouts).

The check lives with the plants (:func:`motorlab.plants.base.check_control_step`, also a method
of the plants that have a timestep, which is how ``motorlab plan`` runs it before anything runs)."""
from __future__ import annotations

from motorlab.plants.base import check_control_step  # noqa: F401 (the controllers' name for it)
