import numpy as np
import pytest

from motorlab.controllers.identify import (
    DURATIONS_MS,
    estimate_gains,
    extra_gain_activations,
    gains_locations,
    identify_avm,
    maximin_lhs,
    settle,
)
from motorlab.plants.toy import ToyPlant

DT = 0.003


def _random_state(rng, plant):
    return np.r_[rng.normal(0, 0.02, plant.dim), rng.normal(0, 0.2, plant.dim)]


def test_algorithm2_recovers_true_avm():
    plant = ToyPlant()
    rng = np.random.default_rng(0)
    truth = plant.true_avm(DT)
    for _ in range(10):
        s = _random_state(rng, plant)
        R = identify_avm(plant, s, DT)
        np.testing.assert_allclose(R, truth, rtol=1e-10, atol=1e-14)
        np.testing.assert_array_equal(plant.get_state(), s)  # state restored


def test_algorithm2_probe_steps_is_the_per_step_average_of_a_held_probe():
    plant = ToyPlant()
    rng = np.random.default_rng(3)
    s = _random_state(rng, plant)
    np.testing.assert_array_equal(identify_avm(plant, s, DT, probe_steps=1),
                                  identify_avm(plant, s, DT))
    for n in (2, 3, 5):
        R = identify_avm(plant, s, DT, probe_steps=n)
        # linear plant: the n-step ZOH input map, per step
        np.testing.assert_allclose(R, plant.true_avm(n * DT) / n, rtol=1e-10, atol=1e-14)
        np.testing.assert_array_equal(plant.get_state(), s)
    # a damped plant's response to a held input is not linear in time, so the per-step average
    # of a longer probe differs from the one-step AVM
    assert not np.allclose(identify_avm(plant, s, DT, probe_steps=5), plant.true_avm(DT))
    for bad in (0, -1, 1.5, True):
        with pytest.raises(ValueError, match="probe_steps"):
            identify_avm(plant, s, DT, probe_steps=bad)


def _closed_form_gains(plant, x, h):
    """NNLS of Algorithm 3 from the exact ZOH map (see estimate_gains docstring)."""
    Ad, Bd = plant._discrete(h)
    d, m = plant.dim, plant.n_muscles
    drift = (Ad - np.eye(2 * d)) @ x
    a = np.concatenate([drift[:d] + Bd[:d, i] for i in range(m)])
    b = np.concatenate([drift[d:] + Bd[d:, i] for i in range(m)])
    y = np.concatenate([Bd[d:, i] for i in range(m)])
    G = np.array([[a @ a, a @ b], [a @ b, b @ b]])
    sol = np.linalg.solve(G, [a @ y, b @ y])
    if np.all(sol >= 0):
        return sol
    c1 = np.array([max(0.0, a @ y / (a @ a)), 0.0])
    c2 = np.array([0.0, max(0.0, b @ y / (b @ b))])
    r = [np.linalg.norm(y - sol_[0] * a - sol_[1] * b) for sol_ in (c1, c2)]
    return (c1, c2)[int(np.argmin(r))]


def test_algorithm3_at_rest_degenerate_tie_break():
    plant = ToyPlant()
    Ad, Bd = plant._discrete(DT)
    d = plant.dim
    c = Bd[0, 0] / Bd[d, 0]  # Δq = c·Δq̇ from rest (isotropic toy)
    np.testing.assert_allclose(Bd[:d], c * Bd[d:], rtol=1e-12, atol=1e-18)
    for R in (plant.true_avm(DT), identify_avm(plant, np.zeros(2 * d), DT)):
        g = estimate_gains(plant, np.zeros(2 * d), R, DT)
        assert g.rel_residual < 1e-10
        assert g.kp == pytest.approx(1 / (2 * c), rel=1e-6)
        assert g.kd_eff == pytest.approx(0.5, rel=1e-6)


def test_algorithm3_matches_closed_form():
    plant = ToyPlant()
    rng = np.random.default_rng(1)
    R = plant.true_avm(DT)
    for _ in range(20):
        x = _random_state(rng, plant)
        g = estimate_gains(plant, x, R, DT)
        kp, kd_eff = _closed_form_gains(plant, x, DT)
        assert g.kp == pytest.approx(kp, rel=1e-6, abs=1e-8)
        assert g.kd_eff == pytest.approx(kd_eff, rel=1e-6, abs=1e-10)
        assert g.kd == pytest.approx(g.kd_eff * 2 / DT)


def test_settle_and_maximin_lhs():
    plant = ToyPlant()
    u = np.full(6, 0.4)
    s, ok, t = settle(plant, u)
    assert ok and t <= plant.max_time
    plant.set_state(s)
    np.testing.assert_allclose(plant.config(), plant.equilibrium(u), atol=1e-5)
    X = maximin_lhs(20, np.zeros(3), np.ones(3), np.random.default_rng(0))
    # Latin: each column has exactly one point in each of the 20 strata.
    for j in range(3):
        assert sorted(np.floor(X[:, j] * 20).astype(int)) == list(range(20))


def test_gains_locations_stop_when_stable():
    plant = ToyPlant()
    U = np.array([[0.5] * 6, [0.1] * 6])
    states, src, tms = gains_locations(plant, U=U, durations_ms=DURATIONS_MS)
    assert len(states) == len(src) == len(tms)
    for j in range(2):
        t = tms[src == j]
        assert t[0] == 50 and np.all(np.diff(t) > 0)
        assert len(t) < len(DURATIONS_MS)  # the toy settles well before 2 s


def test_extra_gain_activations():
    plant = ToyPlant()
    rng = np.random.default_rng(0)
    assert extra_gain_activations(plant, 10, rng).shape == (0, 6)
    plant.extra_gain_activations = [{"m0": 1.0}, {"m0": 1.0, "m3": 1.0}]
    U = extra_gain_activations(plant, 10, rng)
    assert U.shape == (10, 6)
    assert np.all(U[::2, 1:] == 0) and np.all(U[1::2, [1, 2, 4, 5]] == 0)
    np.testing.assert_allclose(U[1::2, 0], U[1::2, 3])
    assert np.all((U[:, 0] >= 0.1) & (U[:, 0] <= 1.0))
    plant.extra_gain_activations = [{"EDC": 1.0}]
    with pytest.raises(ValueError, match="EDC"):
        extra_gain_activations(plant, 2, rng)
