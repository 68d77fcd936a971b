"""Issue 18 item 4: why a sample did not settle (moving at the cap / oscillating / unstable), and
the cap as a plant parameter (``max_time``)."""
from __future__ import annotations

import numpy as np
import pytest

from motorlab.plants.base import SETTLE_REASONS, UnstableSimulation
from motorlab.plants.mjcf import MjcfPlant

# one slide joint, one general actuator: k = stiffness (N/m), c = damping (N s/m), 1 kg
_MODEL = """<mujoco><option timestep="0.002"/>
  <worldbody><body><joint name="j" type="slide" axis="1 0 0" stiffness="{k}" damping="{c}"
    range="-1 1"/><geom type="sphere" size="0.01" mass="1"/><site name="tip"/></body></worldbody>
  <actuator><general name="a" joint="j" ctrlrange="0 1" gainprm="{g}"/></actuator></mujoco>"""


def _plant(tmp_path, name: str, k: float, c: float, g: float = 1.0, **kw) -> MjcfPlant:
    f = tmp_path / f"{name}.xml"
    f.write_text(_MODEL.format(k=k, c=c, g=g))
    return MjcfPlant(model=str(f), site="tip", **kw)


def code(name: str) -> int:
    return SETTLE_REASONS.index(name)


def test_oscillating_vs_moving_vs_settled(tmp_path):
    # undamped spring (period 0.2 s): still swinging at the cap, back and forth -> oscillating
    osc = _plant(tmp_path, "osc", k=1000.0, c=0.0, max_time=1.0)
    # spring-less, heavily damped: creeping at 1 mm/s at the cap -> moving
    slow = _plant(tmp_path, "slow", k=0.0, c=1000.0, max_time=1.0)
    # well damped: settles
    ok = _plant(tmp_path, "ok", k=1000.0, c=80.0, max_time=1.0)
    for p, want in ((osc, "oscillating"), (slow, "moving"), (ok, "settled")):
        eq, _ = p.settle_states(np.array([[1.0]]))
        assert int(eq.reason[0]) == code(want), (p.model, SETTLE_REASONS[int(eq.reason[0])])
        assert bool(eq.converged[0]) == (want == "settled")
    # zero activation: nothing moves, every model settles
    for p in (osc, slow, ok):
        eq, _ = p.settle_states(np.array([[0.0]]))
        assert int(eq.reason[0]) == code("settled") and eq.converged[0]


def test_reason_per_row_in_a_batch_matches_single_rows(tmp_path):
    p = _plant(tmp_path, "osc", k=1000.0, c=0.0, max_time=0.6)
    U = np.array([[0.0], [1.0], [0.5], [0.0]])
    eq, _ = p.settle_states(U)
    single = [int(p.settle_states(u[None, :])[0].reason[0]) for u in U]
    assert eq.reason.tolist() == single
    assert eq.reason.tolist() == [code("settled"), code("oscillating"), code("oscillating"), code("settled")]


def test_the_cap_is_the_plant_parameter_max_time(tmp_path):
    """A slow but settling row: unsettled (moving) under a short cap, settled under the default."""
    short = _plant(tmp_path, "mid", k=20.0, c=40.0, max_time=0.2)    # time constant 2 s
    default = _plant(tmp_path, "mid", k=20.0, c=40.0)
    import inspect

    assert inspect.signature(MjcfPlant).parameters["max_time"].default == 3.0 == default.max_time
    e1, _ = short.settle_states(np.array([[1.0]]))
    assert not e1.converged[0] and int(e1.reason[0]) == code("moving")
    assert e1.steps[0] == round(0.2 / short.timestep)
    long_cap = _plant(tmp_path, "mid", k=20.0, c=40.0, max_time=30.0, speed_tol=1e-3)
    e2, _ = long_cap.settle_states(np.array([[1.0]]))
    assert e2.converged[0] and int(e2.reason[0]) == code("settled")


def test_unstable_is_an_error_naming_the_reason(tmp_path):
    from motorlab.plants.toy import ToyPlant
    from motorlab.stages.simulate import equilibria

    with pytest.raises(UnstableSimulation, match="unstable"):
        equilibria(design=np.full((3, 6), 0.9), plant=ToyPlant(nan_above=0.5))


def test_simulate_stage_carries_the_reason(tmp_path):
    from motorlab.stages.simulate import equilibria

    p = _plant(tmp_path, "osc", k=1000.0, c=0.0, max_time=0.6)
    out = equilibria(design=np.array([[0.0], [1.0]]), plant=p)
    assert out["reason"].dtype == np.int8
    assert out["reason"].tolist() == [code("settled"), code("oscillating")]
    assert out["at_limit"].tolist() == [False, False] and out["converged"].tolist() == [True, False]
