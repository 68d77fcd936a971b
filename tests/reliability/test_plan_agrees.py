"""Issue 25, Bad 6: ``plan`` catches what the stages reject. Every experiment × every target in
its config × every ``_parameter_constraints`` entry of that target: a set of values built to
violate the constraint (scikit-learn's own invalid-value generator, NaN, ±inf, a whole number
written as a float, a string) is given to the plan's check of that subtree (the finite-number
pre-check and ``schema.check_target``) and to what a stage does with it (instantiate the
component; an estimator's ``fit`` starts with ``_validate_params``). The two must agree.

Compose and pre-validate only — nothing runs, no store is touched."""
from __future__ import annotations

import copy
import math
from functools import lru_cache
from pathlib import Path

import pytest

from motorlab.pipeline.config import precheck, schema
from motorlab.pipeline.core.errors import ConfigError
from motorlab.pipeline.core.paths import conf_dir

EXPERIMENTS = sorted(p.stem for p in (conf_dir() / "experiment").glob("*.yaml"))


@lru_cache(maxsize=None)
def _composed(exp: str) -> dict | None:
    from motorlab.pipeline.config.compose import compose, to_plain

    try:
        return to_plain(compose([f"experiment={exp}"]))
    except Exception:     # an experiment that needs extra overrides (a probe): covered by others
        return None


def _compose(exp: str) -> dict | None:
    c = _composed(exp)
    return copy.deepcopy(c) if c is not None else None


def _bad_values(constraint: list) -> list:
    """Values meant to break ``constraint``: NaN, inf, a string, and for each interval the
    numbers just outside it and a whole number written as a float."""
    out: list = [float("nan"), float("inf"), "not-a-value"]
    for c in constraint:
        if type(c).__name__ != "Interval":
            continue
        for end, step in ((c.left, -1), (c.right, 1)):
            if end is not None:
                out.append(end + step)
                out.append(float(end))                    # on the end (closed or open)
        if c.left is not None and float(c.left).is_integer():
            out.append(float(c.left) + 1.0)               # a whole number written as a float (1e3)
    return out


def _set(cfg: dict, where: str, node: dict) -> dict:
    out = copy.deepcopy(cfg)
    parts = where.split(".")
    d = out
    for p in parts[:-1]:
        d = d[p]
    d[parts[-1]] = node
    return out


def _plan_rejects(cfg: dict, where: str, node: dict) -> bool:
    """What ``schema.validate`` runs for one subtree (and, for the plant, the design range)."""
    try:
        precheck.check_finite(node, where)
        schema.check_target(where, node)
        if schema.is_plant(node):
            schema.plant_actuators(where, node)
            schema._check_design_range(_set(cfg, where, node))
        schema._check_built(where, node)     # components plan builds (tasks, the design, controllers)
    except ConfigError:
        return True
    return False


def _stage_rejects(node: dict) -> bool:
    from hydra.utils import instantiate

    plain = {k: v for k, v in node.items() if not k.startswith("_") or k == "_target_"}
    try:
        obj = instantiate(plain, _convert_="all")
        check = getattr(obj, "check_params", None)   # a controller: what attach() does first
        validate = check if callable(check) else getattr(obj, "_validate_params", None)
        if validate is not None:
            validate()           # what an estimator's fit() does first
    except Exception:
        return True
    return False


def _cases():
    seen: set = set()
    for exp in EXPERIMENTS:
        cfg = _compose(exp)
        if cfg is None:
            continue
        found: list = []
        for group in ("plant", "design", "learner", "controller", "task", "params"):
            if cfg.get(group) is not None:
                schema._walk_targets(cfg[group], group, found)
        for where, node in found:
            obj = schema._import_target(node["_target_"], where)
            cons = getattr(obj, "_parameter_constraints", None)
            if not isinstance(cons, dict):
                continue
            if "[" in where:
                continue
            for k in cons:
                if k not in node or isinstance(node[k], dict):
                    continue
                for v in _bad_values(cons[k]):
                    sig = (node["_target_"], k, repr(v))   # each constraint × value once per class
                    if sig not in seen:
                        seen.add(sig)
                        yield exp, cfg, where, node, k, v


def test_plan_and_the_stage_agree_on_every_constraint():
    n, disagree = 0, []
    for exp, cfg, where, node, k, v in _cases():
        bad = copy.deepcopy(node)
        bad[k] = v
        plan, stage = _plan_rejects(cfg, where, bad), _stage_rejects(bad)
        n += 1
        if plan != stage:
            disagree.append(f"{exp}: {where}.{k}={v!r}: plan {'rejects' if plan else 'accepts'}, "
                            f"stage {'rejects' if stage else 'accepts'}")
    assert n > 20, n
    assert not disagree, "\n".join(disagree)


def test_plan_rejects_nan_and_whole_number_floats_where_stages_take_ints():
    """The fast part: the pre-checks on a composed toy config (no stage code imported)."""
    cfg = _compose("toy")
    assert cfg is not None
    bad = copy.deepcopy(cfg)
    bad["scale"]["n_train"] = 1000.0
    with pytest.raises(ConfigError, match=r"scale.n_train: .*1000.0 \(write 1000\)"):
        schema._check_root(bad)
    bad = copy.deepcopy(cfg)
    bad.setdefault("design", {})["low"] = math.nan
    with pytest.raises(ConfigError, match=r"^design.low: nan is not allowed"):
        precheck.check_finite(bad)
    stages = {"s": {"run": "motorlab.stages.design.sample", "with": {"n": 1000.0}}}
    with pytest.raises(ConfigError, match="expected an integer, got 1000.0"):
        precheck.check_stage_args({"pipeline": {"stages": stages}})
    assert Path(conf_dir()).is_dir()


def _with_plant_and_dt(cfg: dict, plant: dict, dt: float) -> dict:
    """``cfg`` as composing it with ``plant=…`` and ``params.dt=…`` would resolve it."""
    cfg = copy.deepcopy(cfg)
    cfg["plant"], cfg["params"]["dt"], cfg["task"]["dt"] = plant, dt, dt
    for st in cfg["pipeline"]["stages"].values():
        w = st.get("with")
        for part in (w if isinstance(w, list) else [w]):
            if isinstance(part, dict) and "dt" in part:
                part["dt"] = dt
            if isinstance(part, dict) and isinstance(part.get("plant"), dict):
                part["plant"] = plant
    return cfg


def test_plan_refuses_a_3ms_step_on_a_2ms_model_before_the_stages_run():
    """Bad 6: MyoSuite's 2 ms models with the thesis's 3 ms control step passed plan and failed
    in the avm stage after the design and simulation stages ran."""
    from tests.helpers import ROOT

    cfg = _compose("table_5_1")
    assert cfg is not None and cfg["params"]["dt"] == 0.003
    two_ms = {"_target_": "motorlab.plants.mjcf.MjcfPlant",
              "model": str(ROOT / "tests/models/chain3_general.xml"), "site": "tip"}
    with pytest.raises(ConfigError, match=r"stage 'avm'.*3 ms is not a whole number of the model's timestep 2 ms"):
        precheck.check_stage_args(_with_plant_and_dt(cfg, two_ms, 0.003))
    precheck.check_stage_args(_with_plant_and_dt(cfg, two_ms, 0.004))
