import numpy as np

from motorlab.controllers.hierarchical import HierarchicalController
from motorlab.pipeline.config.presets import controller as controller_preset
from motorlab.stages.identify import location_figures
from motorlab.stages.tracking import select_gains, select_smoothing, track
from motorlab.tasks import CircleTask

PNG = b"\x89PNG"


def test_avm_and_gains_tables(toy, toy_tables):
    avm, gains = toy_tables["avm"], toy_tables["gains"]
    assert avm["R"].shape == (30, 3, 6) and avm["q"].shape == (30, 3)
    assert avm["converged"].all()
    np.testing.assert_allclose(avm["R"], np.broadcast_to(toy.true_avm(0.003), (30, 3, 6)),
                               atol=1e-14)
    n = len(gains["kp"])
    assert 40 <= n <= 40 * 11
    for k in ("q", "qd", "kp", "kd", "kd_eff", "residual", "u", "t_ms"):
        assert len(gains[k]) == n, k
    assert np.all(gains["kp"] >= 0) and np.all(gains["kd"] >= 0)
    figs = location_figures(avm=avm, gains=gains)
    assert figs["fig_avm_locations"][:4] == PNG and figs["fig_gains_locations"][:4] == PNG


def test_selection_and_track_stages(toy, toy_tables):
    kw = dict(plant=toy, avm=toy_tables["avm"], gains=toy_tables["gains"],
              equilibria=toy_tables["equilibria"])
    task = CircleTask(plane="q1q3", radius_fraction=0.1, period=1.0, hold=0.1)
    sg = select_gains(controller=controller_preset("variable_avm"), task=task,
                      kp=[1.9, 60.0], kd=[7.6, 100.0], trial_laps=0.5,
                      rng=np.random.default_rng(0), **kw)
    assert len(sg["table"]) == 4 and sg["best"]["kp"] == 60.0
    assert sg["table"].loc[sg["table"]["rank"] == 1, "kp"].item() == 60.0
    ss = select_smoothing(controller=controller_preset("smoothed"), task=task,
                          weights=[(1, 0, 0), (0.998, 0.0015, 0.0005)], selected_gains=sg,
                          trial_laps=0.5, rng=np.random.default_rng(0), **kw)
    assert set(ss["best"]) == {"alpha", "beta", "gamma"} and len(ss["table"]) == 2
    out = track(controller=controller_preset("passive"), task=task,
                rng=np.random.default_rng(0), **kw)
    for k in ("metrics", "timing", "params", "info", "t", "target", "fingertip", "velocity",
              "activation", "velocity_command", "kp", "kd", "error", "scored", "mcap"):
        assert k in out, k
    assert out["mcap"][:5] == b"\x89MCAP"
    from motorlab.controllers.rollout import rollout_to_mcap
    assert rollout_to_mcap(out) == out["mcap"]  # the stage output re-exports identically
    for k in ("fig_trajectory", "fig_activations", "fig_gains_polar"):
        assert out[k][:4] == PNG
    assert out["metrics"]["avg_error_cm"] < 0.2
    out2 = track(controller=controller_preset("smoothed"), task=task,
                 selected_gains=sg, selected_smoothing=ss, rng=np.random.default_rng(0),
                 mcap=False, figures=False, **kw)
    assert out2["params"]["kp"] == 60.0 and "mcap" not in out2


def test_stage_outputs_encode_with_the_pipeline_serializer(toy, toy_tables):
    import pytest

    serialize = pytest.importorskip("motorlab.pipeline.store.serialize")
    task = CircleTask(plane="q1q2", radius_fraction=0.1, period=1.0, laps=0.5, hold=0.1)
    kw = dict(plant=toy, avm=toy_tables["avm"], gains=toy_tables["gains"],
              equilibria=toy_tables["equilibria"])
    outs = [toy_tables["avm"], toy_tables["gains"],
            location_figures(avm=toy_tables["avm"], gains=toy_tables["gains"]),
            select_gains(controller=HierarchicalController(), task=task, kp=[30.0], kd=[100.0],
                         **kw),
            track(controller=controller_preset("passive"), task=task, **kw)]
    for out in outs:
        kind, parts = serialize.encode(out)
        assert kind == "dict" and parts


def test_schedule_selection_per_controller_and_its_use_in_track(toy, toy_tables):
    import pytest

    from motorlab.stages.tracking import select_schedule

    kw = dict(plant=toy, avm=toy_tables["avm"], gains=toy_tables["gains"],
              equilibria=toy_tables["equilibria"])
    task = CircleTask(plane="q1q3", radius_fraction=0.1, period=1.0, hold=0.1)
    gs = controller_preset("gain_scheduled")
    pa = controller_preset("passive")
    sel = select_schedule(controllers={"gain_scheduled": gs, "passive": pa}, task=task,
                          gains_scale=[0.25, 1.0], kd_scale=[1.0, 4.0],
                          weights=[(1, 0, 0), (0.99, 0, 0.01)], trial_laps=0.5,
                          rng=np.random.default_rng(0), **kw)
    tab = sel["table"]
    assert len(tab) == 2 * 2 * 2 * 2 and set(tab["controller"]) == {"gain_scheduled", "passive"}
    for label in ("gain_scheduled", "passive"):
        rows = tab[tab["controller"] == label]
        win = rows.loc[rows["avg_error_cm"].idxmin()]  # tolerance 0: the most accurate wins
        ch = sel["choices"][label]
        assert set(ch) == {"gains_scale", "kd_scale", "alpha", "beta", "gamma"}
        assert (ch["gains_scale"], ch["kd_scale"], ch["gamma"]) == \
            (win["gains_scale"], win["kd_scale"], win["gamma"])
        assert rows["selected"].sum() == 1
    # track applies the choice made for *its* controller (matched on the other parameters)
    for label, ctrl in (("gain_scheduled", gs), ("passive", pa)):
        out = track(controller=ctrl, task=task, selected_schedule=sel, mcap=False,
                    figures=False, rng=np.random.default_rng(0), **kw)
        for k, v in sel["choices"][label].items():
            assert out["params"][k] == v, (label, k)
    # a fixed-gain controller ignores the schedule, and keeps its own (1, 0, 0) weights
    out = track(controller=controller_preset("variable_avm"), task=task,
                selected_schedule=sel, mcap=False, figures=False, **kw)
    assert out["params"]["gains_scale"] == 1.0 and out["params"]["alpha"] == 1.0
    with pytest.raises(ValueError, match="gains='scheduled'"):
        select_schedule(controller=controller_preset("smoothed"), task=task,
                        gains_scale=[1.0], kd_scale=[1.0], **kw)


def test_selection_tolerance_prefers_the_smoothest_near_the_best(toy, toy_tables):
    import pytest

    from motorlab.controllers.selection import select_parameters, smoothing_candidates

    tables = dict(avm_table=toy_tables["avm"], gains_table=toy_tables["gains"],
                  equilibria=toy_tables["equilibria"])
    traj = CircleTask(plane="q1q3", radius_fraction=0.1, period=1.0, hold=0.1,
                      laps=0.5).trajectory(toy_tables["equilibria"])
    cands = smoothing_candidates([(1, 0, 0), (0.99, 0, 0.01), (0.9, 0, 0.1), (0.5, 0, 0.5)])
    ctrl = controller_preset("smoothed", kp=60.0, kd=100.0)
    common = dict(plant=toy, controller=ctrl, trajectory=traj, candidates=cands, tables=tables,
                  equilibria=toy_tables["equilibria"])
    b0, df = select_parameters(**common)
    err, sm = df["avg_error_cm"].to_numpy(), df["smoothness"].to_numpy()
    assert b0 == cands[int(np.argmin(err))]
    for tol in (0.05, 0.5, 10.0):
        b, d2 = select_parameters(**common, tolerance=tol)
        near = np.flatnonzero(err <= err.min() * (1 + tol))
        assert b == cands[int(near[np.argmin(sm[near])])]
        assert d2["selected"].sum() == 1 and d2["rank"].tolist() == df["rank"].tolist()
    with pytest.raises(ValueError, match="tolerance"):
        select_parameters(**common, tolerance=-1.0)


def test_tracking_table_gives_a_flat_metrics_record_for_sweeps():
    from motorlab.stages.report import tracking_table

    res = [{"metrics": {"avg_error_cm": 0.1, "max_error_cm": 0.3, "smoothness": 0.05,
                        "mean_activation": 0.4, "real_time_factor": 30.0, "diverged": False}},
           {"metrics": {"avg_error_cm": 0.02, "max_error_cm": 0.07, "smoothness": 0.2,
                        "mean_activation": 0.5, "real_time_factor": 28.0, "diverged": False}}]
    out = tracking_table(results=res, labels=[{"controller": "baseline"},
                                              {"controller": "passive"}])
    assert out["metrics"] == {"baseline_avg_error_cm": 0.1, "baseline_max_error_cm": 0.3,
                              "baseline_smoothness": 0.05, "passive_avg_error_cm": 0.02,
                              "passive_max_error_cm": 0.07, "passive_smoothness": 0.2}
    assert list(out["table"]["controller"]) == ["baseline", "passive"]
