"""Algorithm 1 (greedy Kohl–Stone policy gradient) on analytic functions."""
from __future__ import annotations

import numpy as np
import pytest

from motorlab.stages.face_search import KohlStoneLocalSearch

U_STAR = np.array([0.2, 0.75, 0.5, 0.0, 1.0, 0.33, 0.9])


def _identity_problem(target=U_STAR):
    def pose_fn(u):
        return np.asarray(u, float).copy()

    def error_fn(p):
        e = np.abs(p - target)
        return float(e.mean()), float(e.max())

    return pose_fn, error_fn


def test_converges_on_analytic_function_and_stops_by_rule():
    pose_fn, error_fn = _identity_problem()
    ls = KohlStoneLocalSearch(max_iter=2000)
    res = ls.run(np.full(7, 0.5), pose_fn=pose_fn, error_fn=error_fn, rng=np.random.default_rng(0))
    assert res.stopped_by == "max_fails"
    assert np.abs(res.u - U_STAR).max() < 0.02
    assert res.value > -0.02 and res.value >= res.value_history[0]
    # the value of the current policy never decreases (greedy acceptance)
    assert np.all(np.diff(res.value_history) >= 0)
    # the last max_fails iterations were rejections and no earlier run of 10 rejections exists
    acc = res.accepted
    assert not acc[-10:].any()
    run = 0
    for a in acc[:-10]:
        run = 0 if a else run + 1
        assert run < 10
    assert res.iterations == len(acc) == len(res.eta_history)
    assert res.evaluations == 1 + res.iterations * (ls.n_perturbations + 1)


def test_step_size_halving_and_reset():
    pose_fn, error_fn = _identity_problem()
    ls = KohlStoneLocalSearch(max_iter=500)
    res = ls.run(np.full(7, 0.5), pose_fn=pose_fn, error_fn=error_fn, rng=np.random.default_rng(1))
    eta, acc = res.eta_history, res.accepted
    assert eta[0] == ls.eta0
    for k in range(len(eta) - 1):
        expected = ls.eta0 if acc[k] else eta[k] / np.sqrt(2.0)
        assert eta[k + 1] == pytest.approx(expected, rel=1e-12)
    assert (~acc).any() and acc.any()
    # accepted steps have length η (unless clipped at the bounds)
    steps = np.linalg.norm(np.diff(res.u_history, axis=0), axis=1)
    inner = acc & np.all((res.u_history[1:] > 0) & (res.u_history[1:] < 1), axis=1)
    np.testing.assert_allclose(steps[inner], eta[inner], rtol=1e-9)
    assert np.all(steps[~acc] == 0)


def test_max_iter_stop():
    pose_fn, error_fn = _identity_problem()
    res = KohlStoneLocalSearch(max_iter=3).run(np.full(7, 0.5), pose_fn=pose_fn, error_fn=error_fn,
                                               rng=np.random.default_rng(2))
    assert res.iterations == 3 and res.stopped_by == "max_iter"


def test_perturbations_stay_inside_bounds():
    ls = KohlStoneLocalSearch(n_perturbations=500)
    u = np.array([0.0, 0.004, 0.5, 0.996, 1.0, 0.01, 0.99])
    delta = ls.perturbations(u, np.random.default_rng(3))
    W = u + delta
    assert np.all(W >= 0) and np.all(W <= 1)
    eps = ls.epsilon
    allowed = [{0.0, eps}, {0.0, eps, -0.004}, {-eps, 0.0, eps}, {-eps, 0.0, 0.004},
               {-eps, 0.0}, {-eps, 0.0, eps}, {-eps, 0.0, eps}]
    for j in range(7):
        vals = set(np.round(delta[:, j], 12))
        assert vals <= {round(v, 12) for v in allowed[j]}, (j, vals)
        assert len(vals) == len(allowed[j])


def test_adjustment_rule_eq_3_13():
    eps = 0.01
    delta = np.array([[eps, 0.0], [-eps, eps], [0.0, -eps], [eps, 0.0]])
    values = np.array([-1.0, -3.0, -2.0, -1.5])
    D = KohlStoneLocalSearch.adjustment(delta, values, v_current=-2.0)
    # dim 0: Avg+ = -1.25, Avg0 = -2, Avg- = -3 → D = Avg+ - Avg- = 1.75
    # dim 1: Avg+ = -3, Avg0 = -1.25, Avg- = -2 → Avg0 beats both → 0
    np.testing.assert_allclose(D, [1.75, 0.0])


def test_seeded_runs_are_reproducible():
    pose_fn, error_fn = _identity_problem()
    ls = KohlStoneLocalSearch(max_iter=50)
    a = ls.run(np.full(7, 0.4), pose_fn=pose_fn, error_fn=error_fn, rng=np.random.default_rng(9))
    b = ls.run(np.full(7, 0.4), pose_fn=pose_fn, error_fn=error_fn, rng=np.random.default_rng(9),
               pose_batch_fn=lambda W: np.asarray(W).copy())
    np.testing.assert_array_equal(a.u, b.u)
    np.testing.assert_array_equal(a.value_history, b.value_history)


def test_quadratic_bowl_in_two_dims():
    target = np.array([0.3, 0.8])

    def pose_fn(u):
        return np.asarray(u)

    def error_fn(p):
        v = float(((p - target) ** 2).sum())
        return v, v

    res = KohlStoneLocalSearch(max_iter=1000).run(np.array([0.9, 0.1]), pose_fn=pose_fn,
                                                  error_fn=error_fn, rng=np.random.default_rng(4))
    assert np.linalg.norm(res.u - target) < 0.02


def test_ties_are_accepted_unless_disabled():
    # error_fn sees calls in order: start, t perturbations, candidate, t perturbations, ...
    # The start and every candidate score the same (a tie); perturbations score randomly.
    def make_error_fn(t):
        state = {"k": 0, "rng": np.random.default_rng(0)}

        def error_fn(p):
            k = state["k"]
            state["k"] += 1
            if k % (t + 1) == 0:
                return 1.0, 1.0
            e = float(state["rng"].uniform(0.5, 1.5))
            return e, e

        return error_fn

    def pose_fn(u):
        return np.asarray(u)

    u0 = np.full(3, 0.5)
    lit = KohlStoneLocalSearch(max_iter=20, n_perturbations=5)
    res = lit.run(u0, pose_fn=pose_fn, error_fn=make_error_fn(5), rng=np.random.default_rng(1))
    assert res.accepted.all() and res.stopped_by == "max_iter"
    assert np.all(res.eta_history == lit.eta0)
    strict = KohlStoneLocalSearch(max_iter=20, n_perturbations=5, accept_ties=False)
    res = strict.run(u0, pose_fn=pose_fn, error_fn=make_error_fn(5), rng=np.random.default_rng(1))
    assert not res.accepted.any() and res.stopped_by == "max_fails" and res.iterations == 10
    np.testing.assert_array_equal(res.u, u0)
