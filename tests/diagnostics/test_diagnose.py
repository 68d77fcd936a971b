"""Issue 18 items 2-3: workspace diagnostics that warn (and fail under diagnostics.strict), and
design.high=auto, on the repo's test models (tests/models/)."""
from __future__ import annotations

import logging
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from motorlab.stages import design
from motorlab.stages.diagnose import DegenerateDesign, excursions, workspace

ROOT = Path(__file__).resolve().parents[2]
ARM = ROOT / "tests" / "models" / "arm2_muscles.xml"


@pytest.fixture(scope="module")
def strong_arm(tmp_path_factory) -> Path:
    """tests/models/arm2_muscles.xml with 30x stronger muscles: every equilibrium of the full
    activation range rests on a joint limit (the issue's third-party finger, in small)."""
    text = re.sub(r'force="(\d+)"', lambda m: f'force="{int(m.group(1)) * 30}"', ARM.read_text())
    f = tmp_path_factory.mktemp("models") / "strong_arm.xml"
    f.write_text(text)
    return f


def _build(tmp_path, monkeypatch, *overrides):
    monkeypatch.setenv("MOTORLAB_STORE", str(tmp_path / "store"))
    from motorlab.pipeline.cli.app import build, compose, to_plain

    ov = list(overrides)
    plain = to_plain(compose(ov))
    graph, engine, targets = build(plain, ov)
    return plain, graph, engine, targets


def _ov(model: Path, *extra: str) -> list[str]:
    return ["experiment=toy", "plant=mjcf", f"plant.model={model}", "plant.site=hand",
            "design=grid", "scale.n_train=300", "scale.n_test=20", *extra]


# -- the stage on its own ----------------------------------------------------------------------
def test_summary_numbers_on_synthetic_data():
    rng = np.random.default_rng(0)
    u = rng.random((400, 3))
    q = np.zeros((400, 3))
    q[:, 0] = 0.1 * u[:, 0]            # actuator 0 moves the site 10 cm along x
    q[:, 1] = 0.02 * u[:, 1]           # actuator 1: 2 cm along y; actuator 2: nothing
    conv = np.ones(400, dtype=bool)
    conv[:20] = False
    reason = np.where(conv, 0, 1).astype(np.int8)
    reason[:5] = 2
    lim = np.zeros(400, dtype=bool)
    lim[100:130] = True
    out = workspace(data={"u": u, "q": q, "converged": conv, "reason": reason, "at_limit": lim})
    s = out["summary"]
    assert s["fraction_settled"] == pytest.approx(380 / 400)
    assert s["fraction_at_limit"] == pytest.approx(30 / 380)
    assert s["unsettled"] == {"moving": 15, "oscillating": 5, "unstable": 0}
    assert s["no_effect"] == ["u2"] and not out["degenerate"] and out["warning"] == ""
    exc = excursions(u[conv], q[conv])
    assert exc[0] == pytest.approx(0.08, rel=0.1) and exc[1] == pytest.approx(0.016, rel=0.15) and exc[2] < 0.1 * exc[1]
    assert s["thickness_cm"] == pytest.approx(0.0, abs=1e-9)            # planar
    assert s["extent_cm"] == pytest.approx(9.0, rel=0.05)                # 5-95 % of 10 cm
    assert set(out["table"].columns) == {"quantity", "value"}


@pytest.mark.parametrize("settled,at_limit,degenerate,words", [
    (1.0, 0.51, True, ["51 % of the", "design.high=auto"]),
    (1.0, 0.49, False, []),
    (0.89, 0.0, True, ["only 89 %", "plant.max_time"]),
    (0.91, 0.0, False, []),
])
def test_thresholds(settled, at_limit, degenerate, words):
    n = 1000
    conv = np.arange(n) < round(settled * n)
    lim = np.zeros(n, dtype=bool)
    lim[: round(at_limit * conv.sum())] = True
    u = np.random.default_rng(0).random((n, 2))
    out = workspace(data={"u": u, "q": np.c_[u, u[:, :1]], "converged": conv, "at_limit": lim})
    assert out["degenerate"] is degenerate
    assert all(w in out["warning"] for w in words) and "\n" not in out["warning"]


# -- through the runner: one warning line, cached too; strict fails ------------------------------
def test_degenerate_design_warns_also_when_cached_and_fails_under_strict(tmp_path, monkeypatch, caplog,
                                                                         strong_arm):
    from motorlab.pipeline.cli.app import check_diagnostics

    plain, graph, engine, targets = _build(tmp_path, monkeypatch, *_ov(strong_arm))
    with caplog.at_level(logging.WARNING, logger="motorlab"):
        lines = check_diagnostics(engine, graph, targets, plain)
    assert len(lines) == 1 and "rest on a joint limit" in lines[0] and "design.high=auto" in lines[0]
    warned = [r for r in caplog.records if r.levelno == logging.WARNING and "degenerate design" in r.getMessage()]
    assert len(warned) == 1
    d = engine.load("diagnose")["summary"]
    assert d["fraction_at_limit"] > 0.5 and d["degenerate"]
    # a second run: the diagnose stage is cached (nothing executes) and the line is printed again
    plain, graph, engine2, targets = _build(tmp_path, monkeypatch, *_ov(strong_arm))
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="motorlab"):
        assert check_diagnostics(engine2, graph, targets, plain) == lines
    assert engine2.executed == [] and any("degenerate design" in r.getMessage() for r in caplog.records)
    # strict: an error, one line
    plain, graph, engine3, targets = _build(tmp_path, monkeypatch, *_ov(strong_arm, "diagnostics.strict=true"))
    with pytest.raises(DegenerateDesign) as e:
        check_diagnostics(engine3, graph, targets, plain)
    assert "\n" not in str(e.value) and "joint limit" in str(e.value)


def test_sound_design_does_not_warn(tmp_path, monkeypatch):
    from motorlab.pipeline.cli.app import check_diagnostics

    plain, graph, engine, targets = _build(
        tmp_path, monkeypatch, *_ov(ARM, "plant.keyframe=mid", "plant.speed_tol=2e-3", "diagnostics.strict=true"))
    assert check_diagnostics(engine, graph, targets, plain) == []
    s = engine.load("diagnose")["summary"]
    assert s["fraction_at_limit"] <= 0.5 and s["fraction_settled"] >= 0.9


def test_diagnostics_go_into_the_report_not_into_the_table(tmp_path, monkeypatch, strong_arm):
    plain, graph, engine, targets = _build(tmp_path, monkeypatch, *_ov(strong_arm))
    rep = engine.run(targets)["report"]
    assert "table_diagnostics" in rep and any("joint limit" in n for n in rep["notes"])
    assert "fraction_at_limit" not in rep["table"].columns


@pytest.mark.slow
def test_cli_strict_exit_code_and_one_line(tmp_path, strong_arm):
    env = {**os.environ, "MOTORLAB_STORE": str(tmp_path / "store"), "MPLBACKEND": "Agg"}
    cmd = [sys.executable, "-m", "motorlab.pipeline", "run", "-q", *_ov(strong_arm),
           f"hydra.run.dir={tmp_path / 'out'}"]
    r = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert sum("degenerate design" in ln for ln in (r.stdout + r.stderr).splitlines()) == 1
    r = subprocess.run(cmd + ["diagnostics.strict=true"], cwd=ROOT, env=env, capture_output=True, text=True)
    assert r.returncode == 1
    errs = [ln for ln in r.stderr.splitlines() if "degenerate design" in ln]
    assert len(errs) == 1 and errs[0].startswith("motorlab: error: DegenerateDesign")


# -- design.high: auto ---------------------------------------------------------------------------
def test_auto_brings_the_at_limit_fraction_under_the_target(tmp_path, monkeypatch, strong_arm):
    target = 0.2
    plain, graph, engine, targets = _build(tmp_path, monkeypatch, *_ov(strong_arm, "design.high=auto"))
    out = engine.run(["diagnose", "design_range"])
    r, s = out["design_range"], out["diagnose"]["summary"]
    assert r["info"]["auto"] and r["info"]["reached"] and r["info"]["at_limit"] <= target
    assert r["info"]["target"] == target and r["info"]["evaluations"] <= 1 + 6 + 6 * 4
    assert np.all(r["high"] > r["low"]) and np.all(r["high"] <= 1.0) and r["high"].min() < 1.0
    assert s["fraction_at_limit"] < target and not s["degenerate"]
    assert s["design_high"] == r["high"].tolist() and s["design_auto"]["at_limit"] <= target
    rep = engine.run(["report"])["report"]
    tab = rep["table_diagnostics"].set_index("quantity")["value"]
    assert "design range high (auto)" in tab.index


def test_auto_target_is_respected(tmp_path, monkeypatch, strong_arm):
    from motorlab.plants.mjcf import MjcfPlant

    p = MjcfPlant(model=str(strong_arm), site="hand")
    lo = design.ranges(plant=p, design={"kind": "lhs", "high": "auto", "auto_target": 0.05, "auto_pilot": 32},
                       rng=np.random.default_rng(0))
    hi = design.ranges(plant=p, design={"kind": "lhs", "high": "auto", "auto_target": 0.6, "auto_pilot": 32},
                       rng=np.random.default_rng(0))
    assert lo["info"]["at_limit"] <= 0.05 and hi["info"]["at_limit"] <= 0.6
    assert lo["info"]["pilot"] == 32
    assert lo["high"].sum() < hi["high"].sum()   # a looser target allows a larger box


def test_auto_keeps_the_ctrlrange_when_it_is_fine():
    from motorlab.plants.mjcf import MjcfPlant

    p = MjcfPlant(model=str(ARM), site="hand", keyframe="mid", speed_tol=2e-3)
    r = design.ranges(plant=p, design={"kind": "grid", "high": "auto"}, rng=np.random.default_rng(0))
    assert r["high"].tolist() == [1.0] * 6 and r["info"]["evaluations"] == 1


@pytest.mark.parametrize("info,words,not_words", [
    # auto ran and reached nothing (MyoFinger): do not suggest auto or a smaller box again
    ({"auto": True, "reached": False, "target": 0.2, "at_limit": 1.0, "pilot": 64},
     ["no upper bound keeps the pilot under design.auto_target=0.2", "design.low"], ["design.high=auto"]),
    # auto passed on its pilot but the full design does not: a stricter target / larger pilot
    ({"auto": True, "reached": True, "target": 0.2, "at_limit": 0.1, "pilot": 64},
     ["a lower design.auto_target (now 0.2)", "design.auto_pilot (now 64)"], ["design.high=auto"]),
    ({"auto": False}, ["design.high=auto or design.high=["], []),
])
def test_the_fix_named_depends_on_whether_auto_already_ran(info, words, not_words):
    n = 200
    u = np.random.default_rng(0).random((n, 2)) * 0.5
    out = workspace(data={"u": u, "q": np.c_[u, u[:, :1]], "converged": np.ones(n, dtype=bool),
                          "at_limit": np.ones(n, dtype=bool)},
                    bounds={"low": [0.0, 0.0], "high": [0.5, 0.5], "info": {"actuators": ["a", "b"], **info}})
    assert out["degenerate"]
    assert all(w in out["warning"] for w in words), out["warning"]
    assert not any(w in out["warning"] for w in not_words), out["warning"]


def test_oscillating_samples_suggest_a_longer_cap_first():
    """MyoElbow: most unsettled rows were a slowly decaying swing cut off by the 3 s cap."""
    n = 100
    conv = np.arange(n) < 50
    reason = np.where(conv, 0, 2).astype(np.int8)          # all unsettled ones oscillating
    u = np.random.default_rng(0).random((n, 2))
    out = workspace(data={"u": u, "q": np.c_[u, u[:, :1]], "converged": conv, "reason": reason,
                          "at_limit": np.zeros(n, dtype=bool)})
    w = out["warning"]
    assert w.index("plant.max_time") < w.index("more damping"), w
