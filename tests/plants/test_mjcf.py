"""The generic MuJoCo plant on the finger and on two test models (tests/models/)."""
from __future__ import annotations

import pickle
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest

from motorlab.plants.base import Equilibria, Plant, UnstableSimulation
from motorlab.plants.mjcf import MjcfPlant, model_files, resolve_model_path

MODELS = {
    "finger": dict(model="plants/finger/scene.xml", site="fingertip", keyframe="home"),
    "arm2": dict(model="tests/models/arm2_muscles.xml", site="hand", keyframe="mid",
                 speed_tol=2e-3),
    "chain3": dict(model="tests/models/chain3_general.xml", site="tip"),
}


@pytest.fixture(scope="module", params=sorted(MODELS))
def plant(request) -> MjcfPlant:
    return MjcfPlant(**MODELS[request.param])


def _uniform(p: MjcfPlant, n: int, seed: int = 0) -> np.ndarray:
    lo, hi = p.activation_bounds()
    return lo + (hi - lo) * np.random.default_rng(seed).random((n, len(lo)))


def test_protocol(plant):
    assert isinstance(plant, Plant)
    lo, hi = plant.activation_bounds()
    assert lo.shape == hi.shape == (len(plant.muscles),) and np.all(lo < hi)
    assert plant.config().shape == (3,) and plant.config_velocity().shape == (3,)
    assert plant.config_names == ("x", "y", "z")
    assert plant.timestep == pytest.approx(plant.mj_model.opt.timestep)
    assert all(f.is_file() for f in plant.model_files())


def test_steps_without_warnings(plant):
    plant.reset()
    for u in _uniform(plant, 4, seed=1):
        plant.step(u, 0.25)  # raises UnstableSimulation on any MuJoCo warning
        assert np.all(np.isfinite(plant.config()))
    assert sum(w.number for w in plant.mj_data.warning) == 0
    plant.reset()


def test_state_roundtrip_is_exact(plant):
    plant.reset()
    u = _uniform(plant, 1, seed=2)[0]
    plant.step(u, 0.05)
    s = plant.get_state()
    plant.step(u, 0.03)
    q1, v1 = plant.config(), plant.config_velocity()
    plant.step(1 - u if plant.activation_bounds()[0].min() >= 0 else -u, 0.02)  # disturb
    plant.set_state(s)
    plant.step(u, 0.03)
    assert np.array_equal(plant.config(), q1) and np.array_equal(plant.config_velocity(), v1)
    plant.reset()


def test_settle_batch_deterministic(plant):
    params = {**MODELS[next(k for k, v in MODELS.items() if v["model"] == plant.model)]}
    U = _uniform(plant, 12, seed=3)
    a = MjcfPlant(**params, n_threads=1).settle_batch(U)
    b = MjcfPlant(**params, n_threads=2).settle_batch(U)
    c = plant.settle_batch(U[::-1])
    assert isinstance(a, Equilibria)
    for x, y in ((a, b), (a, Equilibria(c.q[::-1], c.converged[::-1], c.steps[::-1]))):
        assert np.array_equal(x.q, y.q) and np.array_equal(x.steps, y.steps)
        assert np.array_equal(x.converged, y.converged)
    for i in (0, 7):
        q, conv, steps = plant.settle(U[i])
        assert np.array_equal(q, a.q[i]) and conv == a.converged[i] and steps == a.steps[i]
    assert a.converged.mean() >= 0.9


def test_settled_state_is_an_equilibrium(plant):
    U = _uniform(plant, 3, seed=4)
    eq, states = plant.settle_states(U)
    for u, q, s, ok in zip(U, eq.q, states, eq.converged):
        plant.set_state(s)
        assert np.array_equal(plant.config(), q)
        if ok:
            assert np.linalg.norm(plant.config_velocity()) < plant.speed_tol
            plant.step(u, 0.2)
            assert np.linalg.norm(plant.config() - q) < 2e-3  # m
    plant.reset()


def test_settle_does_not_touch_current_state(plant):
    plant.reset()
    s = plant.get_state()
    plant.settle(_uniform(plant, 1)[0])
    assert np.array_equal(plant.get_state(), s)


def test_progress_counts_every_row():
    p = MjcfPlant(**MODELS["chain3"])
    seen = []

    @contextmanager
    def progress(total=None, desc=""):
        seen.append(total)

        class Bar:
            def update(self, k=1):
                seen.append(k)
        yield Bar()

    p.settle_batch(_uniform(p, 9), progress=progress)
    assert seen[0] == 9 and sum(seen[1:]) == 9


def test_general_actuators_subset_and_order():
    p = MjcfPlant(**MODELS["chain3"], actuators=["a2", "a1_pos"])
    assert p.muscles == ("a2", "a1_pos")
    lo, hi = p.activation_bounds()
    assert np.array_equal(lo, [-1, 0]) and np.array_equal(hi, [1, 1])
    p.step(np.array([0.5, 0.0]), 0.01)
    assert p.mj_data.ctrl[p.mj_model.actuator("a2").id] == 0.5
    assert p.mj_data.ctrl[p.mj_model.actuator("a1_pos").id] == 0.0
    # a2 drives j2 positively, a1_pos j1 positively (gravity pulls back)
    st = p.settle_states(np.array([[1.0, 0.0], [0.0, 1.0]]))[1]
    qpos = p.joint_positions(st)
    assert qpos[0, 1] > 0.05 and abs(qpos[0, 0]) < abs(qpos[0, 1])
    assert qpos[1, 0] > 0.05


def test_joint_limits_detected():
    p = MjcfPlant(**MODELS["finger"])
    u = np.zeros(6)
    u[p.muscles.index("EDC")] = 1.0  # full extension: MCP at its hyperextension stop
    eq, st = p.settle_states(u[None])
    at = p.joints_at_limits(st)[0]
    assert at[p.limited_joints.index("mcp_flex")]
    assert p.limit_mask(st)[0]
    p.set_state(st[0])
    assert p.at_joint_limits()
    p.reset()
    assert not p.at_joint_limits()


def test_model_files_follow_includes_and_meshes():
    files = MjcfPlant(**MODELS["chain3"]).model_files()
    names = sorted(f.name for f in files)
    assert names == ["chain3_body.xml", "chain3_general.xml", "tetra.obj"]
    assert [f.name for f in model_files(resolve_model_path("plants/finger/tablet.xml"))] == [
        "finger.xml", "finger_body.xml", "muscles_mujoco.xml", "scene.xml", "scene_parts.xml",
        "tablet.xml", "tablet_parts.xml"]  # issue 19: the finger is split into body + muscles


def test_relative_model_path_resolves_against_repo_root(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    p = MjcfPlant(**MODELS["chain3"])
    assert p.model_path_.is_absolute() and p.model_path_.is_file()
    # cwd fallback
    (tmp_path / "m.xml").write_text(Path(resolve_model_path(
        "tests/models/chain3_body.xml")).read_text().replace(
        '<geom type="mesh" mesh="tetra" contype="0" conaffinity="0" mass="0"/>', ""))
    assert resolve_model_path("m.xml") == (tmp_path / "m.xml").resolve()


def test_pickle_and_params_roundtrip():
    p = MjcfPlant(**MODELS["chain3"], n_threads=1, extra_gain_activations=[{"a2": 0.5}])
    q = pickle.loads(pickle.dumps(p))
    assert q.get_params() == p.get_params()
    assert np.array_equal(q.extra_activation_matrix(), [[0, 0, 0.5, 0, 0]])
    U = _uniform(p, 3)
    assert np.array_equal(q.settle_batch(U).q, p.settle_batch(U).q)


# -- bad input: clear errors naming what is wrong and what is allowed -----------------------
def test_unknown_site():
    with pytest.raises(ValueError, match=r"unknown site 'tip'.*fingertip"):
        MjcfPlant(model="plants/finger/finger.xml", site="tip").check_params()


def test_unknown_actuator():
    with pytest.raises(ValueError, match=r"unknown actuator.*'FDX'.*'FDP'"):
        MjcfPlant(model="plants/finger/finger.xml", site="fingertip", actuators=["FDP", "FDX"]).check_params()


def test_unknown_keyframe_and_missing_model():
    with pytest.raises(ValueError, match=r"unknown keyframe 'rest'.*'home'"):
        MjcfPlant(model="plants/finger/finger.xml", site="fingertip", keyframe="rest").check_params()
    with pytest.raises(FileNotFoundError, match="nope.xml"):
        MjcfPlant(model="nope.xml", site="fingertip").check_params()


def test_wrong_activation_length():
    p = MjcfPlant(**MODELS["chain3"])
    with pytest.raises(ValueError, match=r"5 entries \(a1_pos, a1_neg, a2, a3, a12\)"):
        p.step(np.zeros(4), 0.01)
    with pytest.raises(ValueError, match="5 entries"):
        p.settle_batch(np.zeros((3, 6)))
    with pytest.raises(ValueError, match="NaN"):
        p.settle(np.array([0, 0, np.nan, 0, 0]))


def test_bad_parameters():
    with pytest.raises(ValueError, match=r"'n_threads' parameter of MjcfPlant must be an int in the range \[1, 256\]. Got 0"):
        MjcfPlant(**MODELS["chain3"], n_threads=0).check_params()
    with pytest.raises(TypeError, match="'speed_tol' parameter of MjcfPlant must be a float"):
        MjcfPlant(**MODELS["chain3"], speed_tol="fast").check_params()
    with pytest.raises(ValueError, match=r"extra_gain_activations\[0\].*'EDX'"):
        MjcfPlant(model="plants/finger/finger.xml", site="fingertip",
                  extra_gain_activations=[{"EDX": 1.0}]).check_params()


UNSTABLE = """<mujoco><option timestep="0.01"/>
  <worldbody><body><joint name="j" type="slide" axis="1 0 0"/><geom size="0.01" mass="1e-6"/>
  <site name="s"/></body></worldbody>
  <actuator><general name="push" joint="j" ctrlrange="0 1" gainprm="1e30"/></actuator>
</mujoco>"""


def test_divergence_raises_typed_error(tmp_path):
    f = tmp_path / "unstable.xml"
    f.write_text(UNSTABLE)
    p = MjcfPlant(model=str(f), site="s", n_threads=2)
    with pytest.raises(UnstableSimulation, match="unstable"):
        p.step(np.ones(1), 0.5)
    with pytest.raises(UnstableSimulation, match=r"rows \[1\]") as e:
        p.settle_batch(np.array([[0.0], [1.0]]))
    assert e.value.rows == [1]
