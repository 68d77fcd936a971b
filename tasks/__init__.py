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
:func:`motorlab.controllers.rollout.rollout`).
"""
from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from numbers import Integral, Real
from pathlib import Path

import numpy as np
from sklearn.base import BaseEstimator

from motorlab._sklearn import Interval, StrOptions

__all__ = ["Trajectory", "Disturbances", "CircleTask", "WaypointTask", "HoldTask",
           "workspace_summary", "reachable_centre", "hold_points", "PLANES"]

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
    (ties: the candidate nearer ``near``). Exact k-d tree queries; deterministic.

    Computed by bounds, with the same answer as evaluating every candidate's whole ring: the
    largest distance over every 8th ring point is a lower bound of a candidate's worst; the
    candidates are evaluated in full in the order of that bound until the bound exceeds the
    best worst found (every candidate left out is then worse). Each ring point and its 1-NN
    distance are the same floating-point values either way (the same additions, the same
    exact queries), so the same candidate wins. Memoised per process on the arguments."""
    q = np.ascontiguousarray(q, dtype=float)
    near = np.ascontiguousarray(near, dtype=float)
    key = (hashlib.sha1(q.tobytes()).hexdigest(), q.shape, near.tobytes(), float(radius),
           tuple(int(a) for a in axes), int(n_candidates), int(n_ring))
    hit = _CENTRES.get(key)
    if hit is None:
        hit = _reachable_centre(q, near, float(radius), axes, int(n_candidates), int(n_ring))
        if len(_CENTRES) >= 64:
            _CENTRES.clear()
        _CENTRES[key] = hit
    return hit.copy()


_CENTRES: dict[tuple, np.ndarray] = {}


def _reachable_centre(q, near, radius, axes, n_candidates, n_ring, stride: int = 8,
                      batch: int = 32) -> np.ndarray:
    from scipy.spatial import cKDTree

    tree = cKDTree(q)
    k = min(int(n_candidates), len(q))
    _, idx = tree.query(near, k=k)
    cand = q[np.atleast_1d(idx)]
    th = np.linspace(0.0, 2.0 * np.pi, n_ring, endpoint=False)
    ring = np.zeros((n_ring, q.shape[1]))
    ring[:, axes[0]] = radius * np.cos(th)
    ring[:, axes[1]] = radius * np.sin(th)
    nc, dim = len(cand), q.shape[1]

    def worst_of(ci: np.ndarray, r: np.ndarray) -> np.ndarray:
        d, _ = tree.query((cand[ci][:, None, :] + r[None]).reshape(-1, dim))
        return d.reshape(len(ci), len(r)).max(axis=1)

    lb = worst_of(np.arange(nc), ring[::stride])
    order = np.argsort(lb, kind="stable")
    worst = np.full(nc, np.inf)
    best = np.inf
    for s in range(0, nc, batch):
        ci = order[s:s + batch]
        ci = ci[lb[ci] <= best]  # a bound above the best worst: that candidate cannot win
        if ci.size == 0:
            break
        worst[ci] = worst_of(ci, ring)
        best = min(best, float(worst[ci].min()))
    return cand[int(np.argmin(worst))].copy()


#: Constraints of the parameters every task has (scikit-learn's constraint system, checked by
#: BaseEstimator._validate_params in the constructor and by pipeline.schema at compose time).
_COMMON_CONSTRAINTS = {
    "dt": [Interval(Real, 1e-5, 1.0, closed="both")],
    "hold": [Interval(Real, 0.0, 1e3, closed="both")],
    "sensory_noise_cm": [Interval(Real, 0.0, 1e3, closed="both")],
    "sensory_delay_ms": [Interval(Real, 0.0, 1e4, closed="both")],
    "motor_noise": [Interval(Real, 0.0, 10.0, closed="both")],
}


def _disturbances(noise_cm, delay_ms, motor) -> Disturbances:
    return Disturbances(sensory_noise_cm=float(noise_cm), sensory_delay_ms=float(delay_ms),
                        motor_noise=float(motor))


class CircleTask(BaseEstimator):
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
    direction : +1 (default: counter-clockwise, from the first plane axis towards the second)
        or -1 (clockwise: the same circle traced the other way).
    dt : controller step (s). hold : s holding the start point first (not scored).
    sensory_noise_cm, sensory_delay_ms, motor_noise : see :class:`Disturbances`.
    """

    _parameter_constraints = {
        "plane": [StrOptions(set(PLANES))],
        "centre": ["array-like", None],
        "radius": [Interval(Real, 0.0, None, closed="neither"), None],
        "radius_fraction": [Interval(Real, 1e-6, 0.5, closed="both")],
        "placement": [StrOptions({"reachable", "median"})],
        "n_candidates": [Interval(Integral, 1, 1_000_000, closed="both")],
        "period": [Interval(Real, 1e-3, 1e4, closed="both")],
        "laps": [Interval(Real, 1e-3, 1e3, closed="both")],
        "phase": [Interval(Real, -1e3, 1e3, closed="both")],
        "direction": [Interval(Integral, -1, 1, closed="both")],   # 0 refused in check_params
        **_COMMON_CONSTRAINTS,
    }

    def __init__(self, *, plane: str = "q1q2", centre: list[float] | None = None,
                 radius: float | None = None, radius_fraction: float = 0.15,
                 placement: str = "reachable", n_candidates: int = 2000,
                 period: float = 2.0, laps: float = 1.0, phase: float = 0.0,
                 dt: float = 0.003, hold: float = 0.3, sensory_noise_cm: float = 0.0,
                 sensory_delay_ms: float = 0.0, motor_noise: float = 0.0, direction: int = 1):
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
        self.direction = direction

    def check_params(self) -> "CircleTask":
        """The parameters against their constraints (on use, as scikit-learn's ``fit``; the
        config was checked at compose time already); returns self."""
        self._validate_params()
        if self.direction == 0:
            raise ValueError("CircleTask: direction must be +1 or -1, got 0")
        return self

    def geometry(self, equilibria: dict | None = None, dim: int | None = None):
        """(centre (d,), radius, axes) — resolved against the workspace when not given."""
        self.check_params()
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
        w = int(self.direction) * 2 * np.pi / self.period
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


class WaypointTask(BaseEstimator):
    """Trajectory through timed waypoints (e.g. recorded human motion, §6.2).

    Parameters
    ----------
    csv : path to (absolute, or relative to the repository root, then the working directory),
        or the text of, a CSV whose header names the columns ``t`` (or ``time``, s) and ``x``
        [, ``y``, ``z``] (m, the configuration variable: the fingertip position), in any order;
        extra columns are ignored. At least two rows, every value a finite number, times
        strictly increasing. Checked when the task is built (at ``motorlab plan``): a bad file
        is rejected with the file, the line and the reason.
    plane : "q1q2" | "q1q3" | "q2q3" — the plane the trajectory figures are drawn in and, with
        ``project``, the plane the waypoints are projected on.
    project : bool — replace the coordinates off ``plane`` by the workspace centre's (the
        2-D tablet task: the fingertip is held on the tablet plane, so its height is the
        tablet's whatever the CSV says). Coordinates the CSV lacks (only ``t, x, y``) are
        always taken from the workspace centre.
    offset : list of floats (m) added to every waypoint, or "workspace": shift so the
        waypoints' mean sits at the workspace centre.
    dt, hold, sensory_noise_cm, sensory_delay_ms, motor_noise : as in :class:`CircleTask`.

    Interpolation is shape-preserving cubic (PCHIP: no overshoot between waypoints) with its
    analytic derivative as the reference velocity.
    """

    _parameter_constraints = {
        "csv": [str],
        "plane": [StrOptions(set(PLANES))],
        "project": ["boolean"],
        "offset": ["array-like", StrOptions({"workspace"}), None],
        **_COMMON_CONSTRAINTS,
    }
    _check_at_plan_ = True   # pipeline.schema builds the task at plan time (reads the CSV)

    def __init__(self, *, csv: str, plane: str = "q1q2", project: bool = False,
                 offset: list[float] | str | None = None, dt: float = 0.003,
                 hold: float = 0.3, sensory_noise_cm: float = 0.0,
                 sensory_delay_ms: float = 0.0, motor_noise: float = 0.0):
        self.csv = csv
        self.plane = plane
        self.project = project
        self.offset = offset
        self.dt = dt
        self.hold = hold
        self.sensory_noise_cm = sensory_noise_cm
        self.sensory_delay_ms = sensory_delay_ms
        self.motor_noise = motor_noise

    def check_params(self) -> "WaypointTask":
        """The parameters and the CSV (read and checked: file, line, reason), on use and at
        plan time (``_check_at_plan_``); returns self."""
        self._validate_params()
        self._table()
        return self

    def _source(self) -> tuple[str, str]:
        """(text, name for messages) of the CSV."""
        text = self.csv
        if not isinstance(text, str):
            raise ValueError(f"WaypointTask: csv must be a path or CSV text, got {text!r}")
        if "\n" in text:
            return text, "csv (inline text)"
        p = Path(text)
        from motorlab import package_root

        root = package_root()
        for c in ([p] if p.is_absolute() else [root / p, Path.cwd() / p]):
            if c.is_dir():
                raise ValueError(f"csv: {text} is a directory, not a CSV file")
            if c.is_file():
                try:
                    return c.read_text(), str(c)
                except (OSError, UnicodeDecodeError) as e:
                    raise ValueError(f"csv: {c}: cannot be read as text ({e})") from None
        raise ValueError(f"csv: file {text!r} not found")

    def _table(self) -> np.ndarray:
        """(n, 1 + k) array: time, then x[, y, z]; raises ValueError naming file, line, reason."""
        text, name = self._source()
        lines = [(i + 1, ln.strip()) for i, ln in enumerate(text.splitlines())]
        lines = [(i, ln) for i, ln in lines if ln and not ln.startswith("#")]
        if not lines:
            raise ValueError(f"csv: {name}: the file is empty (expected a header t,x,y,z and "
                             "at least two rows)")
        hline, header = lines[0]
        cols = [c.strip().lower() for c in header.split(",")]
        tcol = "t" if "t" in cols else "time" if "time" in cols else None
        space = [c for c in ("x", "y", "z") if c in cols]
        if tcol is None or "x" not in space or space != ["x", "y", "z"][: len(space)]:
            raise ValueError(f"csv: {name}, line {hline}: header {header!r} must name the "
                             "columns t (or time) and x, then optionally y and z")
        idx = [cols.index(tcol)] + [cols.index(c) for c in space]
        rows = []
        for ln, row in lines[1:]:
            cells = [c.strip() for c in row.split(",")]
            if len(cells) != len(cols):
                raise ValueError(f"csv: {name}, line {ln}: {len(cells)} values, the header has "
                                 f"{len(cols)} columns")
            vals = []
            for j in idx:
                try:
                    v = float(cells[j])
                except ValueError:
                    raise ValueError(f"csv: {name}, line {ln}: column {cols[j]!r}: "
                                     f"{cells[j]!r} is not a number") from None
                if not np.isfinite(v):
                    raise ValueError(f"csv: {name}, line {ln}: column {cols[j]!r}: "
                                     f"{cells[j]!r} is not a finite number")
                vals.append(v)
            if rows and vals[0] <= rows[-1][0]:
                raise ValueError(f"csv: {name}, line {ln}: time {vals[0]:g} does not increase "
                                 f"(previous row: {rows[-1][0]:g}); times must be strictly "
                                 "increasing")
            rows.append(vals)
        if len(rows) < 2:
            raise ValueError(f"csv: {name}: {len(rows)} waypoint row(s); a trajectory needs at "
                             "least two")
        return np.asarray(rows, float)

    def trajectory(self, equilibria: dict | None = None) -> Trajectory:
        from scipy.interpolate import PchipInterpolator

        self._validate_params()
        arr = self._table()
        tw, P = arr[:, 0] - arr[0, 0], arr[:, 1:]
        d = P.shape[1]
        if equilibria is not None:
            d = max(d, np.asarray(equilibria["q"]).shape[1])
        if P.shape[1] < d or self.project:
            centre = workspace_summary(equilibria)["centre"]
            full = np.tile(centre[:d], (len(P), 1))
            full[:, : P.shape[1]] = P
            if self.project:
                off = [k for k in range(d) if k not in PLANES[self.plane]]
                full[:, off] = centre[off]
            P = full
        if isinstance(self.offset, str):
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


def hold_points(equilibria: dict | None, n: int, seed: int = 0,
                inner: float = 0.2) -> np.ndarray:
    """``n`` stationary targets (n, d) drawn from the converged equilibrium configurations
    inside the central box of the workspace (the ``inner``–(1 − ``inner``) quantiles per axis,
    default 20–80 %; all of them if that box holds fewer than ``n``): a seeded choice without
    replacement, so every controller and every run holds the same points. Each is a
    configuration the plant can hold at rest (an equilibrium of the training data)."""
    ws = workspace_summary(equilibria)
    q = ws["q"]
    lo, hi = np.quantile(q, [inner, 1.0 - inner], axis=0)
    inside = np.flatnonzero(np.all((q >= lo) & (q <= hi), axis=1))
    pool = inside if len(inside) >= n else np.arange(len(q))
    if len(pool) < n:
        raise ValueError(f"HoldTask: {n} hold points asked for, but the workspace has only "
                         f"{len(pool)} converged equilibria")
    idx = np.random.default_rng(seed).choice(pool, size=n, replace=False)
    return q[np.sort(idx)].copy()


def cosine_ramp(a: np.ndarray, b: np.ndarray, n: int, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """``n`` steps (positions, velocities) of a cosine ramp from ``a`` towards ``b``: zero
    velocity at its start, the last step just short of ``b``."""
    s = np.arange(n) / n
    w = 0.5 - 0.5 * np.cos(np.pi * s)
    wd = 0.5 * np.pi * np.sin(np.pi * s) / (n * dt)
    return a + w[:, None] * (b - a), wd[:, None] * (b - a)


class HoldTask(BaseEstimator):
    """Holding still targets (beyond the thesis): the target jumps to each point of
    ``points`` in turn — or to ``n_points`` sampled equilibria of the workspace
    (:func:`hold_points`) — and stays there with zero reference velocity.

    Per point: ``settle`` s unscored (for the first point the plant starts at rest at its
    1-NN equilibrium, see :func:`motorlab.controllers.rollout.rollout`; for the others the reference
    moves there along a smooth cosine ramp over the first half of the settle), then ``duration``
    s scored: the hold error is the mean distance to the still target over the held parts,
    and the activation chatter is measured on the same rows.

    Parameters
    ----------
    points : list of d-lists (m) or None → ``n_points`` equilibria of the workspace.
    n_points : int ≥ 1. seed : int — which equilibria (fixed per task, not per run).
    settle, duration : s (settle ≥ 0, duration > 0). plane : figure plane (as CircleTask).
    dt, sensory_noise_cm, sensory_delay_ms, motor_noise : as in :class:`CircleTask`
    (``hold`` is accepted for the common interface and adds unscored time before the first
    point's settle).
    """

    _parameter_constraints = {
        "points": ["array-like", None],
        "n_points": [Interval(Integral, 1, 10_000, closed="both")],
        "seed": [Interval(Integral, 0, None, closed="left")],
        "settle": [Interval(Real, 0.0, 1e3, closed="both")],
        "duration": [Interval(Real, 0.0, 1e3, closed="neither")],
        "plane": [StrOptions(set(PLANES))],
        **_COMMON_CONSTRAINTS,
    }
    _check_at_plan_ = True   # pipeline.schema checks the points at plan time (check_params)

    def __init__(self, *, points: list[list[float]] | None = None, n_points: int = 3,
                 seed: int = 0, settle: float = 0.3, duration: float = 0.6,
                 plane: str = "q1q2", dt: float = 0.003, hold: float = 0.0,
                 sensory_noise_cm: float = 0.0, sensory_delay_ms: float = 0.0,
                 motor_noise: float = 0.0):
        self.points = points
        self.n_points = n_points
        self.seed = seed
        self.settle = settle
        self.duration = duration
        self.plane = plane
        self.dt = dt
        self.hold = hold
        self.sensory_noise_cm = sensory_noise_cm
        self.sensory_delay_ms = sensory_delay_ms
        self.motor_noise = motor_noise

    def check_params(self) -> "HoldTask":
        """The parameters and ``points`` (a non-empty list of finite d-vectors), on use and at
        plan time (``_check_at_plan_``); returns self."""
        self._validate_params()
        if self.points is not None:
            P = np.asarray(self.points, dtype=float)
            if P.ndim == 1:
                P = P[None, :]
            if P.ndim != 2 or len(P) == 0 or not np.all(np.isfinite(P)):
                raise ValueError(f"HoldTask: points must be a non-empty list of finite "
                                 f"d-vectors (m), got {self.points!r}")
        return self

    def targets(self, equilibria: dict | None = None) -> np.ndarray:
        """The still targets (n, d), m."""
        self.check_params()
        if self.points is not None:
            P = np.asarray(self.points, dtype=float)
            return P[None, :] if P.ndim == 1 else P
        return hold_points(equilibria, int(self.n_points), int(self.seed))

    def trajectory(self, equilibria: dict | None = None) -> Trajectory:
        P = self.targets(equilibria)
        if equilibria is not None:
            dq = np.asarray(equilibria["q"]).shape[1]
            if P.shape[1] != dq:
                raise ValueError(f"HoldTask: points have dimension {P.shape[1]}, the plant's "
                                 f"configuration has {dq}")
        n_pre = int(round(self.hold / self.dt))
        n_set = int(round(self.settle / self.dt))
        n_hold = max(1, int(round(self.duration / self.dt)))
        n_ramp = n_set // 2
        qs, qds, sc = [np.tile(P[0], (n_pre, 1))], [np.zeros((n_pre, P.shape[1]))], [np.zeros(n_pre, bool)]
        prev = P[0]
        for p in P:
            seg = np.tile(p, (n_set + n_hold, 1))
            vel = np.zeros_like(seg)
            if n_ramp > 0 and not np.array_equal(p, prev):
                seg[:n_ramp], vel[:n_ramp] = cosine_ramp(prev, p, n_ramp, self.dt)
            qs.append(seg)
            qds.append(vel)
            sc.append(np.r_[np.zeros(n_set, bool), np.ones(n_hold, bool)])
            prev = p
        q = np.vstack(qs)
        return Trajectory(t=np.arange(len(q)) * self.dt, q=q, qd=np.vstack(qds),
                          scored=np.concatenate(sc), dt=self.dt, name="hold",
                          disturbances=_disturbances(self.sensory_noise_cm,
                                                     self.sensory_delay_ms, self.motor_noise))
