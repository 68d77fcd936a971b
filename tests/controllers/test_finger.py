"""The controller on the MuJoCo finger (slow; skipped if the finger plant is unavailable)."""
import numpy as np
import pytest

finger = pytest.importorskip("motorlab.plants.finger")

from motorlab.controllers.hierarchical import HierarchicalController  # noqa: E402
from motorlab.stages.identify import avm_table  # noqa: E402
from motorlab.stages.tracking import track  # noqa: E402
from motorlab.tasks import CircleTask  # noqa: E402


@pytest.mark.slow
@pytest.mark.parametrize("variant, plane", [("free", "q1q3"), ("tablet", "q1q2")])
def test_finger_variable_avm_passive_tracks_circle(variant, plane):
    plant = finger.Finger(variant=variant)
    rng = np.random.default_rng(0)
    U = rng.uniform(0, 1, size=(1500, 6))
    E = plant.settle_batch(U)
    eq = {"u": U, "q": E.q, "converged": E.converged}
    avm = avm_table(plant=plant, n_locations=60, rng=rng)
    out = track(plant=plant, controller=HierarchicalController(passive=True, kp=100.0, kd=300.0),
                task=CircleTask(plane=plane, radius_fraction=0.15), avm=avm, equilibria=eq,
                rng=rng, figures=False)
    print(variant, out["metrics"], out["timing"])
    assert not out["metrics"]["diverged"]
    assert out["metrics"]["avg_error_cm"] < 0.3
