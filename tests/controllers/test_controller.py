import numpy as np
import pytest

from motorlab.controllers.hierarchical import HierarchicalController
from motorlab.controllers.rollout import rollout
from motorlab.pipeline.config.presets import controller as controller_preset
from motorlab.pipeline.config.presets import options
from motorlab.tasks import CircleTask

TOY_GAINS = {"kp": 60.0, "kd": 100.0}  # the thesis's 1.9 / 7.6 are far too soft for the toy


@pytest.mark.parametrize("name", options("controller"))
def test_preset_tracks_small_circle(name, toy, toy_tables):
    over = TOY_GAINS if controller_preset(name).gains == "fixed" else {}
    if name == "smoothed":
        over = {**over, "alpha": 0.998, "beta": 0.0015, "gamma": 0.0005}
    c = controller_preset(name, **over).attach(
        avm_table=toy_tables["avm"], gains_table=toy_tables["gains"],
        equilibria=toy_tables["equilibria"], bounds=toy.activation_bounds())
    task = CircleTask(plane="q1q3", radius=0.01, centre=[0.01, 0.0, 0.0], period=1.0,
                      hold=0.2)
    rec = rollout(toy, c, task.trajectory(), equilibria=toy_tables["equilibria"])
    m = rec["metrics"]
    assert not m["diverged"]
    assert m["avg_error_cm"] < 0.15, m  # radius is 1 cm
    assert np.all((rec["activation"] >= 0) & (rec["activation"] <= 1))


def test_thesis_presets_parameters():
    b = controller_preset("baseline").get_params()
    assert {k: b[k] for k in ("avm", "gains", "kp", "kd", "passive", "alpha", "beta", "gamma")} == dict(
        avm="fixed", gains="fixed", kp=1.9, kd=7.6, passive=False, alpha=1.0, beta=0.0, gamma=0.0)
    p = controller_preset("passive").get_params()
    assert p["passive"] and p["gains"] == "scheduled" and p["avm"] == "variable"
    assert (p["alpha"], p["beta"], p["gamma"]) == (0.984, 0.014, 0.002)
    assert p["avm_k"] == 3 and p["gains_k"] == 30 and p["dt"] == 0.003


def test_feedback_law_and_kd_convention(toy_tables):
    c = HierarchicalController(avm="fixed", kp=2.0, kd=8.0).attach(
        avm_table=toy_tables["avm"])
    q, qd = np.array([0.01, 0.0, 0.0]), np.array([0.1, 0.0, -0.1])
    qr, qdr = np.array([0.012, 0.001, 0.0]), np.zeros(3)
    s = c.compute(q, qd, qr, qdr, np.zeros(6))
    np.testing.assert_allclose(s.v_b, 2.0 * (qr - q) + 8.0 * 0.003 / 2 * (qdr - qd))
    np.testing.assert_array_equal(s.R, toy_tables["avm"]["R_init"])


def test_passive_term(toy, toy_tables):
    eq = toy_tables["equilibria"]
    c = controller_preset("passive").attach(
        avm_table=toy_tables["avm"], gains_table=toy_tables["gains"], equilibria=eq)
    j = 17
    qr = eq["q"][j]
    s = c.compute(qr, np.zeros(3), qr, np.zeros(3), np.zeros(6))
    np.testing.assert_allclose(s.v_p, s.R @ eq["u"][j])  # exact 1-NN hit


def test_get_set_params_and_clone(toy_tables):
    c = controller_preset("smoothed")
    assert HierarchicalController(**c.get_params()).get_params() == c.get_params()
    c.attach(avm_table=toy_tables["avm"], equilibria=toy_tables["equilibria"])
    c2 = c.clone().set_params(kp=3.0)
    assert c2.kp == 3.0 and c.kp == 1.9 and hasattr(c2, "avm_interp_")


@pytest.mark.parametrize("kwargs, words", [
    (dict(alpha=0.9, beta=0.0, gamma=0.0), ["alpha + beta + gamma", "1"]),
    (dict(kp=-1.0), ["kp", "[0.0"]),
    (dict(kd=-0.5), ["kd", "[0.0"]),
    (dict(avm="adaptive"), ["avm", "'fixed'", "'variable'"]),
    (dict(gains="learned"), ["gains", "'fixed'", "'scheduled'"]),
    (dict(avm_k=0), ["avm_k"]),
    (dict(passive="yes"), ["passive", "bool"]),
    (dict(alpha=0.0, beta=0.5, gamma=0.5), ["alpha must be > 0"]),
])
def test_bad_parameters_raise_clear_errors(kwargs, words):
    with pytest.raises(ValueError) as e:
        HierarchicalController(**kwargs)
    for w in words:
        assert w in str(e.value), str(e.value)


def test_set_params_validates_and_rolls_back():
    c = HierarchicalController()
    with pytest.raises(ValueError, match="gains"):
        c.set_params(gains="nope")
    assert c.gains == "fixed"
    with pytest.raises(ValueError, match="unknown parameter"):
        c.set_params(kq=1.0)


def test_missing_tables_raise(toy_tables):
    with pytest.raises(ValueError, match="gains_table"):
        HierarchicalController(gains="scheduled").attach(avm_table=toy_tables["avm"])
    with pytest.raises(ValueError, match="equilibria"):
        HierarchicalController(passive=True).attach(avm_table=toy_tables["avm"])
    with pytest.raises(RuntimeError, match="attach"):
        HierarchicalController().act(np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3))
