"""The selections' trial task (issue 23): a neighbour of the evaluation circle, never the
evaluation circle itself; the option reaches every select_* stage."""
from __future__ import annotations

import numpy as np
import pytest

from motorlab.tasks import CircleTask, HoldTask

C, R = [0.1, 0.2, 0.3], 0.02


def _eval(**kw):
    return CircleTask(plane="q1q3", centre=C, radius=R, period=1.0, hold=0.1, **kw)


def _radii(tr, centre=C, axes=(0, 2)):
    q = tr.q[tr.scored]
    return np.hypot(q[:, axes[0]] - centre[axes[0]], q[:, axes[1]] - centre[axes[1]])


def _fake_equilibria(n=3000, seed=0):
    q = np.random.default_rng(seed).uniform([0.0, 0.0, 0.0], [0.06, 0.03, 0.08], size=(n, 3))
    return {"q": q, "u": np.zeros((n, 4)), "converged": np.ones(n, bool)}


# -- CircleTask.direction ------------------------------------------------------------------------
def test_circle_direction_traces_the_same_circle_the_other_way():
    fw, bw = _eval().trajectory(), _eval(direction=-1).trajectory()
    assert len(fw) == len(bw)
    np.testing.assert_array_equal(fw.q[0], bw.q[0])                 # same start point
    np.testing.assert_allclose(_radii(bw), R)
    qf, qb = fw.q[fw.scored], bw.q[bw.scored]
    # phase 0: the reversed lap is the forward one mirrored in the first axis (angle -theta)
    np.testing.assert_allclose(qb[:, [0, 1]], qf[:, [0, 1]], atol=1e-15)
    np.testing.assert_allclose(qb[:, 2] - C[2], -(qf[:, 2] - C[2]), atol=1e-15)
    np.testing.assert_allclose(np.gradient(qb, bw.dt, axis=0)[1:-1], bw.qd[bw.scored][1:-1],
                               atol=1e-5)
    # counter-clockwise by default: the second axis rises first
    assert fw.qd[fw.scored][0, 2] > 0 > bw.qd[bw.scored][0, 2]
    with pytest.raises(ValueError, match="direction"):
        _eval(direction=0).check_params()
    with pytest.raises(ValueError):
        _eval(direction=2).check_params()


# -- trial_task ----------------------------------------------------------------------------------
def test_trial_task_number_is_laps_of_the_evaluation_circle():
    from motorlab.stages.tracking import trial_task

    ev = _eval()
    half = trial_task(ev, 0.5)
    assert half.laps == 0.5 and half.get_params() == {**ev.get_params(), "laps": 0.5}
    assert trial_task(ev, None) is ev
    # the half lap's points are the first half of the evaluation lap (the trial of before)
    t0, t1 = ev.trajectory(), half.trajectory()
    np.testing.assert_array_equal(t1.q, t0.q[:len(t1)])


def test_trial_task_neighbouring_circles():
    from motorlab.stages.tracking import trial_task

    ev = _eval()
    inner = trial_task(ev, {"laps": 1.0, "radius_scale": 0.9})
    np.testing.assert_allclose(_radii(inner.trajectory()), 0.9 * R)
    shifted = trial_task(ev, {"laps": 1.0, "centre_shift": [0.1, -0.2]})
    np.testing.assert_allclose(shifted.centre, [C[0] + 0.1 * R, C[1], C[2] - 0.2 * R])
    assert shifted.radius == pytest.approx(R)
    along = trial_task(ev, {"laps": 1.0, "centre_shift": 0.5})
    np.testing.assert_allclose(along.centre, [C[0] + 0.5 * R, C[1], C[2]])
    rev = trial_task(ev, {"laps": 1.0, "direction": -1})
    assert rev.direction == -1
    ph = trial_task(ev, {"laps": 1.0, "radius_scale": 1.1, "phase": 1.0})
    assert ph.phase == pytest.approx(1.0) and ph.radius == pytest.approx(1.1 * R)
    # a null centre / radius is resolved against the workspace first: the trial's centre is the
    # evaluation's (not re-placed for the new radius)
    eq = _fake_equilibria()
    placed = CircleTask(plane="q1q3")
    c0, r0, _ = placed.geometry(eq)
    tr = trial_task(placed, {"laps": 1.0, "radius_scale": 0.9}, eq)
    np.testing.assert_allclose(tr.centre, c0)
    assert tr.radius == pytest.approx(0.9 * r0)


@pytest.mark.parametrize("spec", [1.0, 2.0, {"laps": 1.0}, {"laps": 1.0, "phase": 2.0},
                                  {"laps": 1.5, "radius_scale": 1.0, "centre_shift": [0, 0]},
                                  {"laps": 1.0, "phase": 6.283185307179586}])
def test_trial_task_refuses_the_evaluation_circle_itself(spec):
    from motorlab.stages.tracking import trial_task, trial_trajectory

    with pytest.raises(ValueError, match="evaluation circle itself"):
        trial_task(_eval(), spec)
    with pytest.raises(ValueError, match="evaluation circle itself"):
        trial_trajectory(_eval(), [{"laps": 1.0, "radius_scale": 0.9}, spec])


def test_trial_task_bad_specs_are_named():
    from motorlab.stages.tracking import trial_task

    with pytest.raises(ValueError, match="unknown"):
        trial_task(_eval(), {"laps": 1.0, "radius": 0.9})
    with pytest.raises(ValueError, match="direction"):
        trial_task(_eval(), {"direction": 0.5})
    with pytest.raises(ValueError, match="radius_scale"):
        trial_task(_eval(), {"radius_scale": -1.0})
    with pytest.raises(ValueError, match="centre_shift"):
        trial_task(_eval(), {"centre_shift": [0.1, 0.2, 0.3]})
    # a hold task takes only the laps it does not have: unchanged
    h = HoldTask(points=[C])
    assert trial_task(h, {"laps": 1.0}).get_params() == h.get_params()


def test_trial_trajectory_runs_the_listed_circles_one_after_the_other():
    from motorlab.stages.tracking import trial_task, trial_trajectory

    ev = _eval()
    spec = [{"laps": 1.0, "radius_scale": 0.9}, {"laps": 1.0, "radius_scale": 1.1}]
    a, b = (trial_task(ev, s).trajectory() for s in spec)
    tr = trial_trajectory(ev, spec)
    assert len(tr) == len(a) + len(b) and tr.scored.sum() == a.scored.sum() + b.scored.sum()
    np.testing.assert_array_equal(tr.q[:len(a)], a.q)
    np.testing.assert_array_equal(tr.q[len(a):][b.scored], b.q[b.scored])   # scored: as given
    np.testing.assert_allclose(np.sort(np.unique(np.round(_radii(tr), 12))), [0.9 * R, 1.1 * R])
    # the unscored hold between them moves the target by a ramp, not a jump
    step = np.linalg.norm(np.diff(tr.q, axis=0), axis=1).max()
    lap_step = np.linalg.norm(np.diff(b.q[b.scored], axis=0), axis=1).max()
    assert step < 2 * lap_step
    assert trial_trajectory(ev, 0.5).q.shape == trial_task(ev, 0.5).trajectory().q.shape


def test_the_ramp_between_trial_circles_has_the_velocity_of_its_positions():
    """Regression (found on 1a35da1, the commit that made the pair of circles the default
    trial): the ramp's end point was read through a view of the positions it overwrote, so the
    ramp's reference velocity was zero while its positions moved (the selections' thesis-scale
    numbers measured with that code were not the code's of 8a2a328 on). The reference velocity
    of every step of the ramp is the derivative of its positions."""
    from motorlab.stages.tracking import trial_task, trial_trajectory

    ev = _eval()
    spec = [{"laps": 1.0, "radius_scale": 0.9}, {"laps": 1.0, "radius_scale": 1.1}]
    a = trial_task(ev, spec[0]).trajectory()
    tr = trial_trajectory(ev, spec)
    n_ramp = int(np.argmax(trial_task(ev, spec[1]).trajectory().scored)) // 2
    ramp = slice(len(a), len(a) + n_ramp)
    q, qd = tr.q[ramp], tr.qd[ramp]
    assert np.linalg.norm(q[-1] - q[0]) > 0.1 * R          # the ramp moves ...
    assert np.abs(qd).max() > 0                            # ... and says so
    central = (q[2:] - q[:-2]) / (2 * tr.dt)               # its velocity is its positions' derivative
    np.testing.assert_allclose(qd[1:-1], central, rtol=0, atol=0.02 * np.abs(central).max())


# -- the configs: the trial is never the evaluation task, and it reaches the select_* stages -----
def _compose(overrides):
    from motorlab.pipeline.cli.app import compose, to_plain

    return to_plain(compose(overrides))


_SELECT = ("select_gains", "select_smoothing", "select_schedule")


@pytest.mark.parametrize("exp", ["table_5_1", "table_5_2", "track_2d", "table_5_1_probe"])
def test_default_trial_is_never_the_evaluation_circle(exp):
    """Every point the default trial scores is off the evaluation circle (radius 0.9 or 1.1 of
    it): a trial that were the evaluation circle, or any part of it, fails here."""
    from hydra.utils import instantiate

    from motorlab.stages.tracking import trial_trajectory

    cfg = _compose([f"experiment={exp}"])
    spec = cfg["params"]["select"]["trial_laps"]
    assert spec == cfg["params"]["ch5"]["trial"] and isinstance(spec, list)
    task = instantiate(cfg["task"])
    eq = _fake_equilibria()
    centre, r, axes = task.geometry(eq)
    ev = task.trajectory(eq)

    def off_the_evaluation_circle(tr):
        d = np.linalg.norm(tr.q[tr.scored][:, None, :] - ev.q[ev.scored][None, ::7, :], axis=2)
        return np.abs(_radii(tr, centre, axes) - r).min() > 0.05 * r and d.min() > 0.05 * r

    tr = trial_trajectory(task, spec, eq)
    assert off_the_evaluation_circle(tr)
    # the check catches a trial on the evaluation circle (the half lap of before)
    assert not off_the_evaluation_circle(trial_trajectory(task, 0.5, eq))
    # ... and it covers every angle of the lap (both circles, a full lap each)
    q = tr.q[tr.scored]
    ang = np.arctan2(q[:, axes[1]] - centre[axes[1]], q[:, axes[0]] - centre[axes[0]])
    assert np.histogram(ang, bins=36, range=(-np.pi, np.pi))[0].min() > 0


@pytest.mark.parametrize("exp", ["table_5_1", "table_5_2"])
@pytest.mark.parametrize("ch5,want", [(None, "default"), ("half_lap", 0.5), ("thesis", 0.5)])
def test_trial_option_reaches_every_selection_stage(exp, ch5, want):
    cfg = _compose([f"experiment={exp}"] + ([f"ch5={ch5}"] if ch5 else []))
    expect = cfg["params"]["ch5"]["trial"] if want == "default" else want
    if want == "default":
        assert expect == [{"laps": 1.0, "radius_scale": 0.9}, {"laps": 1.0, "radius_scale": 1.1}]
    for st in _SELECT:
        assert cfg["pipeline"]["stages"][st]["with"]["trial_laps"] == expect, st
    # the old trial is one override away, with the lookup lead it was measured without
    sched = cfg["pipeline"]["stages"]["select_schedule"]["with"]
    if ch5:
        assert sched["ueq_lead"] is None
    else:
        assert sched["ueq_lead"] and 0.0 in sched["ueq_lead"]


def test_half_lap_is_the_default_but_for_the_trial_and_the_lead():
    d, h = _compose(["experiment=table_5_1"]), _compose(["experiment=table_5_1", "ch5=half_lap"])
    for c in (d, h):
        c["params"]["ch5"].pop("trial")
        c["params"]["ch5"].pop("ueq_lead")
        c["params"]["select"].pop("trial_laps")
        for st in _SELECT:
            c["pipeline"]["stages"][st]["with"].pop("trial_laps")
        c["pipeline"]["stages"]["select_schedule"]["with"].pop("ueq_lead")
    assert d == h


def test_select_stages_score_the_trial_trajectory(toy, toy_tables, monkeypatch):
    """select_gains / select_smoothing / select_schedule run their candidates on
    trial_trajectory(task, trial_laps) — the neighbouring circles, not the task."""
    import motorlab.stages.tracking as T
    from motorlab.pipeline.config.presets import controller as controller_preset

    seen = []
    real = T.select_parameters

    def spy(**kw):
        seen.append(kw["trajectory"])
        return real(**kw)

    monkeypatch.setattr(T, "select_parameters", spy)
    kw = dict(plant=toy, avm=toy_tables["avm"], gains=toy_tables["gains"],
              equilibria=toy_tables["equilibria"], rng=np.random.default_rng(0))
    task = CircleTask(plane="q1q3", radius_fraction=0.1, period=0.5, hold=0.05)
    spec = [{"laps": 1.0, "radius_scale": 0.9}, {"laps": 1.0, "radius_scale": 1.1}]
    want = T.trial_trajectory(task, spec, toy_tables["equilibria"])
    T.select_gains(controller=controller_preset("variable_avm"), task=task, kp=[60.0],
                   kd=[100.0], trial_laps=spec, **kw)
    T.select_smoothing(controller=controller_preset("smoothed"), task=task,
                       weights=[(1, 0, 0)], trial_laps=spec, **kw)
    T.select_schedule(controllers={"passive": controller_preset("passive")}, task=task,
                      gains_scale=[1.0], kd_scale=[1.0], trial_laps=spec, **kw)
    assert len(seen) == 3
    for tr in seen:
        np.testing.assert_array_equal(tr.q, want.q)
        np.testing.assert_array_equal(tr.scored, want.scored)
    with pytest.raises(ValueError, match="evaluation circle itself"):
        T.select_gains(controller=controller_preset("variable_avm"), task=task, kp=[60.0],
                       kd=[100.0], trial_laps=1.0, **kw)
