"""Timing checks (slow: run with ``pytest -m slow tests/controllers``); numbers are printed."""
import time

import numpy as np
import pytest

from motorlab.controllers.qp import CvxpyQP, solve_qp
from motorlab.controllers.rollout import rollout
from motorlab.pipeline.config.presets import controller as controller_preset
from motorlab.tasks import CircleTask


def _loop_problems(n=600, seed=0):
    # A closed-loop-like sequence: slowly rotating command, R drifting, u_prev = last answer.
    rng = np.random.default_rng(seed)
    R0 = rng.normal(size=(3, 6)) * 0.2
    out = []
    for k in range(n):
        R = R0 + 0.02 * np.sin(k / 40) * np.eye(3, 6)
        v = 0.15 * np.array([np.cos(k / 30), np.sin(k / 30), 0.5 * np.sin(k / 17)])
        out.append((R, v))
    return out


@pytest.mark.slow
@pytest.mark.parametrize("w", [(1.0, 0.0, 0.0), (0.984, 0.014, 0.002)])
def test_fast_qp_at_least_10x_faster_than_cvxpy(w):
    a, b, g = w
    probs = _loop_problems()
    ref = CvxpyQP(3, 6)
    up = np.zeros(6)
    t = time.perf_counter()
    for R, v in probs:
        up = solve_qp(R, v, alpha=a, beta=b, gamma=g, u_prev=up)
    fast = (time.perf_counter() - t) / len(probs)
    up = np.zeros(6)
    t = time.perf_counter()
    for R, v in probs[:200]:
        up = ref.solve(R, v, alpha=a, beta=b, gamma=g, u_prev=up)
    slow = (time.perf_counter() - t) / 200
    print(f"\nQP {w}: fast {fast * 1e6:.1f} µs, cvxpy {slow * 1e6:.0f} µs, {slow / fast:.0f}×")
    assert slow / fast >= 10


@pytest.mark.slow
def test_toy_real_time_factor(toy, toy_tables):
    c = controller_preset("passive").attach(
        avm_table=toy_tables["avm"], gains_table=toy_tables["gains"],
        equilibria=toy_tables["equilibria"])
    tr = CircleTask(plane="q1q3", radius=0.01, centre=[0.01, 0, 0], laps=3).trajectory()
    rec = rollout(toy, c, tr, equilibria=toy_tables["equilibria"])
    print("\ntoy passive timing:", rec["timing"])
    assert rec["timing"]["real_time_factor"] > 1
