"""Stages of thesis ch. 5 tracking: automatic gain / smoothing selection and closed-loop runs.

Pure functions per :mod:`motorlab.stages.common`. ``controller`` arrives as an instantiated
:class:`motorlab.controllers.hierarchical.HierarchicalController` (unattached; the stage attaches the
tables), ``task`` as a :class:`motorlab.tasks.CircleTask` / ``WaypointTask``, ``avm`` /
``gains`` as the dicts of :mod:`motorlab.stages.identify`, and ``equilibria`` as the simulate stage's
dict (``u`` (n, m), ``q`` (n, d), ``converged`` (n,)).
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

from motorlab.controllers.rollout import rollout, rollout_to_mcap
from motorlab.controllers.selection import (
    extend_grid,
    gain_candidates,
    grid_edges,
    schedule_candidates,
    select_parameters,
    smoothing_candidates,
)
from motorlab.stages.common import fig_to_png, null_progress
from motorlab.stages.tracking_trial import check_trial, trial_task, trial_trajectory  # noqa: F401 (re-exported)
from motorlab.tasks import PLANES

__all__ = ["select_gains", "select_smoothing", "select_schedule", "track", "track_table",
           "trajectory_figure", "activation_figure", "gains_polar_figure"]

#: The columns of tables 5.1 / 5.2 (and of the one-controller table).
TABLE_COLUMNS = ("avg_error_cm", "max_error_cm", "smoothness", "mean_activation",
                 "real_time_factor", "diverged", "activation_std")

_RECORD_ARRAYS = ("t", "target", "target_velocity", "fingertip", "velocity", "observed",
                  "activation", "command", "velocity_command", "passive_command", "kp", "kd",
                  "error", "scored")


def _tables(plant, avm, gains, equilibria) -> dict:
    return dict(avm_table=avm, gains_table=gains, equilibria=equilibria,
                bounds=plant.activation_bounds())


#: Plan-time checks of stage arguments (read from this source by the plan, which imports the named
#: light functions only; motorlab.pipeline.config.precheck): the selections' trial spec.
PLAN_CHECKS = {"trial_laps": "motorlab.stages.trial_spec.check_trial_spec"}


def _best(sel: dict | None) -> dict:
    if sel is None:
        return {}
    return dict(sel.get("best", sel))


def _hold_traj(trial_hold, equilibria):
    return None if trial_hold is None else trial_hold.trajectory(equilibria)


def _select(plant, controller, task, avm, gains, equilibria, cands, trial_laps, start, rng,
            progress, desc: str, tolerance: float = 0.0, trial_hold=None) -> dict:
    """Run every candidate on the trial task (and, with ``trial_hold``, the trial hold task);
    the best by average error and the full table."""
    traj = trial_trajectory(task, trial_laps, equilibria)
    with progress(total=len(cands), desc=desc) as bar:
        best, df = select_parameters(plant=plant, controller=controller, trajectory=traj,
                                     candidates=cands,
                                     tables=_tables(plant, avm, gains, equilibria),
                                     equilibria=equilibria, rng=rng, start=start,
                                     progress=bar.update, tolerance=tolerance,
                                     hold_trajectory=_hold_traj(trial_hold, equilibria))
    return {"best": best, "table": df}


def _reselect(df) -> tuple[int, "object"]:
    """Index of the most accurate non-diverged row of a (merged) selection table, with the
    rank and selected columns recomputed (tolerance 0: what the gains and schedule use)."""
    score = df["avg_error_cm"].where(~df["diverged"].astype(bool), np.inf)
    df = df.copy()
    df["rank"] = score.rank(method="first").astype(int)
    i = int(np.argmin(score.to_numpy()))
    df["selected"] = np.arange(len(df)) == i
    return i, df


def _extend_edges(run, axes: dict, build, best: dict, df, *, max_extend: int,
                  floors: dict | None = None) -> dict:
    """Grid-edge check of a selection over the product grid ``build(axes)``: while
    the selected value of an axis is its smallest or largest (:func:`grid_edges`) and fewer
    than ``max_extend`` extensions were made, add one value beyond that edge
    (:func:`extend_grid`), evaluate only the new candidates (``run(cands) → (best, table)``)
    and select again over all of them. Returns {best, table, edges (what is still on an edge
    after the extensions), extended {axis: values added}}."""
    import pandas as pd

    axes = {k: [float(x) for x in v] for k, v in axes.items()}
    extended: dict[str, list[float]] = {}
    cands = build(axes)
    for _ in range(max(0, int(max_extend))):
        edges = grid_edges(cands, best, keys=list(axes))
        grew = False
        for k, side in edges.items():
            new = extend_grid(axes[k], side, floor=(floors or {}).get(k, 0.0))
            if new:
                axes[k] = sorted(axes[k] + new)
                extended.setdefault(k, []).extend(new)
                grew = True
        if not grew:
            break
        seen = {tuple(sorted(c.items())) for c in cands}
        fresh = [c for c in build(axes) if tuple(sorted(c.items())) not in seen]
        if not fresh:
            break
        _, df_new = run(fresh)
        cands = cands + fresh
        df = pd.concat([df, df_new], ignore_index=True)
        i, df = _reselect(df)
        best = dict(cands[i])
    return {"best": best, "table": df, "edges": grid_edges(cands, best, keys=list(axes)),
            "extended": extended}


def select_gains(*, plant, controller, task, avm: dict, gains: dict | None = None,
                 equilibria: dict | None = None, kp: Sequence[float] = (1.0, 1.9, 4.0),
                 kd: Sequence[float] = (3.8, 7.6, 15.2), trial_laps: float | dict | list | None = None,
                 start: str = "equilibrium", rng: np.random.Generator | None = None,
                 extend_edges: int = 0, trial_hold=None, progress=null_progress) -> dict:
    """§5.1.1: choose (kp, kd) from the grid kp × kd by average error on a trial task.

    ``task`` is the trial task (``trial_laps`` overrides a CircleTask's laps). kd is before
    ×Δt/2. Every candidate starts from the same state; ``rng`` only matters if the task has
    disturbances (all candidates then see the same noise sequence).

    ``extend_edges`` n > 0: a selected kp or kd on the edge of its grid extends
    that axis by one value (the grid's end ratio) and selects again, up to n times
    (:func:`_extend_edges`); what is still on an edge afterwards is in ``edges``.

    Returns
    -------
    dict — ``best`` {kp, kd}; ``table`` DataFrame (kp, kd, avg_error_cm, max_error_cm,
    smoothness, mean_activation, diverged, rank); ``edges`` {axis: "low" | "high"} and
    ``extended`` {axis: added values}.
    """
    out = _select(plant, controller, task, avm, gains, equilibria, gain_candidates(kp, kd),
                  trial_laps, start, rng, progress, "gain selection", trial_hold=trial_hold)

    def run(cands):
        r = _select(plant, controller, task, avm, gains, equilibria, cands, trial_laps, start,
                    rng, progress, "gain selection (grid extended)", trial_hold=trial_hold)
        return r["best"], r["table"]

    return _extend_edges(run, {"kp": kp, "kd": kd},
                         lambda ax: gain_candidates(ax["kp"], ax["kd"]), out["best"],
                         out["table"], max_extend=extend_edges)


def select_smoothing(*, plant, controller, task, avm: dict, gains: dict | None = None,
                     equilibria: dict | None = None,
                     weights: Sequence[Sequence[float]] = ((1.0, 0.0, 0.0),
                                                           (0.984, 0.014, 0.002),
                                                           (0.95, 0.04, 0.01),
                                                           (0.9, 0.05, 0.05)),
                     selected_gains: dict | None = None, trial_laps: float | dict | list | None = None,
                     tolerance: float = 0.0, start: str = "equilibrium",
                     rng: np.random.Generator | None = None, trial_hold=None,
                     progress=null_progress) -> dict:
    """§5.3.1: choose (α, β, γ) from ``weights`` on a trial task: the most accurate by average
    error, or with ``tolerance`` τ > 0 the smoothest (mean |Δu|) of those within (1 + τ) × the
    lowest average error (smoothing exists to smooth; see
    :func:`motorlab.controllers.selection.select_parameters`).

    ``selected_gains`` (the output of :func:`select_gains`, or its ``best``) is applied first.

    Returns
    -------
    dict — ``best`` {alpha, beta, gamma}; ``table`` DataFrame (alpha, beta, gamma, metrics…).
    """
    base = type(controller)(**{**controller.get_params(), **_best(selected_gains)})
    return _select(plant, base, task, avm, gains, equilibria, smoothing_candidates(weights),
                   trial_laps, start, rng, progress, "smoothing selection", tolerance,
                   trial_hold=trial_hold)


#: Hyperparameters chosen by :func:`select_schedule` (excluded when matching a controller).
SCHEDULE_KEYS = ("gains_scale", "kd_scale", "alpha", "beta", "gamma", "ueq_k", "ueq_lead",
                 "kd_eff_min", "kd_eff_max")
#: The coordinate steps' axes (after the grid, in this order) and their value types.
_COORD = {"ueq_k": lambda v: int(round(float(v))), "ueq_lead": float, "kd_eff_min": float,
          "kd_eff_max": float}


def _own_value(c, axis: str, tabs: dict):
    """The controller's own value of a coordinate axis, as the grid's rows ran it: the floor
    None → 0 (none); the cap "auto" → the number it resolves to on these tables
    (``kd_eff_cap_``), None → None (no cap)."""
    v = getattr(c, axis)
    if axis == "kd_eff_max":
        if v == "auto":
            v = type(c)(**c.get_params()).attach(**tabs).kd_eff_cap_
        return None if v is None else float(v)
    return _COORD[axis](v or 0)


def _floor_under_cap(cand: dict) -> dict:
    """A candidate whose kd·Δt/2 floor is never above its cap: with both numbers given and
    ``kd_eff_min`` > ``kd_eff_max`` the floor is lowered to the cap. The controller applies
    min(floor, cap) anyway (the same run); this keeps the recorded choice what ran (the cap
    step can try caps below the floor the step before chose)."""
    lo, hi = cand.get("kd_eff_min"), cand.get("kd_eff_max")
    if isinstance(lo, (int, float)) and isinstance(hi, (int, float)) and lo > hi:
        return {**cand, "kd_eff_min": float(hi)}
    return cand


def select_schedule(*, plant, task, avm: dict, gains: dict, controller=None,
                    controllers: dict | None = None, equilibria: dict | None = None,
                    gains_scale: Sequence[float] = (0.125, 0.25, 0.5, 1.0),
                    kd_scale: Sequence[float] = (1.0, 2.0, 4.0, 8.0),
                    weights: Sequence[Sequence[float]] | None = None,
                    trial_laps: float | dict | list | None = None, start: str = "equilibrium",
                    selected_smoothing: dict | None = None, reselect_weights: bool = True,
                    extend_edges: int = 0, trial_hold=None,
                    ueq_k: Sequence[int] | None = None,
                    ueq_lead: Sequence[float] | None = None,
                    kd_eff_min: Sequence[float] | None = None,
                    kd_eff_max: Sequence[float] | None = None,
                    rng: np.random.Generator | None = None, progress=null_progress) -> dict:
    """Level and damping of the scheduled gains (and, with ``weights``, the smoothing) of each
    gain-scheduled controller, by the same automatic selection (§5.1.1) on the trial task.

    Candidates: ``gains_scale`` × ``kd_scale`` (× ``weights`` if given); the applied gains are
    (gains_scale·K̂_P(x), gains_scale·kd_scale·K̂_D(x)) with K̂ Algorithm 3's table
    interpolated at the state x. ``gains_scale = kd_scale = 1`` is Algorithm 3 as is.

    ``controllers`` (label → controller) selects for each one separately — the passive term
    changes what the feedback has to do, so the full controller gets its own choice —
    ``controller`` for a single one (label ``"controller"``). Every candidate starts from the
    same state; the candidates of one controller see the same disturbance sequence.

    ``reselect_weights`` False (the thesis: α, β, γ "for the remaining
    demonstrations"): ``weights`` are not searched; the controllers keep the weights of
    ``selected_smoothing`` (the §5.3.1 choice, applied to every candidate here and, by
    :func:`track`, to the run) and only the gains' level and damping are selected.

    ``ueq_k``, ``ueq_lead``, ``kd_eff_min``, ``kd_eff_max`` (lists, or None): after the grid,
    one coordinate step each, in that order, on the same trial with what came before kept
    (:func:`_coordinate_steps` says what each selects and why).

    Returns
    -------
    dict — ``choices`` {label: {gains_scale, kd_scale[, alpha, beta, gamma]}}; ``params``
    {label: the controller's other hyperparameters} (what :func:`track` matches a controller
    by); ``best`` = the first controller's choice; ``table`` DataFrame (controller, the
    candidate's values, metrics, rank within its controller).
    """
    import pandas as pd

    ctrls = _schedule_controllers(controller, controllers, reselect_weights, selected_smoothing)
    if not reselect_weights:
        weights = None
    cands = schedule_candidates(gains_scale, kd_scale, weights)
    traj = trial_trajectory(task, trial_laps, equilibria)
    htraj = _hold_traj(trial_hold, equilibria)
    tabs = _tables(plant, avm, gains, equilibria)
    choices, params, tables, edges, extended = {}, {}, [], {}, {}
    memo: dict = {}   # a coordinate step's current choice was run by the step before (same row)
    with progress(total=len(cands) * len(ctrls), desc="schedule selection") as bar:
        for label, c in ctrls.items():
            def run(cs, c=c, **kw):
                return select_parameters(plant=plant, controller=c, trajectory=traj,
                                         candidates=cs, tables=tabs,
                                         equilibria=equilibria, rng=rng, start=start,
                                         hold_trajectory=htraj, memo=memo, **kw)
            best, df = run(cands, progress=bar.update)
            if extend_edges and not weights:
                ext = _extend_edges(run, {"gains_scale": gains_scale, "kd_scale": kd_scale},
                                    lambda ax: schedule_candidates(ax["gains_scale"],
                                                                   ax["kd_scale"]),
                                    best, df, max_extend=extend_edges)
                best, df = ext["best"], ext["table"]
                edges[label], extended[label] = ext["edges"], ext["extended"]
            else:
                edges[label] = grid_edges(cands, best, keys=["gains_scale", "kd_scale"])
            steps = [(k, vals) for k, vals in (("ueq_k", ueq_k), ("ueq_lead", ueq_lead),
                                               ("kd_eff_min", kd_eff_min),
                                               ("kd_eff_max", kd_eff_max)) if vals]
            if steps:
                grown: dict = {}
                best, df = _coordinate_steps(run, c, tabs, best, df, steps, extend_edges,
                                             edges[label], grown)
                if grown:
                    extended.setdefault(label, {}).update(grown)
            choices[label] = best
            params[label] = {k: (v.item() if hasattr(v, "item") else v)
                             for k, v in c.get_params().items() if k not in SCHEDULE_KEYS}
            tables.append(df.assign(controller=label))
    table = pd.concat(tables, ignore_index=True)
    table = table[["controller"] + [c for c in table.columns if c != "controller"]]
    first = next(iter(choices))
    return {"best": choices[first], "choices": choices, "params": params, "table": table,
            "edges": edges, "extended": extended}


def _schedule_controllers(controller, controllers: dict | None, reselect_weights: bool,
                          selected_smoothing: dict | None) -> dict:
    """{label: controller} of :func:`select_schedule`, each checked to schedule its gains;
    without ``reselect_weights``, a smoothing controller carries ``selected_smoothing``'s
    weights (the thesis's way: α, β, γ kept "for the remaining demonstrations")."""
    ctrls = dict(controllers or {})
    if controller is not None:
        ctrls.setdefault("controller", controller)
    if not ctrls:
        raise ValueError("select_schedule: give controller=... or controllers={label: ...}")
    for label, c in ctrls.items():
        if getattr(c, "gains", None) != "scheduled":
            raise ValueError(f"select_schedule: controller {label!r} must have "
                             f"gains='scheduled', got gains={getattr(c, 'gains', None)!r}")
    if not reselect_weights:
        keep = _best(selected_smoothing)
        ctrls = {k: (type(c)(**{**c.get_params(), **keep})
                     if keep and (c.alpha, c.beta, c.gamma) != (1.0, 0.0, 0.0) else c)
                 for k, c in ctrls.items()}
    return ctrls


def _coordinate_steps(run, c, tabs, best: dict, df, steps, extend_edges: int, edges: dict,
                      extended: dict):
    """The coordinate steps of :func:`select_schedule` after its gains grid, each selecting
    one more option of controller ``c`` on the trial with the choices before it kept; a
    choice on its list's top extends the list (``extend_edges``). Returns (best, table);
    ``edges`` and ``extended`` (this controller's) are updated in place.

    ``ueq_k`` (neighbour counts, or None): after the grid, the equilibrium lookup's neighbours
    (:class:`~motorlab.controllers.hierarchical.HierarchicalController` ``ueq_k``: the passive
    term's and the anchor's u_eq(q_r)) are selected for each controller on the same trial with
    its grid choice kept (a coordinate step; with ``extend_edges`` a choice on the list's top
    extends it); the ``table`` rows of that step have ``step`` = ``"ueq_k"``. None: the
    controller's own (the thesis's 1-NN).

    ``ueq_lead`` (seconds ≥ 0, or None): then, the same way, the lead of that lookup
    (``HierarchicalController.ueq_lead``: u_eq at q_r + lead·q̇_r; 0 = at q_r, the thesis).
    Why: the passive term and the anchor ask for the equilibrium of the reference, which the
    plant reaches only after its activation and mechanical lag, so along the circle the held
    equilibrium trails the reference (the 2-D passive controller's error grew to 0.076 cm in one
    stretch of the trial circle, kp being low there). At a still target it changes nothing.

    ``kd_eff_min`` (values ≥ 0, or None): then, the same way, a floor on the applied velocity
    coefficient kd·Δt/2 (``HierarchicalController.kd_eff_min``; 0 = none). Algorithm 3's NNLS
    puts kd at 0 for many table entries (a corner of kp, kd ≥ 0), and kd_scale leaves 0 at 0:
    where the lookup averages such entries the velocity loop is undamped.

    ``kd_eff_max`` (values > 0, or None): last, the same way, the cap on the applied kd·Δt/2
    (``HierarchicalController.kd_eff_max``; the floor is never above it). Why: the cap the
    controller derives from the carry-over ("auto", min(1, 1/ā)) is where the one-step model says
    the velocity loop would still settle; the muscles' activation lag is not in that model, and
    on the 2-D finger at thesis scale the passive controller, its kd·Δt/2 switching between the
    floor 0.5 and the auto cap 0.75 as the gains lookup follows its own velocity, locked into a
    5-step limit cycle (±7 cm/s) at one evaluation hold point. The step searches only at and
    below the controller's own cap (``auto`` resolved to its number: the carry-over model's bound
    for the velocity loop; the lag it leaves out only lowers that bound), so the candidates are
    that cap and the given values under it, and the grid never extends above it (a choice there
    is reported in ``edges``). The earlier rows of the table carry the cap the controller ran
    with.
    """
    import pandas as pd

    own = {k: _own_value(c, k, tabs) for k, _ in steps}
    best = {**best, **own}
    df = df.assign(step="grid", **own)
    for axis, vals in steps:
        top = own[axis] if axis == "kd_eff_max" else None
        if top is not None:  # the cap only goes down from the controller's own
            vals = sorted({float(top), *(float(v) for v in vals if v < top)}, reverse=True)

        def build(ax, gb=dict(best), axis=axis, top=top):
            return [_floor_under_cap({**gb, axis: _COORD[axis](v)})
                    for v in ax[axis] if top is None or v <= top]

        b, dk = run(build({axis: vals}))
        ext = _extend_edges(run, {axis: vals}, build, b, dk, max_extend=extend_edges,
                            floors={axis: 1.0 if axis == "ueq_k" else 0.0})
        best = ext["best"]
        df = df.assign(selected=False)
        df = pd.concat([df, ext["table"].assign(step=axis)], ignore_index=True)
        edges.update(ext["edges"])
        if ext["extended"]:
            extended.update(ext["extended"])
    return best, df


def _schedule_for(own: dict, selected: dict | None) -> dict:
    """The schedule choice made for the controller with hyperparameters ``own`` (matched on
    everything but the selected keys); {} if none was made for it."""
    if not selected:
        return {}
    if "choices" not in selected:  # a bare {gains_scale, ...} or {"best": ...}
        return _best(selected)
    for label, base in selected.get("params", {}).items():
        if all(k in own and own[k] == v for k, v in base.items()):
            return dict(selected["choices"][label])
    return {}


def track(*, plant, controller, task, avm: dict, gains: dict | None = None,
          equilibria: dict | None = None, selected_gains: dict | None = None,
          selected_smoothing: dict | None = None, selected_schedule: dict | None = None,
          start: str = "equilibrium",
          mcap: bool = True, figures: bool = True, rng: np.random.Generator | None = None,
          progress=null_progress) -> dict:
    """Closed-loop tracking of ``task`` by ``controller`` on ``plant`` (Tables 5.1 / 5.2).

    ``selected_gains`` / ``selected_smoothing`` / ``selected_schedule`` (outputs of the
    selection stages) override the controller's kp, kd / alpha, beta, gamma / gains_scale,
    kd_scale (and the weights chosen with them) when given: the gains for every controller
    (they matter only with fixed gains), the smoothing only for controllers whose own weights
    are not (1, 0, 0), the schedule only for gain-scheduled controllers (there it also replaces
    the smoothing, which was selected together with it), matched to the controller it was made
    for (:func:`select_schedule` with several controllers).

    Returns
    -------
    dict — ``metrics`` (avg_error_cm, max_error_cm, smoothness, mean_activation, diverged,
    n_scored, real_time_factor), ``timing`` (wall_s, sim_s, controller_s, plant_s,
    real_time_factor, plant_real_time_factor, controller_us_per_step), ``params`` (controller
    hyperparameters used), ``info`` (muscles, config_names, dt, task name); record arrays
    ``t`` (T,) s, ``target``, ``target_velocity``, ``fingertip``, ``velocity``, ``observed``
    (T, d) SI, ``activation``, ``command`` (T, m), ``velocity_command``, ``passive_command``
    (T, d) m/s, ``kp``, ``kd`` (T,), ``error`` (T,) m, ``scored`` (T,) bool; ``mcap`` (bytes)
    and PNG bytes ``fig_trajectory``, ``fig_activations``, ``fig_gains_polar`` when enabled.
    """
    own = controller.get_params()
    smoothing_on = (own["alpha"], own["beta"], own["gamma"]) != (1.0, 0.0, 0.0)
    # the selected smoothing replaces the preset's weights only where the preset smooths at all
    sched = _schedule_for(own, selected_schedule) if own["gains"] == "scheduled" else {}
    if not smoothing_on:
        sched = {k: v for k, v in sched.items() if k not in ("alpha", "beta", "gamma")}
    params = {**own, **_best(selected_gains),
              **(_best(selected_smoothing) if smoothing_on else {}), **sched}
    ctrl = type(controller)(**params).attach(**_tables(plant, avm, gains, equilibria))
    traj = task.trajectory(equilibria)
    with progress(total=1, desc=f"track {traj.name}") as bar:
        rec = rollout(plant, ctrl, traj, rng=rng, start=start, equilibria=equilibria)
        bar.update(1)
    out = {k: np.asarray(rec[k]) for k in _RECORD_ARRAYS}
    out["metrics"] = rec["metrics"]
    out["timing"] = rec["timing"]
    out["params"] = {k: (v.item() if hasattr(v, "item") else v) for k, v in params.items()}
    out["info"] = {"muscles": rec["muscles"], "config_names": rec["config_names"],
                   "dt": rec["dt"], "task": traj.name}
    if mcap:
        out["mcap"] = rollout_to_mcap(rec)
    if figures:
        plane = getattr(task, "plane", "q1q2")
        out["fig_trajectory"] = trajectory_figure(rec, plane=plane)
        out["fig_activations"] = activation_figure(rec)
        if ctrl.gains == "scheduled":
            out["fig_gains_polar"] = gains_polar_figure(rec, plane=plane)
    return out


def controller_label(controller, presets: dict | None) -> str:
    """The name of the preset (``conf/controller/*.yaml``, as given in ``presets``) whose
    hyperparameters ``controller`` has, else ``"custom"``."""
    own = controller.get_params()
    for name, p in (presets or {}).items():
        if p.get_params() == own:
            return str(name)
    return "custom"


def track_table(*, result: dict, controller, presets: dict | None = None,
                thesis: dict | None = None) -> dict:
    """One closed-loop run as a one-row table with the columns of tables 5.1 / 5.2: the
    ``controller`` label (the preset it equals, or ``custom``), :data:`TABLE_COLUMNS`, and the
    thesis's values for that preset (``thesis_*``); the run's metrics as flat values (what a
    sweep's comparison table shows, one row per controller), figures and the MCAP rollout."""
    from motorlab.stages.report import table

    label = controller_label(controller, presets)
    out = table(results=result, labels=[{"controller": label}], columns=list(TABLE_COLUMNS),
                thesis=thesis)
    for k in ("fig_trajectory", "fig_activations", "fig_gains_polar"):
        if isinstance(result.get(k), (bytes, bytearray)):
            out[k[4:]] = bytes(result[k])
    if isinstance(result.get("mcap"), (bytes, bytearray)):
        out[f"{label}_rollout"] = bytes(result["mcap"])
    return out


def trajectory_figure(rec: dict, *, plane: str = "q1q2") -> bytes:
    """Target (dashed blue) vs actual (solid red) in the task plane, cm (Figs. 5.2a/c):
    q1q2 = viewed from above, q1q3 = viewed from the side."""
    import matplotlib.pyplot as plt

    a, b = PLANES.get(plane, (0, 1))
    sc = np.asarray(rec["scored"], bool)
    tq = np.asarray(rec["target"])[sc] * 100
    fq = np.asarray(rec["fingertip"])[sc] * 100
    fig, ax = plt.subplots(figsize=(4.5, 4.5))
    ax.plot(tq[:, a], tq[:, b], "b--", lw=1.2, label="target")
    ax.plot(fq[:, a], fq[:, b], "r-", lw=1.0, label="actual")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel(f"q{a + 1} (cm)")
    ax.set_ylabel(f"q{b + 1} (cm)")
    m = rec.get("metrics", {})
    ax.set_title(f"avg {m.get('avg_error_cm', float('nan')):.4f} cm, "
                 f"max {m.get('max_error_cm', float('nan')):.4f} cm")
    ax.legend(loc="best", fontsize=8)
    return fig_to_png(fig)


def activation_figure(rec: dict) -> bytes:
    """Muscle activations over time (Figs. 5.2b/d)."""
    import matplotlib.pyplot as plt

    t = np.asarray(rec["t"])
    U = np.asarray(rec["activation"])
    fig, ax = plt.subplots(figsize=(7, 3))
    for i, name in enumerate(rec.get("muscles", [f"u{i}" for i in range(U.shape[1])])):
        ax.plot(t, U[:, i], lw=0.9, label=name)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("activation")
    ax.set_ylim(-0.02, 1.02)
    ax.legend(loc="upper right", fontsize=7, ncol=3)
    return fig_to_png(fig)


def gains_polar_figure(rec: dict, *, plane: str = "q1q3") -> bytes:
    """Polar plots of K_P and K_D along the circle (Fig. 5.11): angle = target phase about the
    circle centre, radius = 1 + (value − mean)/range (mean-shifted and range-scaled, as the
    thesis plots them). Titles give the raw ranges (kd before ×Δt/2)."""
    import matplotlib.pyplot as plt

    a, b = PLANES.get(plane, (0, 2))
    sc = np.asarray(rec["scored"], bool)
    tq = np.asarray(rec["target"])[sc]
    c = tq.mean(axis=0)
    th = np.arctan2(tq[:, b] - c[b], tq[:, a] - c[a])
    fig, axes = plt.subplots(1, 2, subplot_kw={"projection": "polar"}, figsize=(8, 4))
    for ax, key in zip(axes, ("kp", "kd")):
        x = np.asarray(rec[key])[sc]
        rng_ = float(x.max() - x.min())
        r = 1.0 + (x - x.mean()) / (rng_ if rng_ > 0 else 1.0)
        ax.plot(th, r, lw=1.0)
        ax.set_title(f"{key.upper()} {x.min():.4g}–{x.max():.4g}", fontsize=9)
    return fig_to_png(fig)
