import numpy as np
import pytest
from sklearn.base import BaseEstimator, clone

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
    """scikit-learn's contract: BaseEstimator's get_params / set_params / repr, and
    sklearn.base.clone an unattached copy (the tables are fitted state)."""
    c = controller_preset("smoothed")
    assert HierarchicalController(**c.get_params()).get_params() == c.get_params()
    assert type(c).get_params is BaseEstimator.get_params
    assert type(c).set_params is BaseEstimator.set_params
    assert type(c).__repr__ is BaseEstimator.__repr__
    assert "clone" not in vars(HierarchicalController)
    assert repr(HierarchicalController(kp=3.0)) == "HierarchicalController(kp=3.0)"
    c.attach(avm_table=toy_tables["avm"], equilibria=toy_tables["equilibria"])
    c2 = clone(c).set_params(kp=3.0)
    assert c2.kp == 3.0 and c.kp == 1.9
    assert not hasattr(c2, "tables_") and not hasattr(c2, "avm_interp_")
    with pytest.raises(RuntimeError, match="attach"):
        c2.act(np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3))
    c2.attach(**c.tables_)  # the same tables, the new parameters
    q, qr = np.array([0.01, 0.0, 0.0]), np.array([0.012, 0.0, 0.0])
    assert np.allclose(c2.compute(q, np.zeros(3), qr, np.zeros(3)).v_b, 3.0 * (qr - q))
    assert np.allclose(c.compute(q, np.zeros(3), qr, np.zeros(3)).v_b, 1.9 * (qr - q))


def test_init_only_stores_and_validation_happens_at_attach(toy_tables):
    bad = HierarchicalController(alpha=0.5, gains="nope")  # no error: __init__ only stores
    assert bad.get_params()["alpha"] == 0.5 and bad.gains == "nope"
    with pytest.raises(ValueError, match="gains"):
        bad.attach(avm_table=toy_tables["avm"])
    with pytest.raises(ValueError, match="alpha \\+ beta \\+ gamma"):
        HierarchicalController(alpha=0.5).attach(avm_table=toy_tables["avm"])
    assert not hasattr(bad, "tables_")


def test_plan_time_check_builds_the_controller_and_names_the_sum():
    """_check_at_plan_: the planner builds the controller and calls check_params, so a bad
    alpha + beta + gamma is rejected before any stage runs, naming the config node."""
    from motorlab.pipeline.config.schema import _check_built

    node = {"_target_": "motorlab.controllers.hierarchical.HierarchicalController",
            "alpha": 0.9, "beta": 0.0, "gamma": 0.0}
    with pytest.raises(Exception) as e:
        _check_built("params.controllers.smoothed", node)
    assert "alpha + beta + gamma must equal 1" in str(e.value), str(e.value)
    assert "params.controllers.smoothed" in str(e.value), str(e.value)
    _check_built("params.controllers.smoothed", {**node, "beta": 0.1})  # sums to 1: passes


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
        HierarchicalController(**kwargs).check_params()
    for w in words:
        assert w in str(e.value), str(e.value)


def test_set_params_rejects_unknown_and_attach_rejects_invalid(toy_tables):
    c = HierarchicalController()
    with pytest.raises(ValueError, match="kq"):
        c.set_params(kq=1.0)  # BaseEstimator: an unknown parameter is named
    c.set_params(gains="nope")  # stored, as scikit-learn does; rejected at first use
    with pytest.raises(ValueError, match="gains"):
        c.attach(avm_table=toy_tables["avm"])


def test_missing_tables_raise(toy_tables):
    with pytest.raises(ValueError, match="gains_table"):
        HierarchicalController(gains="scheduled").attach(avm_table=toy_tables["avm"])
    with pytest.raises(ValueError, match="equilibria"):
        HierarchicalController(passive=True).attach(avm_table=toy_tables["avm"])
    with pytest.raises(RuntimeError, match="attach"):
        HierarchicalController().act(np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3))
