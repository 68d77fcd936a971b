"""The control step against the plant's integrator step (shared by identification and rollouts)."""
from __future__ import annotations

from typing import Any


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
