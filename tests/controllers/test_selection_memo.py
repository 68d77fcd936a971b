"""select_schedule's coordinate steps reuse the rollout of their current choice (the step before
ran the same controller): the same table bit for bit, fewer rollouts."""
import numpy as np
import pandas as pd
import pytest

import motorlab.controllers.selection as S
from motorlab.pipeline.config.presets import controller as controller_preset
from motorlab.stages.tracking import select_schedule
from motorlab.tasks import CircleTask


def _count_rollouts(monkeypatch):
    calls = []
    real = S.rollout

    def counted(*a, **k):
        calls.append(1)
        return real(*a, **k)

    monkeypatch.setattr(S, "rollout", counted)
    return calls


def _run(toy, toy_tables, task, memo_on: bool, monkeypatch):
    if not memo_on:   # the memo switched off: every candidate runs
        real = S.select_parameters

        def no_memo(*a, memo=None, **k):
            return real(*a, memo=None, **k)

        monkeypatch.setattr("motorlab.stages.tracking.select_parameters", no_memo)
    calls = _count_rollouts(monkeypatch)
    sel = select_schedule(plant=toy, avm=toy_tables["avm"], gains=toy_tables["gains"],
                          equilibria=toy_tables["equilibria"],
                          controllers={"passive": controller_preset("passive")}, task=task,
                          gains_scale=[0.25, 1.0], kd_scale=[1.0], trial_laps=0.5,
                          ueq_k=[1, 3], ueq_lead=[0.0, 0.02], kd_eff_min=[0.0, 0.25],
                          rng=np.random.default_rng(0))
    monkeypatch.undo()
    return sel, len(calls)


@pytest.mark.parametrize("noise", [False, True])
def test_coordinate_steps_reuse_the_current_choice_with_the_same_table(toy, toy_tables, noise,
                                                                       monkeypatch):
    task = CircleTask(plane="q1q3", radius_fraction=0.1, period=1.0, hold=0.1,
                      sensory_noise_cm=0.01 if noise else 0.0)
    with_memo, n_memo = _run(toy, toy_tables, task, True, monkeypatch)
    plain, n_plain = _run(toy, toy_tables, task, False, monkeypatch)
    pd.testing.assert_frame_equal(with_memo["table"], plain["table"], check_exact=True)
    assert with_memo["choices"] == plain["choices"]
    # 2 grid + 2 + 2 + 2 candidates. The ueq_k and ueq_lead steps' own values (1, 0.0) are the
    # controller's parameters as the step before ran them: reused. The floor step's 0.0 is not
    # the controller's None (the same behaviour, another parameter value: entries are exact), so
    # it runs. With noise each step's rows are its own (each call draws its own seed).
    assert n_plain == 8
    assert n_memo == (8 if noise else 8 - 2), (n_memo, n_plain)


def test_memo_entries_are_exact():
    a = S._memo_entry(int, {"x": 1}, None)
    assert a == S._memo_entry(int, {"x": 1}, None)
    assert a != S._memo_entry(int, {"x": 1.0}, None) and a != S._memo_entry(float, {"x": 1}, None)
    assert a != S._memo_entry(int, {"x": 1}, 7)
    assert S._memo_entry(int, {"f": lambda: 0}, None) is None   # unpicklable: not memoised
