"""The ``gains_plant`` group: Algorithm 3 (§5.4) on the task's plant (default) or on the free
finger (``gains_plant=free``, the thesis's way for its 2-D table)."""
from __future__ import annotations

import numpy as np
import pytest

from motorlab.plants.finger import Finger

EXP = "experiment=table_5_1"


def _compose(overrides):
    from motorlab.pipeline.cli.app import compose, to_plain

    return to_plain(compose(overrides))


def _build(overrides, tmp_path, monkeypatch):
    from motorlab.pipeline.cli.app import build

    monkeypatch.setenv("MOTORLAB_STORE", str(tmp_path))
    cfg = _compose(overrides)
    return cfg, build(cfg, overrides)


def test_default_is_the_task_plant_and_changes_nothing(tmp_path, monkeypatch):
    assert _compose([EXP, "gains_plant=task"]) == _compose([EXP])
    cfg, (g, e, t) = _build([EXP], tmp_path, monkeypatch)
    gains = cfg["pipeline"]["stages"]["gains"]
    assert gains["with"]["plant"] == cfg["plant"] and cfg["plant"]["variant"] == "tablet"
    assert gains["inputs"]["avm"] == "avm"
    assert "avm_free" not in cfg["pipeline"]["stages"] and "free_finger" not in cfg["params"]
    assert "avm_free" not in g.needed(t)


@pytest.mark.parametrize("muscles", ["mujoco", "thesis"])
def test_free_identifies_the_gains_off_the_tablet_following_muscles(muscles, tmp_path,
                                                                     monkeypatch):
    ov = [EXP, f"muscles={muscles}"]
    base, (g0, e0, t0) = _build(ov, tmp_path / "a", monkeypatch)
    cfg, (g1, e1, t1) = _build(ov + ["gains_plant=free"], tmp_path / "b", monkeypatch)
    st = cfg["pipeline"]["stages"]
    free = st["gains"]["with"]["plant"]
    assert st["gains"]["inputs"]["avm"] == "avm_free"
    assert st["avm_free"]["with"]["plant"] == free
    tablet = cfg["plant"]
    assert tablet["variant"] == "tablet" and free["variant"] == "free"
    assert free["muscle_model"] == tablet.get("muscle_model", "mujoco") == muscles
    # the free finger copies every other setting of the task's plant
    same = set(tablet) - {"variant", "muscle_model", "_files_"}
    assert same and all(free[k] == tablet[k] for k in same), same
    # the controllers, their AVM, equilibria and trial task stay on the tablet
    for n in ("select_gains", "select_schedule", "track"):
        assert st[n]["with"]["plant"] == tablet
    assert "avm_free" in g1.needed(t1)
    for n in ("train_data", "avm", "design_range"):
        assert e0.key(n) == e1.key(n), n
    for n in ("gains", "select_schedule", "track[controller=passive]", "report"):
        assert e0.key(n) != e1.key(n), n
    p = Finger(**{k: v for k, v in free.items() if k not in ("_target_", "_files_")})
    assert p.variant == "free" and p.muscle_model == muscles


def test_unknown_option_is_refused_naming_the_options(tmp_path, monkeypatch, capsys):
    from motorlab.pipeline.cli.main import main

    monkeypatch.setenv("MOTORLAB_STORE", str(tmp_path / "store"))
    monkeypatch.chdir(tmp_path)
    assert main(["plan", EXP, "gains_plant=tablet"]) == 2
    err = capsys.readouterr().err
    assert "gains_plant" in err and "free" in err and "task" in err, err


def test_free_finger_gains_locations_leave_the_tablet_plane():
    """A real identification: the gains table of the free finger has locations off the tablet's
    height, the tablet's has none (its fingertip height is held)."""
    from motorlab.stages.identify import gains_table

    z = {}
    for variant in ("free", "tablet"):
        out = gains_table(plant=Finger(variant=variant), n_lhs=3, n_extra=0, durations_ms=[50, 100],
                          rng=np.random.default_rng(0))
        assert len(out["q"]) and np.all(np.isfinite(out["kp"]))
        z[variant] = np.ptp(out["q"][:, 2])
    assert z["tablet"] < 1e-4 < z["free"], z
