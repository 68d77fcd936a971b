"""Issue 18 item 1: design ranges (design.low / design.high) on every design kind, resolved by the
design_range stage, used by chapter 5's identification designs, checked at plan time."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from omegaconf import OmegaConf

from stages import design

ARM = dict(model="tests/models/arm2_muscles.xml", site="hand", keyframe="mid", speed_tol=2e-3)
CHAIN = dict(model="tests/models/chain3_general.xml", site="tip")
DESIGN_FILES = sorted((Path(__file__).resolve().parents[2] / "conf" / "design").glob("*.yaml"))


def _opts(path: Path, **kw) -> dict:
    return {**OmegaConf.to_container(OmegaConf.load(path), resolve=True), **kw}


@pytest.mark.parametrize("path", DESIGN_FILES, ids=lambda p: p.stem)
def test_every_kind_takes_low_and_high(path):
    lo, hi = [0.1, 0.0, 0.2, 0.0], [0.5, 1.0, 0.3, 0.05]
    X = design.sample(**_opts(path, low=lo, high=hi), n=40, dim=4, rng=np.random.default_rng(0))
    assert np.all(X >= lo) and np.all(X <= hi)
    # a scalar applies to every actuator
    Y = design.sample(**_opts(path, low=0.25, high=0.5), n=40, dim=4, rng=np.random.default_rng(0))
    assert Y.min() >= 0.25 and Y.max() <= 0.5 and np.ptp(Y, axis=0).min() > 0
    # the stage's resolved box (bounds) wins, as in the pipelines
    b = {"low": np.full(4, 0.6), "high": np.full(4, 0.7)}
    Z = design.sample(**_opts(path, high="auto"), bounds=b, n=40, dim=4, rng=np.random.default_rng(0))
    assert Z.min() >= 0.6 and Z.max() <= 0.7


def test_default_is_bit_identical_to_the_unit_box():
    for kind in design.KINDS:
        a = design.sample(kind=kind, n=50, dim=6, rng=np.random.default_rng(3))
        b = design.sample(kind=kind, n=50, dim=6, rng=np.random.default_rng(3), low=None, high=None,
                          bounds={"low": np.zeros(6), "high": np.ones(6)})
        np.testing.assert_array_equal(a, b)


def test_ranges_stage_defaults_to_the_ctrlrange_and_plant_defaults():
    from plants.mjcf import MjcfPlant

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


def test_simulate_takes_control_units_and_keeps_the_old_mapping():
    """Old main mapped a unit-box design onto the ctrlrange inside simulate; now the design is in
    control units (the default box is the ctrlrange), and the simulated activations agree."""
    from plants.mjcf import MjcfPlant
    from stages.simulate import _bounds

    p = MjcfPlant(**CHAIN)
    lo, hi = p.activation_bounds()
    U = design.sample(kind="lhs", n=20, dim=5, rng=np.random.default_rng(0))
    old = lo + np.clip(U, 0.0, 1.0) * (hi - lo)
    new = _bounds(p, design.sample(kind="lhs", n=20, dim=5, rng=np.random.default_rng(0),
                                   bounds={"low": lo, "high": hi}))
    np.testing.assert_array_equal(old, new)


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
    from plants.mjcf import MjcfPlant
    from stages.identify import avm_table, gains_table

    p = MjcfPlant(**ARM, max_time=0.5)
    b = {"low": np.full(6, 0.1), "high": np.array([0.3, 0.3, 0.2, 0.2, 0.4, 0.4])}
    avm = avm_table(plant=p, n_locations=4, max_time=0.3, rng=np.random.default_rng(0), bounds=b)
    assert np.all(avm["u"] >= b["low"]) and np.all(avm["u"] <= b["high"])
    g = gains_table(plant=p, avm=avm, n_lhs=4, n_extra=0, durations_ms=[20, 40],
                    rng=np.random.default_rng(0), bounds=b)
    assert len(g["u"]) and np.all(g["u"] >= b["low"]) and np.all(g["u"] <= b["high"])
    # the plant's own bounds are back afterwards (the AVM probes still use the ctrlrange)
    assert p.activation_bounds()[1].tolist() == [1.0] * 6
    # without bounds: the ctrlrange, as before
    avm0 = avm_table(plant=p, n_locations=4, max_time=0.3, rng=np.random.default_rng(0))
    assert avm0["u"].max() > 0.4


# -- through the config: plan-time checks, the design stage's box --------------------------------
def _plan(tmp_path, monkeypatch, *overrides):
    monkeypatch.setenv("MOTORLAB_STORE", str(tmp_path / "store"))
    from pipeline.app import build, compose, to_plain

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
    from pipeline.schema import ConfigError

    with pytest.raises(ConfigError) as e:
        _plan(tmp_path, monkeypatch, *ARM_OV, *extra)
    assert msg in str(e.value) and "\n" not in str(e.value), str(e.value)


def test_auto_refused_at_plan_time_for_a_plant_without_joint_limits(tmp_path, monkeypatch):
    from pipeline.schema import ConfigError

    with pytest.raises(ConfigError, match="design.high: auto needs a plant that reports joint limits"):
        _plan(tmp_path, monkeypatch, "experiment=toy", "design.high=auto")


def test_plan_is_free_of_simulation(tmp_path, monkeypatch):
    """Plan-time range checks build the plant (compile) but never settle it."""
    import plants.mjcf as mj

    def boom(*a, **k):
        raise AssertionError("plan simulated")

    monkeypatch.setattr(mj.MjcfPlant, "settle_states", boom)
    _plan(tmp_path, monkeypatch, *ARM_OV, "design.high=[0.5,0.5,0.5,0.5,0.5,0.5]", "design.low=0.1")


def test_design_stage_draws_in_the_configured_box(tmp_path, monkeypatch):
    graph, engine, _ = _plan(tmp_path, monkeypatch, *ARM_OV, "design=lhs", "design.low=0.1",
                             "design.high=[0.5,0.4,0.3,0.6,0.7,0.2]", "scale.n_train=50")
    X = engine.run(["train_design"])["train_design"]
    hi = np.array([0.5, 0.4, 0.3, 0.6, 0.7, 0.2])
    assert X.shape == (50, 6) and X.min() >= 0.1 and np.all(X.max(axis=0) <= hi)
    assert np.all(X.max(axis=0) > 0.1 + 0.8 * (hi - 0.1))   # the whole box is covered


def test_default_keys_do_not_see_range_options(tmp_path, monkeypatch):
    """Setting the range to its default value changes nothing but the config text: the design
    itself is bit-identical to the default run's."""
    g1, e1, _ = _plan(tmp_path, monkeypatch, *ARM_OV, "scale.n_train=30")
    g2, e2, _ = _plan(tmp_path / "b", monkeypatch, *ARM_OV, "scale.n_train=30", "design.low=0", "design.high=1")
    np.testing.assert_array_equal(e1.run(["train_design"])["train_design"],
                                  e2.run(["train_design"])["train_design"])
