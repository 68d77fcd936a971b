"""Issue 18 item 1: design ranges (design.low / design.high) on every design kind, resolved by the
design_range stage, used by chapter 5's identification designs, checked at plan time."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from omegaconf import OmegaConf

from motorlab.pipeline.engine.graph import merge_with
from motorlab.stages import design

ARM = dict(model="tests/models/arm2_muscles.xml", site="hand", keyframe="mid", speed_tol=2e-3)
CHAIN = dict(model="tests/models/chain3_general.xml", site="tip")
DESIGN_FILES = sorted((Path(__file__).resolve().parents[2] / "conf" / "design").glob("*.yaml"))


def _opts(path: Path, **kw) -> dict:
    """The option's parameters as a stage receives them (``with: ["${design}", …]``)."""
    return merge_with([OmegaConf.to_container(OmegaConf.load(path), resolve=True), kw], "train_design")


@pytest.mark.parametrize("path", DESIGN_FILES, ids=lambda p: p.stem)
def test_every_kind_takes_the_range_options_and_stays_plant_free(path):
    """Every design option accepts low / high (numbers, per actuator, auto) and auto_*; the
    design itself stays in the unit box (the simulate stage maps it onto the range), so it is
    the same whatever the range and whatever the plant."""
    base = design.sample(**_opts(path), n=40, dim=4, rng=np.random.default_rng(0))
    for extra in ({"low": [0.1, 0.0, 0.2, 0.0], "high": [0.5, 1.0, 0.3, 0.05]},
                  {"low": 0.25, "high": 0.5}, {"high": "auto", "auto_target": 0.1, "auto_pilot": 16}):
        X = design.sample(**_opts(path, **extra), n=40, dim=4, rng=np.random.default_rng(0))
        np.testing.assert_array_equal(X, base)
    with pytest.raises(ValueError, match="high"):
        design.sample(**_opts(path, high="full"), n=4, dim=4, rng=np.random.default_rng(0))
    with pytest.raises(ValueError, match="auto_target"):
        design.sample(**_opts(path, auto_target=1.5), n=4, dim=4, rng=np.random.default_rng(0))


def test_ranges_stage_defaults_to_the_ctrlrange_and_plant_defaults():
    from motorlab.plants.mjcf import MjcfPlant

    p = MjcfPlant(**CHAIN)
    r = design.ranges(plant=p, design={"kind": "grid"}, rng=np.random.default_rng(0))
    clo, chi = p.activation_bounds()
    np.testing.assert_array_equal(r["low"], clo)
    np.testing.assert_array_equal(r["high"], chi)
    assert r["info"]["auto"] is False and r["info"]["actuators"] == list(p.muscles)
    # the plant's own default, overridden by the design option
    q = MjcfPlant(**CHAIN, design_high=0.5)
    assert design.ranges(plant=q, design={}, rng=np.random.default_rng(0))["high"].tolist() == [0.5] * 5
    r2 = design.ranges(plant=q, design={"high": [1, 1, 1, 0.25, 1]}, rng=np.random.default_rng(0))
    assert r2["high"].tolist() == [1, 1, 1, 0.25, 1]


def test_simulate_maps_onto_the_range_and_keeps_the_old_mapping_by_default():
    """Old main mapped the unit-box design onto the ctrlrange inside simulate; the default range
    is the ctrlrange, and the activations are bit-identical (chain3 has ctrlranges -1..1)."""
    from motorlab.plants.mjcf import MjcfPlant
    from motorlab.stages.simulate import _bounds

    p = MjcfPlant(**CHAIN)
    lo, hi = p.activation_bounds()
    U = design.sample(kind="lhs", n=20, dim=5, rng=np.random.default_rng(0))
    old = lo + np.clip(U, 0.0, 1.0) * (hi - lo)
    r = design.ranges(plant=p, design={"kind": "lhs"}, rng=np.random.default_rng(0))
    np.testing.assert_array_equal(_bounds(p, U), old)
    np.testing.assert_array_equal(_bounds(p, U, r), old)
    b = {"low": np.full(5, 0.1), "high": np.full(5, 0.2)}
    V = _bounds(p, U, b)
    assert V.min() >= 0.1 and V.max() <= 0.2


@pytest.mark.parametrize("low,high,msg", [
    ([0, 0], None, "design.low: [0, 0] has 2 entries; allowed: a number or 6 numbers"),
    (None, [1, 1, 2, 1, 1, 1], "design.high: [1, 1, 2, 1, 1, 1] puts el_flex at 2, above its ctrlrange"),
    (-0.1, None, "design.low: -0.1 puts sh_flex at -0.1, below its ctrlrange"),
    (0.5, 0.5, "design.high: 0.5 is not above design.low (0.5) for sh_flex"),
    ([0, 0, 0, 0.6, 0, 0], [1, 1, 1, 0.5, 1, 1], "is not above design.low"),
    ("x", None, "design.low: 'x' is not allowed; allowed: a number or a list of numbers"),
])
def test_check_range_messages(low, high, msg):
    names = ("sh_flex", "sh_ext", "el_flex", "el_ext", "bi_flex", "bi_ext")
    with pytest.raises(ValueError) as e:
        design.check_range(low, high, actuators=names, ctrl_low=np.zeros(6), ctrl_high=np.ones(6))
    assert msg in str(e.value) and "\n" not in str(e.value)
    assert "allowed" in str(e.value)


def test_identification_designs_use_the_range():
    from motorlab.plants.mjcf import MjcfPlant
    from motorlab.stages.identify import avm_table, gains_table

    p = MjcfPlant(**ARM, max_time=0.5)
    b = {"low": np.full(6, 0.1), "high": np.array([0.3, 0.3, 0.2, 0.2, 0.4, 0.4])}
    avm = avm_table(plant=p, n_locations=4, max_time=0.3, dt=0.004, rng=np.random.default_rng(0), bounds=b)
    assert np.all(avm["u"] >= b["low"]) and np.all(avm["u"] <= b["high"])
    g = gains_table(plant=p, avm=avm, n_lhs=4, n_extra=0, durations_ms=[20, 40], dt=0.004,
                    rng=np.random.default_rng(0), bounds=b)
    assert len(g["u"]) and np.all(g["u"] >= b["low"]) and np.all(g["u"] <= b["high"])
    # the plant's own bounds are back afterwards (the AVM probes still use the ctrlrange)
    assert p.activation_bounds()[1].tolist() == [1.0] * 6
    # without bounds: the ctrlrange, as before
    avm0 = avm_table(plant=p, n_locations=4, max_time=0.3, dt=0.004, rng=np.random.default_rng(0))
    assert avm0["u"].max() > 0.4


# -- through the config: plan-time checks, the design stage's box --------------------------------
def _plan(tmp_path, monkeypatch, *overrides):
    monkeypatch.setenv("MOTORLAB_STORE", str(tmp_path / "store"))
    from motorlab.pipeline.cli.app import build, compose, to_plain

    ov = list(overrides)
    plain = to_plain(compose(ov))
    return build(plain, ov)


ARM_OV = ["experiment=toy", "plant=mjcf", "plant.model=tests/models/arm2_muscles.xml", "plant.site=hand"]


@pytest.mark.parametrize("extra,msg", [
    (["design.high=[1,1]"], "design.high: [1, 1] has 2 entries; allowed: a number or 6 numbers, one per actuator"),
    (["design.high=[1,1,1,1,1,1.5]"], "design.high: [1, 1, 1, 1, 1, 1.5] puts bi_ext at 1.5, above its ctrlrange"),
    (["design.low=0.6", "design.high=0.4"], "design.high: 0.4 is not above design.low (0.6)"),
    (["design.low=-1"], "design.low: -1 puts sh_flex at -1, below"),
    (["plant.design_high=[0.5,0.5]"], "design_high"),
    (["design.high=full"], "design.high"),
    (["diagnostics.strict=maybe"], "diagnostics.strict: 'maybe' is not allowed; allowed: true or false"),
])
def test_bad_ranges_refused_at_plan_time(tmp_path, monkeypatch, extra, msg):
    from motorlab.pipeline.config.schema import ConfigError

    with pytest.raises(ConfigError) as e:
        _plan(tmp_path, monkeypatch, *ARM_OV, *extra)
    assert msg in str(e.value) and "\n" not in str(e.value), str(e.value)


def test_auto_refused_at_plan_time_for_a_plant_without_joint_limits(tmp_path, monkeypatch):
    from motorlab.pipeline.config.schema import ConfigError

    with pytest.raises(ConfigError, match="design.high: auto needs a plant that reports joint limits"):
        _plan(tmp_path, monkeypatch, "experiment=toy", "design.high=auto")


def test_plan_is_free_of_simulation(tmp_path, monkeypatch):
    """Plan-time range checks build the plant (compile) but never settle it."""
    import motorlab.plants.mjcf as mj

    def boom(*a, **k):
        raise AssertionError("plan simulated")

    monkeypatch.setattr(mj.MjcfPlant, "settle_states", boom)
    _plan(tmp_path, monkeypatch, *ARM_OV, "design.high=[0.5,0.5,0.5,0.5,0.5,0.5]", "design.low=0.1")


def test_training_activations_lie_in_the_configured_box(tmp_path, monkeypatch):
    graph, engine, _ = _plan(tmp_path, monkeypatch, *ARM_OV, "design=lhs", "design.low=0.1",
                             "design.high=[0.5,0.4,0.3,0.6,0.7,0.2]", "scale.n_train=50",
                             "plant.max_time=0.3")
    U = engine.run(["train_data"])["train_data"]["u"]
    hi = np.array([0.5, 0.4, 0.3, 0.6, 0.7, 0.2])
    assert U.shape == (50, 6) and U.min() >= 0.1 and np.all(U.max(axis=0) <= hi)
    assert np.all(U.max(axis=0) > 0.1 + 0.8 * (hi - 0.1))   # the whole box is covered


def test_design_key_does_not_depend_on_the_plant_or_the_range(tmp_path, monkeypatch):
    """The design stage is plant-free (shared across plants, as before): the range enters at the
    simulate stage."""
    _, e1, _ = _plan(tmp_path, monkeypatch, *ARM_OV)
    _, e2, _ = _plan(tmp_path / "b", monkeypatch, "experiment=toy")
    assert e1.key("train_design") == e2.key("train_design")
    assert e1.key("train_data") != e2.key("train_data")
    _, e3, _ = _plan(tmp_path / "c", monkeypatch, *ARM_OV, "design.high=0.5")
    assert e3.key("design_range") != e1.key("design_range") and e3.key("train_data") != e1.key("train_data")
