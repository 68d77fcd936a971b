"""Issue 12, item 4: waypoint tasks in track_2d/track_3d and tables 5.x; a bad CSV is refused at
plan time with the file, the line and the reason."""
from __future__ import annotations

import numpy as np
import pytest

from motorlab.tasks import WaypointTask

GOOD = "t,x,y,z\n0,0.01,0.0,0.0\n0.5,0.012,0.002,0.001\n1.0,0.01,0.004,0.0\n"


@pytest.fixture()
def good(tmp_path):
    f = tmp_path / "good.csv"
    f.write_text(GOOD)
    return f


@pytest.mark.parametrize("exp", ["track_2d", "track_3d", "table_5_1", "table_5_2"])
def test_waypoints_plan_in_tracking_experiments(keyed, good, exp):
    """Was: ``InterpolationKeyError 'task.plane'``."""
    plain, engine, keys = keyed(f"experiment={exp}", "task=waypoints", f"task.csv={good}")
    assert plain["task"]["plane"] == ("q1q2" if exp in ("track_2d", "table_5_1") else "q1q3")
    assert plain["task"]["project"] is (exp in ("track_2d", "table_5_1"))
    assert "track" in keys or any(k.startswith("track[") for k in keys)


@pytest.mark.parametrize("text,line,why", [
    ("", None, "the file is empty"),
    ("t,x,y,z\n", None, "0 waypoint row(s)"),
    ("t,x,y,z\n0,0,0,0\n", None, "1 waypoint row(s)"),
    ("t,x,y,z\n0,0,0,0\n1,0.01,nan,0\n", 3, "'nan' is not a finite number"),
    ("t,x,y,z\n0,0,0,0\n1,abc,0,0\n", 3, "'abc' is not a number"),
    ("t,x,y,z\n0,0,0,0\n1,0,0,0\n1,0.01,0,0\n", 4, "strictly increasing"),
    ("t,x,y,z\n0,0,0,0\n0.5,0,0\n", 3, "3 values"),
    ("a,b\n0,0\n1,1\n", 1, "must name the columns t"),
])
def test_bad_csv_rejected_at_plan_time(rejected, tmp_path, text, line, why):
    """Was: passes ``plan``, fails later with an IndexError."""
    f = tmp_path / "bad.csv"
    f.write_text(text)
    msg = rejected("experiment=track_3d", "task=waypoints", f"task.csv={f}")
    assert msg.startswith(f"task.csv: {f}"), msg
    assert why in msg, msg
    if line is not None:
        assert f"line {line}:" in msg, msg


def test_csv_columns_time_alias_and_projection():
    eq = {"q": np.array([[0.0, 0.0, 0.05], [0.02, 0.02, 0.05], [0.01, 0.01, 0.05]]),
          "converged": np.ones(3, bool)}
    text = "time,y,x,z,extra\n0,0.0,0.01,0.9,1\n1,0.004,0.01,0.8,2\n"
    tr = WaypointTask(csv=text, plane="q1q2", project=True, hold=0.0, dt=0.001).trajectory(eq)
    np.testing.assert_allclose(tr.q[:, 2], 0.05)                 # on the tablet plane
    np.testing.assert_allclose(tr.q[-1, :2], [0.01, 0.004], atol=1e-12)
    free = WaypointTask(csv=text, plane="q1q3", hold=0.0, dt=0.001).trajectory(eq)
    np.testing.assert_allclose(free.q[-1], [0.01, 0.004, 0.8], atol=1e-12)
    two = WaypointTask(csv="t,x,y\n0,0.01,0\n1,0.02,0.01\n", hold=0.0, dt=0.001).trajectory(eq)
    np.testing.assert_allclose(two.q[:, 2], 0.05)                # missing z: workspace centre


def test_csv_edited_after_a_valid_plan_is_checked_again(tmp_path):
    """The validation stamps skip re-checking an unchanged config; a file it names is re-read."""
    from tests.helpers import env_for, motorlab

    f = tmp_path / "w.csv"
    f.write_text(GOOD)
    env, cwd = env_for(tmp_path / "store"), tmp_path
    motorlab("plan", "experiment=track_3d", "task=waypoints", f"task.csv={f}", env=env, cwd=cwd)
    f.write_text("t,x,y,z\n0,0,0,0\n")
    p = motorlab("plan", "experiment=track_3d", "task=waypoints", f"task.csv={f}", env=env, cwd=cwd,
                 check=False)
    assert p.returncode != 0 and "1 waypoint row(s)" in p.stderr, p.stderr
