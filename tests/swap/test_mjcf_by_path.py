"""Issue 12, item 3: an MJCF plant by path alone (no hand-kept ``_muscles_`` / ``_files_``), every
non-simulating check at plan time. Models: tests/models/ (chain3: 5 general actuators, site
``tip`` — a different actuator count from the finger's 6 and no ``fingertip``)."""
from __future__ import annotations

import shutil

import pytest

from tests.helpers import ROOT, env_for, motorlab

CHAIN = ("plant=mjcf", "plant.model=tests/models/chain3_general.xml", "plant.site=tip")
ARM = ("plant=mjcf", "plant.model=tests/models/arm2_muscles.xml", "plant.site=hand")


def test_design_dimension_is_the_actuator_count(keyed):
    """Was: ``MissingMandatoryValue: _muscles_``."""
    _, engine, _ = keyed("experiment=table_4_1", *CHAIN)
    assert engine.components("train_design")["config"]["dim"] == 5
    _, engine, _ = keyed("experiment=table_4_1", *ARM, "plant.keyframe=mid")
    assert engine.components("train_design")["config"]["dim"] == 6
    _, engine, _ = keyed("experiment=table_5_2", *CHAIN, "plant.actuators=[a2,a1_pos]", "params.dt=0.004", "task.dt=0.004")
    assert engine.components("train_design")["config"]["dim"] == 2
    _, engine, _ = keyed("experiment=table_4_1")
    assert engine.components("train_design")["config"]["dim"] == 6   # the finger


def test_model_files_come_from_the_plant(keyed):
    from motorlab.plants.mjcf import MjcfPlant

    _, engine, _ = keyed("experiment=table_4_1", *CHAIN)
    files = engine.components("train_data")["files"]
    expect = MjcfPlant(model="tests/models/chain3_general.xml", site="tip").model_files()
    assert sorted(files) == sorted(p.relative_to(ROOT).as_posix() for p in expect)
    assert {"tests/models/chain3_general.xml", "tests/models/chain3_body.xml",
            "tests/models/meshes/tetra.obj"} <= set(files)
    _, engine, _ = keyed("experiment=table_5_1")   # the tablet finger: its MJCF files and their includes
    from motorlab.plants.finger import Finger

    tablet = Finger(variant="tablet").model_files()
    assert sorted(engine.components("train_data")["files"]) == sorted(p.relative_to(ROOT).as_posix() for p in tablet)
    assert {"plants/finger/finger_body.xml", "plants/finger/muscles_mujoco.xml",
            "plants/finger/tablet.xml"} <= set(engine.components("train_data")["files"])
    from motorlab.pipeline.core.paths import conf_dir

    for f in (conf_dir() / "plant").glob("*.yaml"):
        assert "_muscles_" not in f.read_text() and "_files_" not in f.read_text()


def test_an_included_file_is_in_the_key(tmp_path, keyed):
    src = ROOT / "tests" / "models"
    shutil.copytree(src, tmp_path / "models")
    model = tmp_path / "models" / "chain3_general.xml"
    ov = ("experiment=table_4_1", "plant=mjcf", f"plant.model={model}", "plant.site=tip")
    before = keyed(*ov)[2]["train_data"]
    body = tmp_path / "models" / "chain3_body.xml"
    body.write_text(body.read_text().replace('pos="0 0 -0.1"', 'pos="0 0 -0.11"', 1))
    assert keyed(*ov)[2]["train_data"] != before


@pytest.mark.parametrize("over,key,why", [
    (("plant.site=fingertip",), "plant.site", "unknown site 'fingertip'"),
    (("plant.actuators=[a1_pos,nope]",), "plant.actuators", "unknown actuator"),
    (("plant.actuators=[a2,a2]",), "plant.actuators", "listed twice"),
    (("plant.keyframe=nokey",), "plant.keyframe", "unknown keyframe"),
])
def test_plan_time_checks_name_the_key(rejected, over, key, why):
    msg = rejected("experiment=table_4_1", *CHAIN, *over)
    assert msg.startswith(key + ":") and why in msg, msg


def test_model_checked_by_content(rejected, tmp_path):
    """Issue 15 item 9: a file that is not MJCF, or a directory, is refused at plan time."""
    for model, why in (("/etc/passwd", "is not an MJCF file"), (str(tmp_path), "is a directory"),
                       (str(tmp_path / "none.xml"), "not found")):
        msg = rejected("experiment=table_4_1", "plant=mjcf", f"plant.model={model}", "plant.site=tip")
        assert msg.startswith("plant.model:") and why in msg, msg
    notmjcf = tmp_path / "robot.xml"
    notmjcf.write_text("<robot name='r'/>")
    msg = rejected("experiment=table_4_1", "plant=mjcf", f"plant.model={notmjcf}", "plant.site=tip")
    assert msg.startswith("plant.model:") and "<robot>" in msg, msg



def test_mjcf_by_content_whatever_the_suffix(keyed, tmp_path):
    odd = tmp_path / "arm.model"
    shutil.copy(ROOT / "tests/models/arm2_muscles.xml", odd)
    _, engine, _ = keyed("experiment=table_4_1", "plant=mjcf", f"plant.model={odd}", "plant.site=hand")
    assert engine.components("train_design")["config"]["dim"] == 6


def test_cli_plan_time_error_writes_nothing(tmp_path):
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    env = env_for(tmp_path / "store")
    p = motorlab("run", "experiment=table_4_1", *CHAIN, "plant.site=fingertip", env=env, cwd=cwd,
                 check=False)
    assert p.returncode != 0
    err = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert len(err) == 1 and err[0].startswith("motorlab: error: plant.site:"), p.stderr
    assert not (cwd / "outputs").exists()


def _tiny(*extra: str) -> tuple[str, ...]:
    return ("scale.n_train=200", "scale.chunk=200", *extra)


def test_chapter_4_runs_on_another_model(tmp_path):
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    env = env_for(tmp_path / "store")
    motorlab("run", "experiment=table_4_4", *CHAIN, *_tiny("scale.n_test=10", "scale.mlp_max_iter=20"),
             env=env, cwd=cwd)
    csv = next(cwd.glob("outputs/*/*/report/table_4_4.csv")).read_text().splitlines()
    assert len(csv) > 1 and "nan" not in ",".join(csv[1:]).lower()


def test_chapter_5_runs_on_another_model(tmp_path):
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    env = env_for(tmp_path / "store")
    motorlab("run", "experiment=track_3d", *CHAIN, "controller=baseline",
             *_tiny("scale.avm_locations=5", "scale.gains_lhs=5", "scale.gains_extra=1",
                    "params.select.kp=[60]", "params.select.kd=[100]",
                    "params.select.weights=[[1.0,0.0,0.0]]", "params.select.gains_scale=[0.25]",
                    "params.select.kd_scale=[4.0]", "params.durations_ms=[100,300]",
                    "params.dt=0.004", "task.dt=0.004"),   # the model steps at 2 ms
             env=env, cwd=cwd)
    import pandas as pd

    df = pd.read_csv(next(cwd.glob("outputs/*/*/report/track_3d.csv")))
    assert list(df["controller"]) == ["baseline"] and not df["diverged"].any()
    assert 0 < df["avg_error_cm"].iloc[0] < 50
