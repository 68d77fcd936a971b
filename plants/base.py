"""The Plant protocol: what every plant (finger, generic MJCF, face, toy) offers the stages.

Units are SI inside plants (metres, seconds); tables convert to centimetres.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np


class PlantError(RuntimeError):
    """Base class of plant failures."""


class UnstableSimulation(PlantError):
    """The simulation diverged (NaN/Inf state, MuJoCo instability warning)."""


class ConvergenceError(PlantError):
    """A solver (e.g. the face membrane's Newton iteration) failed to converge."""


@dataclass(frozen=True)
class Equilibria:
    """Result of settling a batch of constant activations.

    Attributes
    ----------
    q : (n, dim_q) float array — configuration (e.g. fingertip position, m) at the end.
    converged : (n,) bool — the settling criterion was met before the cap.
    steps : (n,) int — simulator steps taken.
    reason : (n,) int8 or None — why each row ended, an index into :data:`SETTLE_REASONS`
        (``settled``; ``moving``: still moving at the cap, drifting; ``oscillating``: at the cap,
        moving back and forth with little net displacement; ``unstable``: non-finite state or a
        simulator warning). None: the plant does not tell (stages then use ``converged``:
        settled, else moving).
    """

    q: np.ndarray
    converged: np.ndarray
    steps: np.ndarray
    reason: np.ndarray | None = None


#: Why a settling row ended (``Equilibria.reason`` codes, the simulate stage's ``reason``).
SETTLE_REASONS: tuple[str, ...] = ("settled", "moving", "oscillating", "unstable")


@runtime_checkable
class Plant(Protocol):
    """Minimal interface used by every stage.

    ``muscles`` names the actuators (activation order); ``config_names`` names the
    configuration variable's components. ``timestep`` is the simulator step (s); plants without
    dynamics (the face) use 0.
    """

    muscles: tuple[str, ...]
    config_names: tuple[str, ...]
    timestep: float

    def activation_bounds(self) -> tuple[np.ndarray, np.ndarray]: ...
    def reset(self) -> None: ...
    def get_state(self) -> np.ndarray: ...
    def set_state(self, state: np.ndarray) -> None: ...
    def config(self) -> np.ndarray: ...
    def config_velocity(self) -> np.ndarray: ...
    def step(self, u: np.ndarray, duration: float) -> None: ...
    def settle(self, u: np.ndarray) -> tuple[np.ndarray, bool, int]: ...
    def settle_batch(self, U: np.ndarray, progress=None) -> Equilibria: ...
    def model_files(self) -> list[Path]: ...

    # Optional abilities (stages check for them with :func:`has_ability`):
    #   settle_states(U, progress) -> (Equilibria, states); limit_mask(states) -> (n,) bool
    #       (MJCF plants: which settled states sit at a joint limit);
    #   extra_activation_matrix() -> (k, m) (named activations for gain scheduling);
    #   check_config(**params) -> (actuator names, model files), a classmethod: the plan-time
    #       check without building the plant (default: build it; MJCF plants compile the model).


#: Optional plant abilities, by the methods that provide them.
ABILITIES = {"joint_limits": ("settle_states", "limit_mask"),
             "extra_activations": ("extra_activation_matrix",),
             "plan_check": ("check_config",),
             "design_range_check": ("check_design_range",)}   # plan checks design.low/high


def has_ability(plant, ability: str) -> bool:
    """Whether ``plant`` (an instance or a class) offers an optional ability of :data:`ABILITIES`."""
    return all(callable(getattr(plant, m, None)) for m in ABILITIES[ability])


# -- the control step against the integrator step (controllers, and plan time via the plant) ----
def check_control_step(plant: Any, dt: float, what: str = "control step") -> None:
    """Refuse a control step that is not a whole number of the plant's ``timestep``.

    ``step(u, dt)`` runs ``round(dt / timestep)`` integrator steps; with a 2 ms model and the
    thesis's 3 ms loop that silently simulates 4 ms per step while the AVM, the gains' kd·Δt/2
    and the task's reference all assume 3 ms. Plants without a ``timestep`` are not checked.
    """
    ts = getattr(plant, "timestep", None)
    if not ts or not dt or dt <= 0:
        return
    k = float(dt) / float(ts)
    n = max(1, int(round(k)))
    if abs(k - n) <= 1e-6 * max(1.0, k):
        return
    near = [n * ts for n in sorted({max(1, int(k)), int(k) + 1})]
    raise ValueError(
        f"{what} Δt = {dt * 1e3:g} ms is not a whole number of the model's timestep "
        f"{ts * 1e3:g} ms (each step would simulate {n * ts * 1e3:g} ms); set params.dt and task.dt "
        f"to a multiple of {ts * 1e3:g} ms (e.g. " + " or ".join(f"params.dt={v:g} task.dt={v:g}" for v in near)
        + "), or use a model whose timestep divides it")
