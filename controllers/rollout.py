"""Closed-loop rollout of a controller on a plant, metrics, and MCAP export.

Loop (one iteration per controller step Δt = trajectory.dt)::

    observe (q, q̇)  →  u = controller.compute(q_obs, q̇_obs, q_r[k], q̇_r[k], u_{k−1})
    →  u_applied = clip(u + motor noise)  →  plant.step(u_applied, Δt)

Row k of the record holds the time t_k, the target at t_k, the true fingertip state read at
t_k (before the step), the activation applied during [t_k, t_k+Δt], the velocity command and
the gains. Errors are ‖q_k − q_r,k‖ over the ``scored`` rows, reported in centimetres.

Deterministic: the same plant state, controller, trajectory and Generator seed give the same
record (wall-clock timings live only in ``record["timing"]``).
"""
from __future__ import annotations

import json
import time
from collections import deque

import numpy as np

from motorlab.plants.base import PlantError

__all__ = ["rollout", "metrics", "rollout_to_mcap", "initial_state"]


def initial_state(plant, trajectory, *, start: str = "equilibrium",
                  equilibria: dict | None = None, settle_time: float = 2.0,
                  tol: float | None = None) -> np.ndarray:
    """Put the plant at rest where the task begins; returns the starting activation (m,).

    ``start="equilibrium"``: settle under the activation of the equilibrium pair whose
    configuration is nearest (1-NN) the first target (needs ``equilibria``); ``"reset"``: the
    plant's reset state with zero activation.
    """
    from motorlab.controllers.identify import settle

    lo, hi = (np.asarray(b, float) for b in plant.activation_bounds())
    if start == "reset" or equilibria is None:
        if start not in ("reset", "equilibrium"):
            raise ValueError(f"start must be 'reset' or 'equilibrium', got {start!r}")
        plant.reset()
        return lo.copy()
    if start != "equilibrium":
        raise ValueError(f"start must be 'reset' or 'equilibrium', got {start!r}")
    q = np.asarray(equilibria["q"], float)
    ok = np.asarray(equilibria.get("converged", np.ones(len(q), bool)), bool)
    ok &= np.all(np.isfinite(q), axis=1)
    idx = np.flatnonzero(ok)
    j = idx[np.argmin(np.linalg.norm(q[idx] - trajectory.q[0], axis=1))]
    u0 = np.clip(np.asarray(equilibria["u"], float)[j], lo, hi)
    settle(plant, u0, max_time=settle_time, tol=tol)
    return u0


def rollout(plant, controller, trajectory, *, rng: np.random.Generator | None = None,
            start: str = "equilibrium", equilibria: dict | None = None,
            settle_time: float = 2.0, compiled: bool | None = None) -> dict:
    """Run ``controller`` on ``plant`` along ``trajectory`` (see module docstring).

    Parameters
    ----------
    plant : Plant. controller : object with ``compute(q, qd, q_ref, qd_ref, u_prev)``
        returning a :class:`motorlab.controllers.hierarchical.ControlStep`.
    trajectory : :class:`motorlab.tasks.Trajectory`.
    rng : Generator for the disturbances (required only if any is active).
    start, equilibria, settle_time : see :func:`initial_state`.
    compiled : True: run the controller's compiled control step where it has one
        (:meth:`HierarchicalController.compiled_loop`: the same values bit for bit); False: its
        Python ``compute`` at every step (the reference the tests compare against); None
        (default): ``MOTORLAB_COMPILED`` decides (0 off, 1 on; unset: on once the process has
        run enough Python steps to pay for loading it, ``CompiledLoop.AUTO_AFTER_STEPS``).

    Returns
    -------
    record : dict of arrays ``t`` (T,), ``target`` (T, d), ``target_velocity``, ``fingertip``
        (T, d), ``velocity`` (T, d), ``observed`` (T, d), ``activation`` (T, m) (applied),
        ``command`` (T, m) (before motor noise), ``velocity_command`` (T, d), ``passive_command``
        (T, d), ``kp`` (T,), ``kd`` (T,) (kd before ×Δt/2), ``error`` (T,) m, ``scored`` (T,);
        ``metrics`` (dict), ``timing`` (dict), ``muscles``, ``config_names`` (lists),
        ``diverged`` (bool). T is shorter than the trajectory if the plant diverged.
    """
    traj = trajectory
    dist = traj.disturbances
    if dist.active and rng is None:
        raise ValueError("rollout with sensory/motor disturbances needs rng (np.random.Generator)")
    lo, hi = (np.asarray(b, float) for b in plant.activation_bounds())
    u_prev = initial_state(plant, traj, start=start, equilibria=equilibria,
                           settle_time=settle_time)
    if hasattr(controller, "prepare"):
        controller.prepare(traj.q, traj.qd)
    T, d, m = len(traj), traj.q.shape[1], lo.size
    dt = traj.dt
    from motorlab.controllers.steps import check_control_step

    check_control_step(plant, dt, "the task's control step (task.dt)")
    rec = {k: np.full((T, d), np.nan) for k in
           ("fingertip", "velocity", "observed", "velocity_command", "passive_command")}
    rec.update(activation=np.full((T, m), np.nan), command=np.full((T, m), np.nan),
               kp=np.full(T, np.nan), kd=np.full(T, np.nan))
    delay = int(round(dist.sensory_delay_ms / 1000.0 / dt))
    buf: deque = deque(maxlen=delay + 1)
    sigma = dist.sensory_noise_cm / 100.0
    # MuJoCo plants: every body's world pose at t_k (for the MCAP's foxglove.FrameTransform)
    mj_d = getattr(plant, "mj_data", None)
    nb = int(mj_d.xpos.shape[0]) - 1 if mj_d is not None else 0
    body_pos, body_quat = np.full((T, nb, 3), np.nan), np.full((T, nb, 4), np.nan)
    motor, clock = dist.motor_noise, time.perf_counter
    loop = None
    if compiled is not False and hasattr(controller, "compiled_loop"):
        loop = controller.compiled_loop(traj.q, traj.qd, u_prev, compiled)
    wall0 = clock()
    if loop is not None:
        n_done, diverged, t_ctrl, t_plant = _compiled_rollout(
            loop, plant, T, d, m, dt, delay, sigma, motor, rng, lo, hi, rec["fingertip"],
            rec["velocity"], rec["observed"], rec["activation"], nb, mj_d, body_pos, body_quat)
        for key, col in loop.cols.items():
            rec[key] = np.ascontiguousarray(col)
    else:
        n_done, diverged, t_ctrl, t_plant = _python_rollout(
            controller.compute, plant.step, plant, traj, u_prev, buf, sigma, motor, rng, lo, hi,
            rec, nb, mj_d, body_pos, body_quat)
    wall = clock() - wall0
    out = _outputs(plant, traj, rec, n_done, diverged, nb, body_pos, body_quat)
    sim = n_done * dt
    # None (JSON null) where a ratio is undefined: stage outputs must stay finite.
    out["timing"] = {"wall_s": wall, "sim_s": sim, "controller_s": t_ctrl, "plant_s": t_plant,
                     "real_time_factor": sim / wall if wall > 0 else None,
                     "plant_real_time_factor": sim / t_plant if t_plant > 0 else None,
                     "controller_us_per_step": 1e6 * t_ctrl / max(n_done, 1),
                     # steps the compiled control step computed (the rest: compute())
                     "compiled_steps": 0 if loop is None else n_done - loop.n_fallback}
    out["metrics"] = metrics(out)
    return out


def _python_rollout(compute, step_plant, plant, traj, u_prev, buf, sigma, motor, rng, lo, hi,
                    rec, nb, mj_d, body_pos, body_quat) -> tuple[int, bool, float, float]:
    """The control loop with the controller's Python ``compute`` at every step (the reference
    the compiled loop is compared against): fills ``rec`` row by row; returns (steps done,
    diverged, controller seconds, plant seconds)."""
    T, d, m, dt = len(traj), traj.q.shape[1], lo.size, traj.dt
    tq, tqd = traj.q, traj.qd
    r_tip, r_vel, r_obs = rec["fingertip"], rec["velocity"], rec["observed"]
    r_cmd, r_act = rec["command"], rec["activation"]
    r_vc, r_pc, r_kp, r_kd = (rec["velocity_command"], rec["passive_command"], rec["kp"],
                              rec["kd"])
    clock = time.perf_counter
    t_ctrl = t_plant = 0.0
    diverged = False
    n_done = 0
    for k in range(T):
        q = np.array(plant.config(), dtype=float)
        qd = np.array(plant.config_velocity(), dtype=float)
        r_tip[k] = q
        r_vel[k] = qd
        if nb:
            body_pos[k] = mj_d.xpos[1:]
            body_quat[k] = mj_d.xquat[1:]
        buf.append((q, qd))
        qo, qdo = buf[0]  # oldest entry = the observation `delay` steps ago (or the first)
        if sigma > 0:
            qo = qo + rng.normal(0.0, sigma, size=d)
        r_obs[k] = qo
        c0 = clock()
        step = compute(qo, qdo, tq[k], tqd[k], u_prev)
        c1 = clock()
        u = step.u
        ua = u
        if motor > 0:
            ua = np.clip(u + rng.normal(0.0, motor, size=m), lo, hi)
        r_cmd[k] = u
        r_act[k] = ua
        r_vc[k] = step.v
        r_pc[k] = step.v_p
        r_kp[k] = step.kp
        r_kd[k] = step.kd
        try:
            step_plant(ua, dt)
        except PlantError:
            diverged = True
            n_done = k + 1
            break
        t_plant += clock() - c1
        t_ctrl += c1 - c0
        u_prev = u
        n_done = k + 1
    return n_done, diverged, t_ctrl, t_plant


def _outputs(plant, traj, rec, n_done, diverged, nb, body_pos, body_quat) -> dict:
    """The record's first ``n_done`` rows with the trajectory's, the error and the names."""
    d, m, dt = traj.q.shape[1], rec["activation"].shape[1], traj.dt
    sl = slice(0, n_done)
    out = {k: v[sl] for k, v in rec.items()}
    out["t"] = traj.t[sl].copy()
    out["target"] = traj.q[sl].copy()
    out["target_velocity"] = traj.qd[sl].copy()
    out["scored"] = traj.scored[sl].copy()
    out["error"] = np.linalg.norm(out["fingertip"] - out["target"], axis=1)
    out["diverged"] = diverged
    out["muscles"] = list(getattr(plant, "muscles", [f"u{i}" for i in range(m)]))
    out["config_names"] = list(getattr(plant, "config_names", [f"q{i + 1}" for i in range(d)]))
    out["dt"] = float(dt)
    if nb:
        m_ = plant.mj_model
        out["body_names"] = [m_.body(i).name or f"body{i}" for i in range(1, nb + 1)]
        out["body_pos"], out["body_quat"] = body_pos[sl], body_quat[sl]
    return out


def _compiled_rollout(loop, plant, T, d, m, dt, delay, sigma, motor, rng, lo, hi, r_tip, r_vel,
                      r_obs, r_act, nb, mj_d, body_pos, body_quat):
    """The loop of :func:`rollout` with the controller's compiled step (``loop``, a
    :class:`~motorlab.controllers.compiled_loop.CompiledLoop`): the same observations, noise
    draws, plant steps and records, in the same order; the controller's rows (command, velocity
    and passive commands, gains) are written by ``loop`` into its own record. Returns
    (steps done, diverged, controller s, plant s)."""
    buf: deque = deque(maxlen=delay + 1)
    step_ctrl, step_plant, clock = loop.step, plant.step, time.perf_counter
    config, config_velocity = plant.config, plant.config_velocity
    t_ctrl = t_plant = 0.0
    n_done = 0
    plain = delay == 0 and sigma <= 0  # the observation is the state just read
    for k in range(T):
        q = np.array(config(), dtype=float)
        qd = np.array(config_velocity(), dtype=float)
        r_tip[k] = q
        r_vel[k] = qd
        if nb:
            body_pos[k] = mj_d.xpos[1:]
            body_quat[k] = mj_d.xquat[1:]
        if plain:
            qo, qdo = q, qd
        else:
            buf.append((q, qd))
            qo, qdo = buf[0]
            if sigma > 0:
                qo = qo + rng.normal(0.0, sigma, size=d)
        r_obs[k] = qo
        c0 = clock()
        u = step_ctrl(k, qo, qdo)
        c1 = clock()
        ua = u
        if motor > 0:
            ua = np.clip(u + rng.normal(0.0, motor, size=m), lo, hi)
        r_act[k] = ua
        try:
            step_plant(ua, dt)
        except PlantError:
            return k + 1, True, t_ctrl, t_plant
        t_plant += clock() - c1
        t_ctrl += c1 - c0
        n_done = k + 1
    return n_done, False, t_ctrl, t_plant


def metrics(record: dict) -> dict:
    """Tracking metrics of a rollout record (JSON-able dict).

    avg_error_cm, max_error_cm : mean / max ‖q − q_r‖ over scored rows (cm; over all rows
        that ran if the plant diverged before the scored part, None if no step ran);
    smoothness : mean |Δu| over consecutive scored rows and muscles (activation smoothness,
        lower is smoother; the activation chatter per step); activation_std : per-muscle
        standard deviation of u over each contiguous scored stretch, averaged over muscles and
        stretches (weighted by length) — at a still target the chatter about the held level;
        mean_activation : mean u; diverged : bool; n_scored : int;
    real_time_factor : simulated s / wall s of the loop.
    (Pairs of rows that are both scored but not consecutive — between two held stretches of
    the hold task — are not differences: Δu is taken within contiguous stretches only.)
    """
    sc = np.asarray(record["scored"], bool)
    if not sc.any():  # diverged before the scored part: report what ran (flagged diverged)
        sc = np.ones_like(sc)
    e = np.asarray(record["error"])[sc] * 100.0
    u_all = np.asarray(record["activation"])
    u = u_all[sc]
    # contiguous scored stretches [a, b) (one for the circle: the same Δu as before)
    edges = np.flatnonzero(np.diff(np.r_[0, sc.astype(np.int8), 0]))
    runs = list(zip(edges[::2], edges[1::2]))
    if len(runs) <= 1:
        du = np.abs(np.diff(u, axis=0)) if len(u) > 1 else np.zeros((1, u.shape[1]))
    else:
        parts = [np.abs(np.diff(u_all[a:b], axis=0)) for a, b in runs if b - a > 1]
        du = np.vstack(parts) if parts else np.zeros((1, u.shape[1]))
    n_rows = sum(b - a for a, b in runs)
    astd = (sum((b - a) * float(u_all[a:b].std(axis=0).mean()) for a, b in runs) / n_rows
            if n_rows and u.size else None)
    rtf = record["timing"]["real_time_factor"]
    return {  # None (JSON null) = undefined (no step completed); never NaN/Inf
        "avg_error_cm": float(e.mean()) if e.size else None,
        "max_error_cm": float(e.max()) if e.size else None,
        "smoothness": float(du.mean()),
        "activation_std": astd,
        "mean_activation": float(u.mean()) if u.size else None,
        "diverged": bool(record["diverged"]),
        "n_scored": int(np.asarray(record["scored"], bool).sum()),
        "real_time_factor": None if rtf is None else float(rtf),
    }


def _vec_schema(title: str, names: list[str]) -> bytes:
    props = {"timestamp": {"type": "object", "properties": {
        "sec": {"type": "integer"}, "nsec": {"type": "integer"}}}}
    props.update({n: {"type": "number"} for n in names})
    return json.dumps({"title": title, "type": "object", "properties": props}).encode()


# -- Foxglove's well-known schemas (JSON encoding), so its 3-D panel replays the rollout ---------------
_TIME = {"type": "object", "title": "time", "properties": {
    "sec": {"type": "integer", "minimum": 0}, "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999}},
    "required": ["sec", "nsec"]}
_VEC3 = {"type": "object", "properties": {k: {"type": "number"} for k in "xyz"}, "required": list("xyz")}
_QUAT = {"type": "object", "properties": {k: {"type": "number"} for k in "xyzw"}, "required": list("xyzw")}
_COLOR = {"type": "object", "properties": {k: {"type": "number"} for k in "rgba"}, "required": list("rgba")}
_POSE = {"type": "object", "properties": {"position": _VEC3, "orientation": _QUAT},
         "required": ["position", "orientation"]}
FRAME_TRANSFORM_SCHEMA = {
    "title": "foxglove.FrameTransform", "description": "A transform between two reference frames in 3D space",
    "$comment": "Generated by motorlab from Foxglove's FrameTransform definition", "type": "object",
    "properties": {"timestamp": _TIME, "parent_frame_id": {"type": "string"}, "child_frame_id": {"type": "string"},
                   "translation": _VEC3, "rotation": _QUAT},
    "required": ["timestamp", "parent_frame_id", "child_frame_id", "translation", "rotation"]}
_SPHERE = {"type": "object", "properties": {"pose": _POSE, "size": _VEC3, "color": _COLOR},
           "required": ["pose", "size", "color"]}
_LINE = {"type": "object", "properties": {
    "type": {"type": "integer", "enum": [0, 1, 2], "description": "0 LINE_STRIP, 1 LINE_LOOP, 2 LINE_LIST"},
    "pose": _POSE, "thickness": {"type": "number", "minimum": 0}, "scale_invariant": {"type": "boolean"},
    "points": {"type": "array", "items": _VEC3}, "color": _COLOR, "colors": {"type": "array", "items": _COLOR},
    "indices": {"type": "array", "items": {"type": "integer", "minimum": 0}}},
    "required": ["type", "pose", "thickness", "scale_invariant", "points", "color", "colors", "indices"]}
_ENTITY = {"type": "object", "properties": {
    "timestamp": _TIME, "frame_id": {"type": "string"}, "id": {"type": "string"},
    "lifetime": {**_TIME, "title": "duration"}, "frame_locked": {"type": "boolean"},
    "metadata": {"type": "array", "items": {"type": "object", "properties": {
        "key": {"type": "string"}, "value": {"type": "string"}}, "required": ["key", "value"]}},
    **{k: {"type": "array", "items": {"type": "object"}} for k in
       ("arrows", "cubes", "cylinders", "triangles", "texts", "models")},
    "spheres": {"type": "array", "items": _SPHERE}, "lines": {"type": "array", "items": _LINE}},
    "required": ["timestamp", "frame_id", "id", "lifetime", "frame_locked", "metadata", "arrows", "cubes",
                 "spheres", "cylinders", "lines", "triangles", "texts", "models"]}
SCENE_UPDATE_SCHEMA = {
    "title": "foxglove.SceneUpdate", "description": "An update to the entities displayed in a 3D scene",
    "$comment": "Generated by motorlab from Foxglove's SceneUpdate definition", "type": "object",
    "properties": {"deletions": {"type": "array", "items": {"type": "object", "properties": {
        "timestamp": _TIME, "type": {"type": "integer", "enum": [0, 1]}, "id": {"type": "string"}},
        "required": ["timestamp", "type", "id"]}}, "entities": {"type": "array", "items": _ENTITY}},
    "required": ["deletions", "entities"]}
WORLD = "world"


def _p3(v) -> dict:
    v = [float(x) if np.isfinite(x) else 0.0 for x in v][:3]
    v += [0.0] * (3 - len(v))
    return {"x": v[0], "y": v[1], "z": v[2]}


def _entity(ts: dict, eid: str, *, spheres=(), lines=()) -> dict:
    return {"timestamp": ts, "frame_id": WORLD, "id": eid, "lifetime": {"sec": 0, "nsec": 0},
            "frame_locked": False, "metadata": [{"key": "source", "value": "motorlab"}], "arrows": [],
            "cubes": [], "spheres": list(spheres), "cylinders": [], "lines": list(lines), "triangles": [],
            "texts": [], "models": []}


def _sphere(p, diameter: float, rgba) -> dict:
    return {"pose": {"position": _p3(p), "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
            "size": {"x": diameter, "y": diameter, "z": diameter},
            "color": dict(zip("rgba", map(float, rgba)))}


def _line(points, rgba, thickness: float) -> dict:
    return {"type": 0, "pose": {"position": _p3([0, 0, 0]), "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
            "thickness": thickness, "scale_invariant": True, "points": [_p3(p) for p in points],
            "color": dict(zip("rgba", map(float, rgba))), "colors": [], "indices": []}


def foxglove_messages(record: dict) -> list[tuple[str, int, dict]]:
    """(topic, t ns, message) of the Foxglove channels, in time order.

    ``/tf`` (foxglove.FrameTransform): per step, one transform ``world`` → each MuJoCo body
    (its world pose; rotation as x, y, z, w), and ``world`` → ``fingertip``. ``/scene``
    (foxglove.SceneUpdate): per step, spheres at the fingertip (red) and the target (blue); the
    first message also draws the whole target path as a line strip (entity ``path``; lifetime 0,
    so Foxglove keeps it). Positions in metres; a 2-D configuration is drawn at z = 0.
    """
    t_ns = np.round(np.asarray(record["t"]) * 1e9).astype(np.int64)
    tip, tgt = np.asarray(record["fingertip"]), np.asarray(record["target"])
    names = list(record.get("body_names") or [])
    bp, bq = record.get("body_pos"), record.get("body_quat")
    span = np.nanmax(tgt, axis=0) - np.nanmin(tgt, axis=0) if len(tgt) else np.zeros(1)
    diameter = float(max(np.nanmax(span) / 15.0, 1e-3)) if np.isfinite(span).all() else 0.002
    out = []
    for k, tn in enumerate(t_ns):
        ts = {"sec": int(tn // 1_000_000_000), "nsec": int(tn % 1_000_000_000)}
        for j, b in enumerate(names):
            w, x, y, z = (float(c) for c in bq[k, j])
            out.append(("/tf", int(tn), {"timestamp": ts, "parent_frame_id": WORLD, "child_frame_id": b,
                                         "translation": _p3(bp[k, j]),
                                         "rotation": {"x": x, "y": y, "z": z, "w": w}}))
        out.append(("/tf", int(tn), {"timestamp": ts, "parent_frame_id": WORLD, "child_frame_id": "fingertip",
                                     "translation": _p3(tip[k]),
                                     "rotation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}))
        ents = [_entity(ts, "fingertip", spheres=[_sphere(tip[k], diameter, (0.85, 0.1, 0.1, 1.0))]),
                _entity(ts, "target", spheres=[_sphere(tgt[k], diameter, (0.1, 0.3, 0.9, 0.8))])]
        if k == 0:
            ents.append(_entity(ts, "path", lines=[_line(tgt, (0.1, 0.3, 0.9, 0.6), 2.0)]))
        out.append(("/scene", int(tn), {"deletions": [], "entities": ents}))
    return out


def rollout_to_mcap(record: dict) -> bytes:
    """Write a rollout record (or a ``track`` stage output) as an MCAP file (bytes) for Foxglove.

    Channels (JSON messages, JSON-schema schemas, log_time = publish_time = t in ns):
    ``/target`` and ``/fingertip`` (one field per configuration name, m), ``/activation``
    (one field per muscle), ``/velocity_command`` (per configuration name, m/s), ``/gains``
    (``kp``, ``kd`` — kd before ×Δt/2). Each message also has ``timestamp {sec, nsec}``.
    Also Foxglove's well-known ``foxglove.FrameTransform`` (``/tf``) and ``foxglove.SceneUpdate``
    (``/scene``) channels (see :func:`foxglove_messages`), so Foxglove's 3-D panel replays it.
    """
    import io

    from mcap.writer import CompressionType, Writer

    try:
        import zstandard  # noqa: F401

        comp = CompressionType.ZSTD
    except ImportError:  # pragma: no cover
        comp = CompressionType.NONE
    buf = io.BytesIO()
    w = Writer(buf, compression=comp)
    w.start(profile="", library="motorlab")
    info = record.get("info", {})  # a track-stage output carries the names under "info"
    d, m = np.shape(record["target"])[1], np.shape(record["activation"])[1]
    cn = list(record.get("config_names", info.get("config_names",
                                                  [f"q{i + 1}" for i in range(d)])))
    mus = list(record.get("muscles", info.get("muscles", [f"u{i}" for i in range(m)])))
    topics = {
        "/target": (cn, record["target"]),
        "/fingertip": (cn, record["fingertip"]),
        "/activation": (mus, record["activation"]),
        "/velocity_command": (cn, record["velocity_command"]),
        "/gains": (["kp", "kd"], np.column_stack([record["kp"], record["kd"]])),
    }
    chans = {}
    for topic, (names, _) in topics.items():
        sid = w.register_schema(name="motorlab" + topic.replace("/", "."), encoding="jsonschema",
                                data=_vec_schema(topic, names))
        chans[topic] = w.register_channel(topic=topic, message_encoding="json", schema_id=sid)
    t_ns = np.round(np.asarray(record["t"]) * 1e9).astype(np.int64)
    for k, tn in enumerate(t_ns):
        ts = {"sec": int(tn // 1_000_000_000), "nsec": int(tn % 1_000_000_000)}
        for topic, (names, arr) in topics.items():
            row = arr[k]
            msg = {"timestamp": ts}
            msg.update({n: (float(x) if np.isfinite(x) else None) for n, x in zip(names, row)})
            w.add_message(chans[topic], log_time=int(tn), publish_time=int(tn),
                          data=json.dumps(msg).encode(), sequence=k)
    fox = {"/tf": FRAME_TRANSFORM_SCHEMA, "/scene": SCENE_UPDATE_SCHEMA}
    fchan = {}
    for topic, schema in fox.items():
        sid = w.register_schema(name=schema["title"], encoding="jsonschema", data=json.dumps(schema).encode())
        fchan[topic] = w.register_channel(topic=topic, message_encoding="json", schema_id=sid)
    seq = {t: 0 for t in fox}
    for topic, tn, msg in foxglove_messages(record):
        w.add_message(fchan[topic], log_time=tn, publish_time=tn, data=json.dumps(msg).encode(),
                      sequence=seq[topic])
        seq[topic] += 1
    w.finish()
    return buf.getvalue()
