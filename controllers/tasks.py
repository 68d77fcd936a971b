"""Tracking tasks: reference trajectories plus optional sensorimotor disturbances (§6.2).

A task object holds hyperparameters only (Hydra ``_target_``-friendly, keyword-only);
:meth:`trajectory` turns it into a :class:`Trajectory` (arrays, SI units) given, when the task
is placed relative to the workspace, the equilibrium data of the plant.

Circle defaults (the thesis gives neither radius nor period — our choice, documented here):
radius = ``radius_fraction`` (0.15) × the smaller 5–95 % extent of the equilibrium cloud along
the two plane axes; centre by ``placement``:

* ``"median"`` — the median of the converged equilibrium configurations (a point the plant can
  hold; the bounding-box centre of a curved workspace may be unreachable);
* ``"reachable"`` (the tasks' default) — among the ``n_candidates`` converged equilibria
  nearest that median, the one whose circle stays closest to the sampled workspace: it
  minimises the largest distance from a circle point (120 around the lap) to its nearest
  equilibrium. A thin or curved workspace (the free finger's is 2.8 cm thick in q2 against
  10 cm in q1) can leave part of a median-centred circle outside the reachable set, where
  every controller saturates; this keeps the task about tracking, and transfers to any plant;

period 2 s, one lap, controller step 3 ms, and a ``hold`` of 0.3 s at the start point which is not
scored (the plant starts at rest at the start point's 1-NN equilibrium, see
:func:`controllers.rollout.rollout`).
"""
from __future__ import annotations

import io
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from controllers.hierarchical import validate_params

__all__ = ["Trajectory", "Disturbances", "CircleTask", "WaypointTask", "workspace_summary",
           "reachable_centre", "PLANES"]

#: Plane name → the two configuration axes spanned by the circle.
PLANES = {"q1q2": (0, 1), "q1q3": (0, 2), "q2q3": (1, 2)}


@dataclass
class Disturbances:
    """Sensorimotor disturbances for the §6.2 "beyond" experiments (all off by default).

    sensory_noise_cm : std of Gaussian noise on the observed position (cm); the observed
        velocity is not perturbed.
    sensory_delay_ms : observation delay (ms), rounded to whole controller steps (a FIFO).
    motor_noise : std of Gaussian noise added to each activation before clipping.
    """

    sensory_noise_cm: float = 0.0
    sensory_delay_ms: float = 0.0
    motor_noise: float = 0.0

    @property
    def active(self) -> bool:
        return bool(self.sensory_noise_cm or self.sensory_delay_ms or self.motor_noise)


@dataclass
class Trajectory:
    """Reference trajectory sampled at the controller step.

    t : (T,) s; q : (T, d) m; qd : (T, d) m/s; scored : (T,) bool — points counted by the
    metrics; dt : s; name : str; disturbances : Disturbances.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    scored: np.ndarray
    dt: float
    name: str = "task"
    disturbances: Disturbances = field(default_factory=Disturbances)

    def __len__(self) -> int:
        return len(self.t)


def workspace_summary(equilibria: dict | None) -> dict:
    """Centre (median) and 5–95 % extent (d,) of the converged equilibrium configurations."""
    if equilibria is None:
        raise ValueError("placing a task relative to the workspace needs equilibrium data "
                         "(dict with q and converged); or give an explicit centre and radius")
    q = np.asarray(equilibria["q"], float)
    ok = np.asarray(equilibria.get("converged", np.ones(len(q), bool)), bool)
    ok &= np.all(np.isfinite(q), axis=1)
    q = q[ok]
    if len(q) == 0:
        raise ValueError("no converged equilibrium configurations to place the task in")
    lo, hi = np.percentile(q, [5, 95], axis=0)
    return {"centre": np.median(q, axis=0), "extent": hi - lo, "lo": lo, "hi": hi, "q": q}


def reachable_centre(q: np.ndarray, near: np.ndarray, radius: float, axes: tuple[int, int],
                     *, n_candidates: int = 2000, n_ring: int = 120) -> np.ndarray:
    """The centre for a circle of ``radius`` in the ``axes`` plane that stays in the sampled
    workspace ``q`` (n, d): among the ``n_candidates`` samples nearest ``near``, the one
    minimising the largest 1-NN distance (to ``q``) over ``n_ring`` points of its circle
    (ties: the candidate nearer ``near``). Exact k-d tree queries; deterministic."""
    from scipy.spatial import cKDTree

    q = np.asarray(q, float)
    tree = cKDTree(q)
    k = min(int(n_candidates), len(q))
    _, idx = tree.query(np.asarray(near, float), k=k)
    cand = q[np.atleast_1d(idx)]
    th = np.linspace(0.0, 2.0 * np.pi, n_ring, endpoint=False)
    ring = np.zeros((n_ring, q.shape[1]))
    ring[:, axes[0]] = radius * np.cos(th)
    ring[:, axes[1]] = radius * np.sin(th)
    d, _ = tree.query((cand[:, None, :] + ring[None]).reshape(-1, q.shape[1]))
    worst = d.reshape(len(cand), n_ring).max(axis=1)
    return cand[int(np.argmin(worst))].copy()


def _disturbances(noise_cm, delay_ms, motor) -> Disturbances:
    return Disturbances(sensory_noise_cm=float(noise_cm), sensory_delay_ms=float(delay_ms),
                        motor_noise=float(motor))


class CircleTask:
    """Circle tracing (thesis ch. 5): ``q1q2`` = the 2-D tablet task, ``q1q3`` = the 3-D task.

    Parameters
    ----------
    plane : "q1q2" | "q1q3" | "q2q3" — the configuration axes of the circle.
    centre : list of d floats (m) or None → placed in the workspace from equilibrium data.
    placement : "reachable" | "median" — how a null centre is chosen (module docstring).
    n_candidates : int — equilibria tried as centres by ``placement="reachable"``.
    radius : float (m) or None → ``radius_fraction`` × smaller extent along the plane axes.
    radius_fraction : float in (0, 0.5].
    period : s per lap. laps : number of laps. phase : start angle (rad, 0 = +first axis).
    dt : controller step (s). hold : s holding the start point first (not scored).
    sensory_noise_cm, sensory_delay_ms, motor_noise : see :class:`Disturbances`.
    """

    _parameter_constraints = {
        "plane": ("choice", tuple(PLANES)),
        "radius_fraction": ("float", 1e-6, 0.5),
        "placement": ("choice", ("reachable", "median")),
        "n_candidates": ("int", 1, 1_000_000),
        "period": ("float", 1e-3, 1e4),
        "laps": ("float", 1e-3, 1e3),
        "phase": ("float", -1e3, 1e3),
        "dt": ("float", 1e-5, 1.0),
        "hold": ("float", 0.0, 1e3),
        "sensory_noise_cm": ("float", 0.0, 1e3),
        "sensory_delay_ms": ("float", 0.0, 1e4),
        "motor_noise": ("float", 0.0, 10.0),
    }

    def __init__(self, *, plane: str = "q1q2", centre: list[float] | None = None,
                 radius: float | None = None, radius_fraction: float = 0.15,
                 placement: str = "reachable", n_candidates: int = 2000,
                 period: float = 2.0, laps: float = 1.0, phase: float = 0.0,
                 dt: float = 0.003, hold: float = 0.3, sensory_noise_cm: float = 0.0,
                 sensory_delay_ms: float = 0.0, motor_noise: float = 0.0):
        self.plane = plane
        self.centre = centre
        self.radius = radius
        self.radius_fraction = radius_fraction
        self.placement = placement
        self.n_candidates = n_candidates
        self.period = period
        self.laps = laps
        self.phase = phase
        self.dt = dt
        self.hold = hold
        self.sensory_noise_cm = sensory_noise_cm
        self.sensory_delay_ms = sensory_delay_ms
        self.motor_noise = motor_noise
        validate_params(self._parameter_constraints, self.__dict__, "CircleTask")
        if radius is not None and not radius > 0:
            raise ValueError(f"CircleTask: radius must be > 0 (m) or null, got {radius!r}")

    def get_params(self, deep: bool = False) -> dict:
        return dict(self.__dict__)

    def geometry(self, equilibria: dict | None = None, dim: int | None = None):
        """(centre (d,), radius, axes) — resolved against the workspace when not given."""
        a, b = PLANES[self.plane]
        if self.centre is not None and self.radius is not None:
            return np.asarray(self.centre, float), float(self.radius), (a, b)
        ws = workspace_summary(equilibria)
        radius = (self.radius if self.radius is not None
                  else self.radius_fraction * float(min(ws["extent"][a], ws["extent"][b])))
        if self.centre is not None:
            centre = np.asarray(self.centre, float)
        elif self.placement == "median":
            centre = ws["centre"]
        else:
            centre = reachable_centre(ws["q"], ws["centre"], float(radius), (a, b),
                                      n_candidates=self.n_candidates)
        return centre, float(radius), (a, b)

    def trajectory(self, equilibria: dict | None = None) -> Trajectory:
        centre, r, (a, b) = self.geometry(equilibria)
        if centre.size <= max(a, b):
            raise ValueError(f"CircleTask(plane={self.plane!r}) needs a configuration of "
                             f"dimension ≥ {max(a, b) + 1}, got {centre.size}")
        n_hold = int(round(self.hold / self.dt))
        n_move = int(round(self.laps * self.period / self.dt)) + 1
        tm = np.arange(n_move) * self.dt
        w = 2 * np.pi / self.period
        th = self.phase + w * tm
        q = np.tile(centre, (n_move, 1))
        qd = np.zeros_like(q)
        q[:, a] += r * np.cos(th)
        q[:, b] += r * np.sin(th)
        qd[:, a] = -r * w * np.sin(th)
        qd[:, b] = r * w * np.cos(th)
        qh = np.tile(q[0], (n_hold, 1))
        t = np.arange(n_hold + n_move) * self.dt
        scored = np.r_[np.zeros(n_hold, bool), np.ones(n_move, bool)]
        return Trajectory(t=t, q=np.vstack([qh, q]), qd=np.vstack([np.zeros_like(qh), qd]),
                          scored=scored, dt=self.dt, name=f"circle_{self.plane}",
                          disturbances=_disturbances(self.sensory_noise_cm,
                                                     self.sensory_delay_ms, self.motor_noise))


class WaypointTask:
    """Trajectory through timed waypoints (e.g. recorded human motion, §6.2).

    Parameters
    ----------
    csv : path to, or the text of, a CSV with header ``t,x,y,z`` (s, m; extra columns ignored;
        fewer spatial columns allowed for lower-dimensional plants).
    offset : list of floats (m) added to every waypoint, or "workspace": shift so the
        waypoints' mean sits at the workspace centre.
    dt, hold, sensory_noise_cm, sensory_delay_ms, motor_noise : as in :class:`CircleTask`.

    Interpolation is shape-preserving cubic (PCHIP: no overshoot between waypoints) with its
    analytic derivative as the reference velocity.
    """

    def __init__(self, *, csv: str, offset: list[float] | str | None = None, dt: float = 0.003,
                 hold: float = 0.3, sensory_noise_cm: float = 0.0,
                 sensory_delay_ms: float = 0.0, motor_noise: float = 0.0):
        self.csv = csv
        self.offset = offset
        self.dt = dt
        self.hold = hold
        self.sensory_noise_cm = sensory_noise_cm
        self.sensory_delay_ms = sensory_delay_ms
        self.motor_noise = motor_noise

    def get_params(self, deep: bool = False) -> dict:
        return dict(self.__dict__)

    def _table(self) -> np.ndarray:
        text = self.csv
        if "\n" not in text and Path(text).exists():
            text = Path(text).read_text()
        data = np.genfromtxt(io.StringIO(text), delimiter=",", names=True)
        cols = [c for c in ("x", "y", "z") if c in data.dtype.names]
        if "t" not in data.dtype.names or not cols:
            raise ValueError("waypoint CSV needs columns t and at least x (then y, z)")
        arr = np.column_stack([data["t"]] + [data[c] for c in cols])
        if np.any(np.diff(arr[:, 0]) <= 0):
            raise ValueError("waypoint times must be strictly increasing")
        return arr

    def trajectory(self, equilibria: dict | None = None) -> Trajectory:
        from scipy.interpolate import PchipInterpolator

        arr = self._table()
        tw, P = arr[:, 0] - arr[0, 0], arr[:, 1:]
        if isinstance(self.offset, str):
            if self.offset != "workspace":
                raise ValueError(f"WaypointTask: offset must be a list or 'workspace', got "
                                 f"{self.offset!r}")
            ws = workspace_summary(equilibria)
            P = P - P.mean(axis=0) + ws["centre"][: P.shape[1]]
        elif self.offset is not None:
            P = P + np.asarray(self.offset, float)[: P.shape[1]]
        f = PchipInterpolator(tw, P, axis=0)
        tm = np.arange(int(np.floor(tw[-1] / self.dt)) + 1) * self.dt
        q, qd = f(tm), f.derivative()(tm)
        n_hold = int(round(self.hold / self.dt))
        qh = np.tile(q[0], (n_hold, 1))
        return Trajectory(t=np.arange(n_hold + len(tm)) * self.dt, q=np.vstack([qh, q]),
                          qd=np.vstack([np.zeros_like(qh), qd]),
                          scored=np.r_[np.zeros(n_hold, bool), np.ones(len(tm), bool)],
                          dt=self.dt, name="waypoints",
                          disturbances=_disturbances(self.sensory_noise_cm,
                                                     self.sensory_delay_ms, self.motor_noise))
