"""A control step that is not a whole number of the model's timestep is refused (issue 18 item 5:
MyoSuite's 2 ms models under chapter 5's 3 ms loop silently simulated 4 ms per step)."""
from __future__ import annotations

import numpy as np
import pytest

from motorlab.controllers.identify import estimate_gains, identify_avm
from motorlab.controllers.rollout import rollout
from motorlab.controllers.steps import check_control_step
from motorlab.pipeline.config.presets import controller as controller_preset
from motorlab.plants.mjcf import MjcfPlant
from motorlab.tasks import CircleTask
from tests.helpers import ROOT

MODEL = dict(model=str(ROOT / "tests/models/chain3_general.xml"), site="tip")   # timestep 2 ms


def test_step_rounds_so_a_3ms_step_on_a_2ms_model_would_run_4ms():
    p = MjcfPlant(**MODEL)
    assert p.timestep == pytest.approx(0.002)
    t0 = p.mj_data.time
    p.step(np.zeros(len(p.muscles)), 0.003)
    assert p.mj_data.time - t0 == pytest.approx(0.004)   # why the stages must refuse it


@pytest.mark.parametrize("dt", [0.003, 0.001, 0.005])
def test_the_avm_gains_and_rollout_refuse_a_step_that_is_not_a_multiple(dt):
    p = MjcfPlant(**MODEL)
    state = p.get_state()
    msg = (rf"Δt = {dt * 1e3:g} ms is not a whole number of the model's timestep 2 ms .*"
           r"set params.dt and task.dt to a multiple of 2 ms")
    with pytest.raises(ValueError, match=msg):
        identify_avm(p, state, dt=dt)
    with pytest.raises(ValueError, match=msg):
        estimate_gains(p, state, np.zeros((3, len(p.muscles))), dt=dt)
    traj = CircleTask(plane="q1q3", centre=[0.0, 0.0, 0.0], radius=0.01, dt=dt).trajectory()
    with pytest.raises(ValueError, match=r"task's control step \(task.dt\)"):
        rollout(p, controller_preset("baseline"), traj, rng=np.random.default_rng(0))


def test_whole_multiples_pass():
    p = MjcfPlant(**MODEL)
    for dt in (0.002, 0.004, 0.006, 0.1):
        check_control_step(p, dt)
    R = identify_avm(p, p.get_state(), dt=0.004)
    assert R.shape == (3, len(p.muscles)) and np.isfinite(R).all()
    check_control_step(object(), 0.003)   # a plant without a timestep is not checked


def test_the_message_names_the_nearest_multiples():
    p = MjcfPlant(**MODEL)
    with pytest.raises(ValueError, match=r"params.dt=0.002 task.dt=0.002 or params.dt=0.004 task.dt=0.004"):
        check_control_step(p, 0.003)
