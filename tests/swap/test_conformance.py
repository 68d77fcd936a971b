"""One contract per component kind, checked over every file of conf/plant, conf/controller,
conf/task, conf/design and conf/learner (adding a YAML adds its tests): composes and builds;
plants compile, step warning-free and are deterministic; ``clone`` round-trips ``get_params``;
a bad value of each declared parameter is rejected naming it, by the component and by
``motorlab.pipeline.config.schema`` at compose time (one checker: scikit-learn's constraint system)."""
from __future__ import annotations

import numpy as np
import pytest
from sklearn.base import BaseEstimator, clone
from sklearn.utils._param_validation import generate_invalid_param_val, make_constraint

from motorlab.pipeline.config.presets import component_config, options
from motorlab.pipeline.config.schema import ConfigError, _import_target, check_target, strip_meta

#: what a group option needs to compose (mandatory values a user gives on the command line)
EXTRA = {("plant", "mjcf"): ("plant.model=tests/models/chain3_general.xml", "plant.site=tip"),
         ("task", "waypoints"): ("task.csv=tests/swap/waypoints.csv",)}
CASES = [(g, o) for g in ("plant", "controller", "task", "design", "learner") for o in options(g)]


def _config(group: str, name: str) -> dict:
    node = strip_meta(component_config(group, name, *EXTRA.get((group, name), ())))
    assert "_target_" in node, f"{group}={name}: every option of a config group names its class"
    return node


def _build(node: dict):
    cls = _import_target(node["_target_"], "test")
    return cls(**{k: v for k, v in node.items() if not (k.startswith("_") and k.endswith("_"))})


def _instantiated(node: dict) -> dict:
    """Nested components (a wrapper's estimator, a pipeline's steps) built as Hydra would."""
    from motorlab.pipeline.cli.app import instantiate

    return {k: instantiate(v) if k != "_target_" else v for k, v in node.items()}


def _invalid(constraints: list):
    """A value that satisfies none of a parameter's constraints (None if none can be made)."""
    cs = [make_constraint(c) for c in constraints]
    cands = []
    for c in cs:
        try:
            cands.append(generate_invalid_param_val(c))
        except NotImplementedError:
            pass
    cands += ["not-a-valid-option", -1, 1e30, object()]
    for v in cands:
        if not any(c.is_satisfied_by(v) for c in cs):
            return v
    return None


@pytest.mark.parametrize("group,name", CASES, ids=[f"{g}={o}" for g, o in CASES])
def test_builds_and_clone_round_trips(group, name):
    node = _config(group, name)
    check_target(group, node)            # what plan runs
    obj = _build(_instantiated(node))
    assert isinstance(obj, BaseEstimator), f"{type(obj).__name__} is not a BaseEstimator"
    params = obj.get_params(deep=False)
    assert {k for k in node if not k.startswith("_")} <= set(params)
    twin = clone(obj)
    assert type(twin) is type(obj)
    assert repr(sorted(twin.get_params(deep=False).items())) == repr(sorted(params.items()))


@pytest.mark.parametrize("group,name", CASES, ids=[f"{g}={o}" for g, o in CASES])
def test_bad_value_of_each_parameter_is_rejected_naming_it(group, name):
    node = _config(group, name)
    cls = _import_target(node["_target_"], group)
    if not isinstance(cls, type):
        pytest.skip(f"{node['_target_']} is a factory function; its parts are components with their own tests")
    constraints = getattr(cls, "_parameter_constraints", None)
    assert isinstance(constraints, dict) and constraints, f"{cls.__name__} declares no constraints"
    checked = 0
    for k, cons in constraints.items():
        bad = _invalid(cons)
        if bad is None:
            continue
        with pytest.raises(ConfigError, match=rf"^{group}\.{k}: .*'{k}'"):
            check_target(group, {**node, k: bad})
        if group != "learner":  # scikit-learn estimators check in fit; ours when built, or
            # (a controller, whose __init__ only stores) by check_params(), which attach() and
            # the planner call
            with pytest.raises((ValueError, TypeError), match=k):
                built = _build({**node, k: bad})
                getattr(built, "check_params", lambda: None)()
        checked += 1
    assert checked, "no parameter could be given a bad value"


PLANTS = [o for g, o in CASES if g == "plant"]


@pytest.mark.parametrize("name", PLANTS)
def test_plants_step_warning_free_and_deterministic(name):
    plant = _build(_config("plant", name))
    lo, hi = plant.activation_bounds()
    assert len(lo) == len(plant.muscles) and np.all(lo < hi)
    u = lo + 0.4 * (hi - lo)
    if plant.timestep > 0:   # dynamic plants: step from the initial state, twice
        runs = []
        for _ in range(2):
            plant.reset()
            plant.step(u, 0.03)   # MJCF plants raise on any MuJoCo warning
            runs.append(np.array(plant.config()))
        assert np.all(np.isfinite(runs[0]))
        np.testing.assert_array_equal(runs[0], runs[1])
    q1, ok1, _ = plant.settle(u)
    q2, ok2, _ = plant.settle(u)
    assert ok1 and np.all(np.isfinite(q1))
    np.testing.assert_array_equal(q1, q2)


@pytest.mark.parametrize("group,name", CASES, ids=[f"{g}={o}" for g, o in CASES])
def test_init_only_stores_its_parameters(group, name):
    """scikit-learn's rule for every kind: ``__init__`` stores its arguments and nothing else —
    no check, no file read, no model compiled (plants and tasks build on first use or
    ``check_params()``); a bad value is accepted by the constructor and refused on use."""
    node = _config(group, name)
    cls = _import_target(node["_target_"], group)
    if not isinstance(cls, type):
        pytest.skip(f"{node['_target_']} is a factory function")
    if not cls.__module__.startswith("motorlab."):
        pytest.skip(f"{cls.__module__}.{cls.__name__} is scikit-learn's (its own tests hold it)")
    obj = _build(_instantiated(node))
    assert set(vars(obj)) == set(obj.get_params(deep=False)), \
        f"{cls.__name__}.__init__ sets {sorted(set(vars(obj)) - set(obj.get_params(deep=False)))}"
    constraints = getattr(cls, "_parameter_constraints", {})
    for k, cons in constraints.items():
        bad = _invalid(cons)
        if bad is not None and k in obj.get_params(deep=False):
            _build({**node, k: bad})     # stored, not checked: no exception here
            break


def test_set_params_drops_what_was_built():
    from motorlab.plants.toy import ToyPlant

    plant = ToyPlant(dim=2, n_muscles=4)
    assert len(plant.muscles) == 4          # first use builds
    plant.set_params(n_muscles=3)
    assert len(plant.muscles) == 3 and plant.B.shape == (2, 3)   # rebuilt from the new value
    plant.set_params(n_muscles=0)
    with pytest.raises(ValueError, match="n_muscles"):
        plant.muscles
    assert set(vars(plant)) == set(plant.get_params())   # a failed build leaves nothing behind


@pytest.mark.parametrize("name", PLANTS)
def test_state_set_before_first_use_survives_the_build(name):
    """Regression: ``set_state`` on a new (unbuilt) toy plant wrote the state, and the build that
    the next read triggered reset it (Algorithm 2 then probed from rest, not from the state given).
    Every plant option: a state set before first use is the state the plant then holds."""
    node = _config("plant", name)
    donor = _build(node)
    donor.reset()
    s = np.array(donor.get_state(), dtype=float)
    lo, hi = donor.activation_bounds()
    if donor.timestep > 0:
        donor.step(lo + 0.4 * (hi - lo), 0.01)      # a state that is not the initial one
        s = np.array(donor.get_state(), dtype=float)
    else:                                           # quasistatic: a displaced pose
        s = s + 1e-3
        donor.set_state(s)
    plant = _build(node)                            # new, not built
    plant.set_state(s)
    np.testing.assert_array_equal(plant.get_state(), s)
    np.testing.assert_array_equal(plant.config(), donor.config())
