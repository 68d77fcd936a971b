"""Issue 12, item 1: ``controller`` is a real group; the presets are defined once, in YAML."""
from __future__ import annotations

import re

import pytest

import motorlab.controllers.hierarchical as hierarchical
from motorlab.pipeline.config.presets import component_config, options

IDENTIFICATION = ("train_design", "train_data", "avm", "gains", "select_gains",
                  "select_smoothing", "select_schedule")


def test_controller_override_changes_the_track_3d_key(keyed):
    _, _, default = keyed("experiment=track_3d")
    _, _, passive = keyed("experiment=track_3d", "controller=passive")
    _, _, kp99 = keyed("experiment=track_3d", "controller=passive", "controller.kp=99")
    assert default == passive                       # passive is track_3d's default controller
    assert kp99["track"] != default["track"] and kp99["report"] != default["report"]
    assert {n: kp99[n] for n in IDENTIFICATION} == {n: default[n] for n in IDENTIFICATION}


@pytest.mark.parametrize("exp,table", [("track_2d", "table_5_1"), ("track_3d", "table_5_2")])
def test_one_controller_shares_identification_with_the_table(keyed, exp, table):
    """A sweep over controllers shares AVM, gains, equilibria and the selections, with each
    other and with the five-controller table."""
    _, _, tab = keyed(f"experiment={table}")
    keys = [keyed(f"experiment={exp}", f"controller={c}")[2]
            for c in ("baseline", "variable_avm", "passive")]
    for k in keys:
        assert {n: k[n] for n in IDENTIFICATION} == {n: tab[n] for n in IDENTIFICATION}
    assert len({k["track"] for k in keys}) == 3


def test_table_5_1_rejects_the_controller_group(rejected):
    """Was: ``experiment=table_5_1 controller=passive controller.kp=99`` accepted, same digest."""
    for ov in (["controller=passive"], ["controller=passive", "controller.kp=99"],
               ["+controller.kp=99"]):
        msg = rejected("experiment=table_5_1", *ov)
        assert msg.startswith("controller"), msg
        assert "track_2d" in msg and "track_3d" in msg and "table_5_1" in msg


def test_group_not_read_by_the_pipeline_is_rejected(rejected, keyed):
    msg = rejected("experiment=table_4_1", "controller=passive")
    assert re.match(r"controller: .*'reaching_sweep'.*track_2d, track_3d", msg), msg
    msg = rejected("experiment=table_4_1", "task=circle_2d")
    assert msg.startswith("task:") and "table_5_1" in msg, msg
    msg = rejected("experiment=table_4_1", "scale.face_n_train=5")
    assert msg.startswith("scale.face_n_train:") and "table_3_1" in msg, msg
    msg = rejected("experiment=table_5_1", "+params.no_such_key=1")
    assert msg.startswith("params.no_such_key:") and "no experiment reads it" in msg, msg
    # what the pipeline reads passes
    keyed("experiment=table_5_1", "params.avm_probe_steps=2", "params.select.kp=[30,60]")
    keyed("experiment=table_4_1", "scale.n_train=300", "learner=lsh")


def test_presets_are_yaml_inheritance_only():
    assert not hasattr(hierarchical, "PRESETS") and not hasattr(hierarchical.HierarchicalController, "preset")
    assert options("controller") == ["baseline", "gain_scheduled", "passive", "smoothed", "variable_avm"]
    from motorlab.pipeline.core.paths import conf_dir

    base = component_config("controller", "baseline")
    chain = {"variable_avm": ("baseline", {"avm": "variable"}),
             "smoothed": ("variable_avm", {"alpha": 0.984, "beta": 0.014, "gamma": 0.002}),
             "gain_scheduled": ("smoothed", {"gains": "scheduled"}),
             "passive": ("gain_scheduled", {"passive": True})}
    for name, (parent, own) in chain.items():
        text = (conf_dir() / "controller" / f"{name}.yaml").read_text()
        assert f"- {parent}" in text and "_target_" not in text  # extends, does not copy
        assert component_config("controller", name) == {**component_config("controller", parent), **own}
    assert base["avm"] == "fixed" and base["kp"] == 1.9 and base["kd"] == 7.6


@pytest.mark.parametrize("table", ["table_5_1", "table_5_2"])
def test_tables_keep_five_controllers_from_the_group_files(keyed, table):
    plain, engine, keys = keyed(f"experiment={table}")
    tracks = sorted(n for n in keys if n.startswith("track["))
    assert tracks == sorted(f"track[controller={c}]" for c in
                            ("baseline", "variable_avm", "smoothed", "gain_scheduled", "passive"))
    for c in ("baseline", "variable_avm", "smoothed", "gain_scheduled", "passive"):
        # inside a chapter-5 experiment the ch5 option group (conf/ch5/) sets these; the rest is the file's
        ch5 = {"kd_eff_max", "regulariser", "qp_units", "model", "beta", "gamma", "alpha"}
        got = {k: v for k, v in plain["params"]["controllers"][c].items() if k not in ch5}
        assert got == {k: v for k, v in component_config("controller", c).items() if k not in ch5}
