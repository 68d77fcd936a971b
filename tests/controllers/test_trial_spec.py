"""The trial spec's form, checked without a task (stages/trial_spec.py): what the plan refuses
and what it lets through, the same rules trial_task applies at run time."""
from __future__ import annotations

import pytest

from motorlab.stages.trial_spec import TRIAL_FIELDS, check_trial_spec


@pytest.mark.parametrize("spec", [
    None, 0.5, 1, {"laps": 1.0}, {"radius_scale": 0.9, "direction": -1, "phase": 1.0},
    {"centre_shift": 0.1}, {"centre_shift": [0.1, -0.2]},
    [{"laps": 1.0, "radius_scale": 0.9}, {"laps": 1.0, "radius_scale": 1.1}], [0.5, {"laps": 1.0}],
])
def test_good_specs_pass(spec):
    check_trial_spec(spec)


@pytest.mark.parametrize("spec, match", [
    ("half", "not allowed"), (True, "not allowed"), (0, r"trial\.laps"), (-0.5, r"trial\.laps"),
    (float("nan"), "not allowed"), ({"lap": 1}, "unknown field"), ({"radius_scale": 0}, "radius_scale"),
    ({"direction": 0}, "direction"), ({"direction": True}, "direction"),
    ({"centre_shift": [1, 2, 3]}, "centre_shift"), ({"centre_shift": "x"}, "centre_shift"),
    ({"phase": "pi"}, "phase"), ([], "empty list"), ([[0.5]], "list inside"),
    ([0.5, {"laps": "x"}], r"trial\[1\]\.laps"),
])
def test_bad_specs_are_named(spec, match):
    with pytest.raises(ValueError, match=match):
        check_trial_spec(spec)


def test_trial_task_applies_the_same_form_check():
    from motorlab.stages.tracking import trial_task
    from motorlab.tasks import CircleTask

    ev = CircleTask(plane="q1q3", centre=[0.0, 0.0, 0.0], radius=0.01, period=1.0, hold=0.1)
    for bad in ({"phase": "pi"}, 0, {"laps": -1}):
        with pytest.raises(ValueError):
            trial_task(ev, bad)
    with pytest.raises(ValueError, match="not a list"):
        trial_task(ev, [0.5])
    assert set(TRIAL_FIELDS) == {"laps", "radius_scale", "centre_shift", "direction", "phase"}


def test_omegaconf_containers_are_specs_too():
    """A spec handed over as Hydra's containers (ListConfig / DictConfig) is checked as the
    plain list / dict it stands for."""
    from omegaconf import OmegaConf

    check_trial_spec(OmegaConf.create([{"laps": 1.0, "radius_scale": 0.9}, {"centre_shift": [0.1, 0.2]}]))
    with pytest.raises(ValueError, match=r"trial\[0\]\.direction"):
        check_trial_spec(OmegaConf.create([{"direction": 3}]))


def test_plan_checks_are_found_when_motorlab_is_an_installed_distribution(monkeypatch):
    """Regression (found on 2841af7 from a project outside the checkout, Motorlab installed from
    its wheel): an installed distribution's modules have no hashed source file
    (``locate.module_file`` is None), so the plan found no PLAN_CHECKS and let a bad trial spec
    through. The plan reads the installed module's file instead."""
    from motorlab.pipeline.config import precheck
    from motorlab.pipeline.engine import fingerprint

    monkeypatch.setattr(fingerprint, "module_file", lambda name: None)
    precheck._facts_of.cache_clear()
    try:
        checks = precheck.plan_checks_of("motorlab.stages.tracking.select_gains")
        ann = precheck.annotations_of("motorlab.stages.tracking.select_gains")
    finally:
        precheck._facts_of.cache_clear()
    assert checks == {"trial_laps": "motorlab.stages.trial_spec.check_trial_spec"}
    assert "trial_laps" in ann
