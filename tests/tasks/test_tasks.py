import numpy as np
import pytest

from motorlab.tasks import CircleTask, WaypointTask, workspace_summary


def test_circle_geometry_and_velocity():
    t = CircleTask(plane="q1q3", centre=[0.1, 0.2, 0.3], radius=0.02, period=2.0, laps=1.0,
                   phase=0.5, hold=0.3).trajectory()
    sc = t.scored
    assert (~sc).sum() == 100 and t.dt == 0.003
    q = t.q[sc]
    np.testing.assert_allclose(np.linalg.norm(q[:, [0, 2]] - [0.1, 0.3], axis=1), 0.02)
    np.testing.assert_allclose(q[:, 1], 0.2)
    np.testing.assert_allclose(q[0], [0.1 + 0.02 * np.cos(0.5), 0.2, 0.3 + 0.02 * np.sin(0.5)])
    np.testing.assert_allclose(np.gradient(q, t.dt, axis=0)[1:-1], t.qd[sc][1:-1], atol=1e-5)
    np.testing.assert_array_equal(t.q[:100], np.tile(q[0], (100, 1)))
    np.testing.assert_array_equal(t.qd[:100], 0)


def test_circle_placed_in_workspace():
    rng = np.random.default_rng(0)
    q = rng.uniform([0, 0, 0], [0.04, 0.02, 0.06], size=(5000, 3))
    eq = {"q": q, "u": np.zeros((5000, 2)), "converged": np.ones(5000, bool)}
    task = CircleTask(plane="q1q2", radius_fraction=0.25, placement="median")
    c, r, axes = task.geometry(eq)
    np.testing.assert_allclose(c, [0.02, 0.01, 0.03], atol=1e-3)
    assert r == pytest.approx(0.25 * 0.9 * 0.02, rel=0.05) and axes == (0, 1)
    with pytest.raises(ValueError, match="equilibrium"):
        task.trajectory(None)
    assert workspace_summary(eq)["extent"].shape == (3,)


def test_reachable_placement_keeps_the_circle_in_the_workspace():
    # A crescent-shaped workspace: its median lies near the inner edge, so a circle centred
    # there leaves the sampled set; the reachable placement moves it inside.
    rng = np.random.default_rng(1)
    th = rng.uniform(0.0, np.pi, 20000)
    rad = rng.uniform(0.03, 0.05, 20000)
    q = np.column_stack([rad * np.cos(th), rad * np.sin(th), rng.uniform(0, 1e-3, 20000)])
    eq = {"q": q, "u": np.zeros((len(q), 2)), "converged": np.ones(len(q), bool)}
    from scipy.spatial import cKDTree

    tree = cKDTree(q)
    worst = {}
    for placement in ("median", "reachable"):
        task = CircleTask(plane="q1q2", radius=0.008, placement=placement)
        tr = task.trajectory(eq)
        worst[placement] = tree.query(tr.q)[0].max()
    assert worst["median"] > 0.004          # part of the median-centred circle is outside
    assert worst["reachable"] < 0.0015      # the reachable one stays within sample spacing
    c, _, _ = CircleTask(plane="q1q2", radius=0.008).geometry(eq)
    assert 0.03 + 0.008 - 0.002 <= np.hypot(c[0], c[1]) <= 0.05 - 0.008 + 0.002
    # deterministic
    c2, _, _ = CircleTask(plane="q1q2", radius=0.008).geometry(eq)
    np.testing.assert_array_equal(c, c2)


def test_circle_bad_params():
    with pytest.raises(ValueError, match="plane"):
        CircleTask(plane="xy").check_params()
    with pytest.raises(ValueError, match="radius"):
        CircleTask(radius=-1.0).check_params()
    with pytest.raises(ValueError, match="placement.*reachable"):
        CircleTask(placement="centre").check_params()


def test_waypoints_csv(tmp_path):
    text = "t,x,y,z\n0,0,0,0\n1,0.01,0,0\n2,0.01,0.01,0\n3,0,0.01,0.005\n"
    for src in (text, str(tmp_path / "w.csv")):
        (tmp_path / "w.csv").write_text(text)
        tr = WaypointTask(csv=src, offset=[0.1, 0.0, 0.0], hold=0.0).trajectory()
        assert tr.q.shape == (1001, 3)
        np.testing.assert_allclose(tr.q[0], [0.1, 0, 0], atol=1e-12)
        np.testing.assert_allclose(tr.q[-1], [0.1, 0.01, 0.005], atol=1e-12)
        np.testing.assert_allclose(tr.q[333], [0.11, 0.0, 0.0], atol=1e-4)
        assert tr.q[:, 0].max() <= 0.11 + 1e-12  # PCHIP: no overshoot
