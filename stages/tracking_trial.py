"""The selections' trial task of chapter 5 (:func:`motorlab.stages.tracking.select_gains`,
``select_smoothing``, ``select_schedule``): the task the candidates are scored on, derived from the
evaluation task and never equal to it.

The spec (``params.ch5.trial``) is checked by :func:`motorlab.stages.trial_spec.check_trial_spec`,
at plan time and here; :func:`check_trial` refuses a trial circle that covers the evaluation circle
(decided at run time, from the circle's geometry).
"""
from __future__ import annotations

import numpy as np

from motorlab.stages.trial_spec import check_trial_spec

__all__ = ["trial_task", "trial_trajectory", "check_trial"]


def _with(task, **over):
    """A copy of ``task`` with the given (non-None) parameters it has replaced (a HoldTask has
    no ``laps``: a trial-length override leaves it as it is)."""
    own = task.get_params()
    return type(task)(**{**own, **{k: v for k, v in over.items() if v is not None and k in own}})


def trial_task(task, trial=None, equilibria: dict | None = None):
    """The selections' trial task derived from the evaluation task ``task``.

    ``trial``: None → ``task`` as it is; a number → that many laps of ``task`` from its own start
    (0.5: the first half-lap, the trial of before); a mapping with any of :data:`~motorlab.stages.trial_spec.TRIAL_FIELDS`,
    for a :class:`~motorlab.tasks.CircleTask` a neighbouring circle:

    * ``laps`` — laps of the trial circle (default: the task's);
    * ``radius_scale`` — the trial radius over the evaluation's (default 1);
    * ``centre_shift`` — the trial centre moved by these fractions of the evaluation radius along
      the plane's two axes (a number: along the first axis; default 0);
    * ``direction`` — +1 the evaluation's sense of rotation, −1 the opposite (default +1);
    * ``phase`` — radians added to the evaluation's start angle (default 0).

    The evaluation's centre and radius are resolved first (``equilibria``: the workspace a null
    centre / radius is placed in), so the trial is a neighbour of the circle actually scored.
    A task that is not a circle (a waypoint or hold task) takes only ``laps`` where it has it.

    Raises ValueError when the trial would be the evaluation circle itself: the same centre,
    radius and direction for at least the evaluation's laps (whatever the phase) — every
    selection is made on the trial task, never on the evaluation task.
    """
    from motorlab.tasks import CircleTask

    if trial is None:
        return task
    if isinstance(trial, (list, tuple)):
        raise ValueError("trial_task: one trial spec, not a list (trial_trajectory runs a list)")
    check_trial_spec(trial)
    if isinstance(trial, (int, float)) and not isinstance(trial, bool):
        trial = {"laps": float(trial)}
    trial = dict(trial)
    laps = trial.get("laps")
    if not isinstance(task, CircleTask):
        return _with(task, laps=laps)
    scale = float(trial.get("radius_scale", 1.0) if trial.get("radius_scale") is not None else 1.0)
    shift = trial.get("centre_shift") or 0.0
    shift = (np.r_[float(shift), 0.0] if np.ndim(shift) == 0
             else np.asarray([float(x) for x in shift], float))
    if shift.shape != (2,):
        raise ValueError(f"trial.centre_shift: a number or two numbers, got {trial['centre_shift']!r}")
    direction = int(trial.get("direction") or 1)
    if direction not in (-1, 1):
        raise ValueError(f"trial.direction: +1 or -1, got {direction}")
    if scale <= 0:
        raise ValueError(f"trial.radius_scale: > 0, got {scale}")
    dphase = float(trial.get("phase") or 0.0)
    if scale == 1.0 and not shift.any() and direction == 1 and dphase == 0.0:
        out = _with(task, laps=laps)   # the evaluation's own start (no geometry resolved)
    else:
        centre, r, (a, b) = task.geometry(equilibria)
        centre = centre.copy()
        centre[a] += shift[0] * r
        centre[b] += shift[1] * r
        out = _with(task, centre=[float(x) for x in centre], radius=float(scale * r),
                    laps=laps, phase=float(task.phase) + dphase,
                    direction=int(task.direction) * direction)
    check_trial(task, out, equilibria)
    return out


def trial_trajectory(task, trial=None, equilibria: dict | None = None):
    """The selections' trial :class:`~motorlab.tasks.Trajectory`: :func:`trial_task`'s, or with
    ``trial`` a list of specs, their trajectories one after the other (e.g. the circles of radius
    0.9 and 1.1 × the evaluation's, one lap each: every posture on both sides of the evaluation
    circle). Each later part begins with its own unscored hold, the target moving there from
    where the part before ended by a cosine ramp over the first half of that hold (as
    :class:`~motorlab.tasks.HoldTask` moves between its points)."""
    from motorlab.tasks import Trajectory, cosine_ramp

    if trial is None or isinstance(trial, (int, float, dict)) or hasattr(trial, "keys"):
        return trial_task(task, trial, equilibria).trajectory(equilibria)
    check_trial_spec(trial)   # a non-empty list of specs, each named by its index when it is wrong
    parts = [trial_task(task, t, equilibria).trajectory(equilibria) for t in trial]
    qs, qds, sc = [parts[0].q], [parts[0].qd], [parts[0].scored]
    for prev, tr in zip(parts, parts[1:]):
        q, qd = tr.q.copy(), tr.qd.copy()
        n_hold = int(np.argmax(tr.scored)) if tr.scored.any() else len(q)
        n_ramp = n_hold // 2
        if n_ramp > 0:
            q[:n_ramp], qd[:n_ramp] = cosine_ramp(prev.q[-1], q[0], n_ramp, tr.dt)
        qs.append(q)
        qds.append(qd)
        sc.append(tr.scored)
    q = np.vstack(qs)
    return Trajectory(t=np.arange(len(q)) * parts[0].dt, q=q, qd=np.vstack(qds),
                      scored=np.concatenate(sc), dt=parts[0].dt,
                      name="+".join(p.name for p in parts), disturbances=parts[0].disturbances)


def check_trial(task, trial, equilibria: dict | None = None) -> None:
    """ValueError when the circle ``trial`` covers the evaluation circle ``task``: the same centre,
    radius and sense of rotation for at least as many laps (any phase)."""
    from motorlab.tasks import CircleTask

    if not (isinstance(task, CircleTask) and isinstance(trial, CircleTask)):
        return
    if trial.plane != task.plane or trial.laps < task.laps or trial.direction != task.direction:
        return
    c0, r0, _ = task.geometry(equilibria)
    c1, r1, _ = trial.geometry(equilibria)
    if np.allclose(c0, c1, rtol=0, atol=1e-9) and np.isclose(r0, r1, rtol=1e-9, atol=0):
        raise ValueError(
            f"the trial task is the evaluation circle itself (centre, radius and direction equal, "
            f"{trial.laps} ≥ {task.laps} laps): the selections would score the evaluation task; "
            "give the trial fewer laps, another radius or centre, or the other direction")
