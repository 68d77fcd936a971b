"""FacePlant: mesh, derivatives, equilibria, determinism, the Plant protocol, metrics."""
from __future__ import annotations

import numpy as np
import pytest

from motorlab.plants.base import ConvergenceError, Plant
from motorlab.plants.face import MUSCLES, FacePlant, build_face_mesh
from motorlab.plants.face.metrics import activation_error, moving_mask, point_range, pose_errors, pose_value


@pytest.fixture(scope="module")
def plant() -> FacePlant:
    return FacePlant()


def _region_nodes(plant: FacePlant, k: int) -> np.ndarray:
    return np.unique(plant.mesh.tris[plant.mesh.tri_muscle == k])


def test_mesh_shape_and_symmetry():
    m = build_face_mesh()
    assert m.nodes.shape == (163, 2)
    p = m.nodes[m.tris]
    area2 = (p[:, 1, 0] - p[:, 0, 0]) * (p[:, 2, 1] - p[:, 0, 1]) - (
        p[:, 2, 0] - p[:, 0, 0]) * (p[:, 1, 1] - p[:, 0, 1])
    assert np.all(area2 > 0)
    mirrored = m.nodes * [-1, 1]
    d = np.linalg.norm(m.nodes[:, None] - mirrored[None], axis=2).min(axis=1)
    assert d.max() < 1e-12
    assert 0 < m.fixed.sum() < 163
    assert set(np.unique(m.tri_muscle)) == set(range(-1, 7))
    # the mesh is rebuilt identically
    m2 = build_face_mesh()
    assert np.array_equal(m.nodes, m2.nodes) and np.array_equal(m.tris, m2.tris)


def test_gradient_and_hessian_match_finite_differences(plant):
    rng = np.random.default_rng(0)
    u = np.array([0.9, 0.2, 0.7, 1.0, 0.4, 0.8, 0.3])
    # a deformed state with taut and slack fibres: an equilibrium of another activation + noise
    z = plant.pose(u[::-1]).ravel()[plant.free_dofs] + 2e-4 * rng.standard_normal(len(plant.free_dofs))
    g = plant.gradient(z, u)
    H = plant.hessian(z, u)
    assert H.shape == (len(z), len(z))
    assert abs(H - H.T).max() < 1e-10
    h = 1e-6
    for _ in range(5):
        v = rng.standard_normal(len(z))
        v /= np.linalg.norm(v)
        fd = (plant.energy(z + h * v, u) - plant.energy(z - h * v, u)) / (2 * h)
        assert fd == pytest.approx(g @ v, rel=1e-6, abs=1e-9)
        fdg = (plant.gradient(z + h * v, u) - plant.gradient(z - h * v, u)) / (2 * h)
        np.testing.assert_allclose(H @ v, fdg, rtol=1e-5, atol=1e-6 * np.abs(fdg).max())


def test_zero_activation_gives_rest_pose(plant):
    np.testing.assert_allclose(plant.pose(np.zeros(7)), plant.rest_pose, rtol=0, atol=1e-13)


def test_each_muscle_moves_its_own_region_most(plant):
    """Full activation of muscle k: the most-displaced node belongs to k's sheet, and k's sheet
    moves more (max displacement) than it moves any other sheet's exclusive nodes."""
    for k, name in enumerate(MUSCLES):
        u = np.zeros(7)
        u[k] = 1.0
        d = np.linalg.norm(plant.pose(u) - plant.rest_pose, axis=1)
        own = _region_nodes(plant, k)
        assert d.argmax() in own, name
        assert d.max() > 0.03, name
        for j in range(7):
            if j != k:
                others = np.setdiff1d(_region_nodes(plant, j), own)
                assert d[own].max() > d[others].max(), (name, MUSCLES[j])


def test_left_right_mirror(plant):
    mirror = np.array([[-1.0, 1.0]])
    nodes = plant.rest_pose
    idx = np.linalg.norm(nodes[:, None] - (nodes * mirror)[None], axis=2).argmin(axis=1)
    for a, b in ((0, 1), (3, 4), (5, 6)):
        ua, ub = np.zeros(7), np.zeros(7)
        ua[a], ub[b] = 0.8, 0.8
        np.testing.assert_allclose(plant.pose(ua)[idx] * mirror, plant.pose(ub), atol=1e-9)


def test_fixed_nodes_do_not_move(plant):
    P = plant.pose(np.full(7, 0.7))
    np.testing.assert_array_equal(P[plant.mesh.fixed], plant.rest_pose[plant.mesh.fixed])


def test_equilibrium_has_zero_gradient(plant):
    u = np.array([0.1, 0.5, 0.9, 0.3, 0.6, 0.2, 1.0])
    z = plant.pose(u).ravel()[plant.free_dofs]
    assert np.abs(plant.gradient(z, u)).max() < 1e-9


def test_newton_failure_raises_typed_error():
    p = FacePlant(max_iter=1)
    with pytest.raises(ConvergenceError, match="did not converge"):
        p.pose(np.ones(7))


def test_determinism_independent_of_call_history():
    u = np.array([0.33, 0.71, 0.05, 0.92, 0.48, 0.6, 0.15])
    a = FacePlant().pose(u)
    b_plant = FacePlant()
    rng = np.random.default_rng(5)
    for w in rng.uniform(size=(15, 7)):
        b_plant.pose(w)
    b = b_plant.pose(u)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(b_plant.pose(u), b)


def test_plant_protocol(plant):
    assert isinstance(plant, Plant)
    assert plant.timestep == 0
    assert plant.muscles == MUSCLES
    assert plant.config_names[:4] == ("x0", "y0", "x1", "y1") and len(plant.config_names) == 326
    u = np.array([0.5, 0.5, 0.0, 0.2, 0.2, 0.0, 1.0])
    q, ok, iters = plant.settle(u)
    assert q.shape == (326,) and ok is True and iters >= 1
    np.testing.assert_array_equal(plant.config(), q)
    np.testing.assert_array_equal(q, plant.pose(u).ravel())
    eq = plant.settle_batch(np.stack([u, np.zeros(7)]))
    assert eq.q.shape == (2, 326) and eq.converged.all()
    np.testing.assert_array_equal(eq.q[0], q)
    plant.reset()
    np.testing.assert_array_equal(plant.config(), plant.rest_pose.ravel())
    with pytest.raises(ValueError):
        plant.pose(np.zeros(6))
    lo, hi = plant.activation_bounds()
    assert np.all(lo == 0) and np.all(hi == 1)


def test_metrics_by_hand():
    poses = np.zeros((3, 2, 2))
    poses[1, 0] = [0.3, 0.4]            # point 0 range: ‖(0.3, 0.4)‖ = 0.5
    poses[2, 1] = [0.01, 0.0]           # point 1 range 0.01 → not moving
    r = point_range(poses)
    np.testing.assert_allclose(r, [0.5, 0.01])
    mask = moving_mask(r)
    assert mask.tolist() == [True, False]
    P = np.zeros((2, 2))
    P_hat = np.array([[0.1, 0.0], [5.0, 5.0]])   # the stationary point's error is ignored
    a, m = pose_errors(P_hat, P, r, mask)
    assert a == pytest.approx(0.2) and m == pytest.approx(0.2)
    assert pose_value(P_hat, P, r, mask) == pytest.approx(-0.2)
    assert activation_error(np.array([1.0, 0.0]), np.array([0.0, 2.0])) == pytest.approx(
        np.sqrt(5) / 2)


@pytest.mark.slow
def test_number_of_moving_points_is_thesis_like(plant):
    rng = np.random.default_rng(0)
    r = point_range(plant.pose_batch(rng.uniform(size=(1000, 7))))
    assert 30 <= moving_mask(r).sum() <= 60
