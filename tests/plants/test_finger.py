"""The MuJoCo index finger (plants/finger): compiles, anatomy, tablet, workspace, speed — on both
muscle models (``mujoco`` and ``thesis``; the thesis model's own checks: test_finger_muscles.py)."""
from __future__ import annotations

import time

import mujoco
import numpy as np
import pytest

from motorlab.plants.base import Plant
from motorlab.plants.finger import MUSCLE_MODELS, MUSCLES, VARIANTS, Finger
from motorlab.plants.mjcf import resolve_model_path
from motorlab.stages.common import workspace_figure

# joint-space effect of adding one muscle: +1 = increases the angle, -1 = decreases, 0 = free
# (mcp_abd + = radial, i.e. toward the thumb; flexion + everywhere)
ANATOMY = {"DI": [+1, 0, 0, 0], "PI": [-1, 0, 0, 0], "FDP": [0, +1, +1, +1],
           "FDS": [0, +1, +1, 0], "EDC": [0, -1, -1, -1], "LU": [0, +1, -1, -1]}
JOINTS = ("mcp_abd", "mcp_flex", "pip", "dip")


@pytest.fixture(scope="module", params=sorted(MUSCLE_MODELS))
def muscle_model(request) -> str:
    return request.param


@pytest.fixture(scope="module")
def free(muscle_model) -> Finger:
    return Finger(muscle_model=muscle_model)


@pytest.fixture(scope="module")
def tablet(muscle_model) -> Finger:
    return Finger(variant="tablet", muscle_model=muscle_model)


@pytest.mark.parametrize("muscle_model", sorted(MUSCLE_MODELS))
@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_every_file_compiles_and_steps_without_warnings(variant, muscle_model):
    p = Finger(variant=variant, muscle_model=muscle_model)
    rng = np.random.default_rng(0)
    for u in np.vstack([np.eye(6), np.ones(6), rng.random((3, 6))]):
        p.reset()
        p.step(u, 0.3)  # UnstableSimulation on any warning
    assert sum(w.number for w in p.mj_data.warning) == 0
    # the model alone compiles too
    m = mujoco.MjModel.from_xml_path(str(resolve_model_path("plants/finger/finger.xml")))
    assert (m.nu, m.njnt, m.opt.timestep) == (6, 4, 0.001)


def test_names_and_structure(free):
    assert isinstance(free, Plant)
    m = free.mj_model
    assert free.muscles == MUSCLES
    assert tuple(m.actuator(i).name for i in range(m.nu)) == MUSCLES
    assert free.limited_joints == JOINTS
    assert np.allclose(m.opt.gravity, [0, 0, -9.81])
    assert tuple(m.camera(i).name for i in range(m.ncam)) == ("top", "left")
    if free.muscle_model == "mujoco":
        assert all(int(m.actuator_dyntype[i]) == int(mujoco.mjtDyn.mjDYN_MUSCLE) for i in range(6))
        # explicit forces (PLANTS.md: never the scale-derived default)
        assert np.all(m.actuator_gainprm[:, 2] > 0)
    else:
        assert all(int(m.actuator_dyntype[i]) == int(mujoco.mjtDyn.mjDYN_NONE) for i in range(6))
        assert m.na == 0


def test_each_muscle_moves_the_finger_the_anatomical_way(free):
    rng = np.random.default_rng(5)
    base = rng.random((12, 6)) * 0.6
    _, s0 = free.settle_states(base)
    q0 = free.joint_positions(s0)[:, :4]
    for i, name in enumerate(MUSCLES):
        U = base.copy()
        U[:, i] = np.minimum(1.0, U[:, i] + 0.4)
        _, s = free.settle_states(U)
        dq = np.rad2deg(free.joint_positions(s)[:, :4] - q0)
        sign = np.array(ANATOMY[name])
        assert np.all((dq * sign)[:, sign != 0] > -0.2), (name, dq.round(1))
        assert np.all(np.abs(dq[:, sign != 0]).mean(axis=0) > 1.0), (name, dq.round(1))


def test_single_muscles_move_the_fingertip(free):
    home = free.config()
    tip = {n: free.settle(np.eye(6)[i])[0] - home for i, n in enumerate(MUSCLES)}
    assert tip["EDC"][2] > 0.02                                # extension lifts the tip
    assert tip["FDP"][0] < -0.03 and tip["FDS"][2] < -0.02     # flexion curls it in and down
    assert tip["DI"][1] > 0.005 and tip["PI"][1] < -0.005      # opposite sides
    assert tip["LU"][1] > 0


def test_uniform_activations_spread_over_a_workspace(free):
    U = np.random.default_rng(1).random((300, 6))
    eq, states = free.settle_states(U)
    at_limit = free.limit_mask(states)
    spread = np.percentile(eq.q, 95, axis=0) - np.percentile(eq.q, 5, axis=0)
    assert eq.converged.mean() > 0.98
    assert at_limit.mean() < 0.2
    assert (spread > 0.03).sum() >= 2, spread   # several cm in at least two axes (m)
    assert np.percentile(eq.steps, 90) * free.timestep < 2.0


def test_tablet_holds_the_fingertip_on_the_plane(tablet):
    z0 = tablet.config()[2]
    zs = []
    rng = np.random.default_rng(2)
    for u in np.vstack([np.eye(6), rng.random((4, 6))]):
        tablet.reset()
        for _ in range(100):
            tablet.step(u, 0.003)
            zs.append(tablet.config()[2])
    assert np.max(np.abs(np.array(zs) - z0)) < 1e-3
    eq = tablet.settle_batch(rng.random((40, 6)))
    assert np.max(np.abs(eq.q[:, 2] - z0)) < 1e-3
    assert np.ptp(eq.q[:, 0]) > 0.02 and np.ptp(eq.q[:, 1]) > 0.01  # it still moves in-plane


@pytest.mark.parametrize("muscle_model", sorted(MUSCLE_MODELS))
def test_settling_is_deterministic_across_variants_and_threads(muscle_model):
    U = np.random.default_rng(7).random((10, 6))
    for v in VARIANTS:
        a = Finger(variant=v, muscle_model=muscle_model, n_threads=1).settle_batch(U)
        b = Finger(variant=v, muscle_model=muscle_model, n_threads=2).settle_batch(U)
        assert np.array_equal(a.q, b.q) and np.array_equal(a.steps, b.steps)


def test_params_and_extra_activations(free, muscle_model):
    assert free.get_params()["variant"] == "free"
    assert free.get_params()["muscle_model"] == muscle_model
    assert "model" not in free.get_params()
    A = free.extra_activation_matrix()
    assert A.shape == (2, 6)
    assert A[0, MUSCLES.index("EDC")] == 1 and A[1, MUSCLES.index("LU")] == 1
    with pytest.raises(ValueError, match=r"variant='plane' is not one of \['free', 'tablet'\]"):
        Finger(variant="plane").check_params()
    with pytest.raises(ValueError, match=r"muscle_model='hill' is not one of \['mujoco', 'thesis'\]"):
        Finger(muscle_model="hill").check_params()


def test_model_files(free, tablet, muscle_model):
    body = ["finger_body.xml", f"muscles_{muscle_model}.xml"]
    if muscle_model == "mujoco":
        assert [f.name for f in free.model_files()] == sorted(body + ["finger.xml", "scene.xml",
                                                                      "scene_parts.xml"])
        assert [f.name for f in tablet.model_files()] == sorted(
            body + ["finger.xml", "scene.xml", "scene_parts.xml", "tablet.xml", "tablet_parts.xml"])
    else:
        assert [f.name for f in free.model_files()] == sorted(body + ["scene_parts.xml",
                                                                      "scene_thesis.xml"])
        assert [f.name for f in tablet.model_files()] == sorted(
            body + ["scene_parts.xml", "scene_thesis.xml", "tablet_parts.xml", "tablet_thesis.xml"])


def test_workspace_figure_is_png():
    q = np.random.default_rng(0).random((50, 3)) * 0.05
    png = workspace_figure(q, at_limit=q[:, 0] > 0.04)
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    assert workspace_figure(q)[:4] == b"\x89PNG"


@pytest.mark.slow
@pytest.mark.timing
def test_throughput_2000_samples():
    """2,000 uniform samples: 2 threads vs a single-thread Python loop of settle()."""
    U = np.random.default_rng(0).random((2000, 6))
    p2 = Finger(n_threads=2)
    t = time.perf_counter()
    eq = p2.settle_batch(U)
    t2 = time.perf_counter() - t
    p1 = Finger(n_threads=1)
    t = time.perf_counter()
    loop = [p1.settle(u) for u in U[:500]]
    t1 = (time.perf_counter() - t) * 4
    assert np.array_equal(np.array([r[0] for r in loop]), eq.q[:500])
    print(f"batch(2 threads) {t2:.1f}s, loop(1 thread, extrapolated) {t1:.1f}s, "
          f"speed-up {t1 / t2:.2f}, 39k est. {t2 * 19.5:.0f}s")
    assert t1 / t2 > 1.3
