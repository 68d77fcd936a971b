"""Items 2, 3 and 5 of issue 13: any sweeper (Optuna), sweeps in plan/key/export, readable output."""
from __future__ import annotations

import importlib.util
import json

import pandas as pd
import pytest

from tests.cli.conftest import ml
from tests.helpers import executions

SWEEP = ["-m", "experiment=toy", "learner=knn,rf"]


@pytest.mark.parametrize("full", [
    pytest.param(False, id="quick"),   # plan and key of the sweep (no stage runs)
    pytest.param(True, id="full", marks=[pytest.mark.slow, pytest.mark.full]),   # and run, export, import, plan of the pack
])
def test_plan_key_export_cover_every_job_of_a_sweep(ws, tmp_path, full):
    store, counter, cwd, env = ws
    p = ml("plan", "--json", *SWEEP, env=env, cwd=cwd)
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout)
    names = [s["stage"] for s in out["stages"]]
    for shared in ("train_design", "train_data", "test_targets"):
        assert names.count(shared) == 1, names          # shared stages once
    assert names.count("predictor") == 2 and names.count("report") == 2
    assert [j["overrides"] for j in out["jobs"]] == [["experiment=toy", "learner=knn"],
                                                     ["experiment=toy", "learner=rf"]]
    assert {tuple(s["jobs"]) for s in out["stages"] if s["stage"] == "train_data"} == {(0, 1)}
    single = ml("key", "experiment=toy", "learner=knn", env=env, cwd=cwd).stdout.strip()
    k1 = ml("key", *SWEEP, env=env, cwd=cwd).stdout.strip()
    k2 = ml("key", "-m", "experiment=toy", "learner=knn,rf", "seed=0", env=env, cwd=cwd).stdout.strip()
    k3 = ml("key", "-m", "experiment=toy", "learner=knn,mlp", env=env, cwd=cwd).stdout.strip()
    assert len(k1) == 64 and k1 != single and k1 == k2 and k1 != k3
    if not full:
        return
    p = ml("run", *SWEEP, env=env, cwd=cwd)
    assert p.returncode == 0, p.stderr
    pack = tmp_path / "sweep.tgz"
    p = ml("export", *SWEEP, "--to", str(pack), env=env, cwd=cwd)
    assert p.returncode == 0 and "not in the store" not in p.stdout, p.stdout + p.stderr
    # a fresh store with only the pack: the whole sweep is cached
    env2 = dict(env, MOTORLAB_STORE=str(tmp_path / "store2"))
    assert ml("import", str(pack), env=env2, cwd=cwd).returncode == 0
    out = json.loads(ml("plan", "--json", *SWEEP, env=env2, cwd=cwd).stdout)
    assert len(out["stages"]) == 11 and all(s["status"] == "cached" for s in out["stages"]), out


def test_sweep_table_columns_are_numeric():
    from motorlab.pipeline.results.records import sweep_table

    recs = [{"job": i, "overrides": [f"learner.n_neighbors={k}", f"learner.segment_width={w}", "learner=lsh",
                                     f"plant.nan_above={n}"], "status": "ok", "metrics": {"error_cm": 0.1 * i}}
            for i, (k, w, n) in enumerate([(1, "0.005", "null"), (4, "1e-3", "0.5")])]
    df = sweep_table(recs)
    assert df["learner.n_neighbors"].tolist() == [1, 4] and df["learner.n_neighbors"].dtype.kind == "i"
    assert df["learner.segment_width"].tolist() == [0.005, 0.001] and df["learner.segment_width"].dtype.kind == "f"
    assert df["plant.nan_above"].isna().tolist() == [True, False]
    recs[0]["overrides"][2] = "learner=knn"   # a group option stays a string column
    recs[1]["overrides"][2] = "learner=rf"
    assert sweep_table(recs)["learner"].tolist() == ["knn", "rf"]


optuna = pytest.mark.skipif(importlib.util.find_spec("hydra_plugins.hydra_optuna_sweeper") is None,
                            reason="needs the [optuna] extra (hydra-optuna-sweeper)")
STUDY = ["-m", "experiment=toy", "hydra/sweeper=optuna", "hydra.sweeper.n_jobs=2", "hydra.sweeper.sampler.seed=7",
         "objective=error_cm", "learner.n_neighbors=int(interval(1,12))", "learner.weights=choice(uniform,distance)"]


@optuna
@pytest.mark.parametrize("trials", [pytest.param(3, id="quick"),   # one batch of two trials and one of one
                                    pytest.param(6, id="full", marks=[pytest.mark.slow, pytest.mark.full])])
def test_optuna_study_is_cached_and_tabled(ws, trials):
    store, counter, cwd, env = ws
    study = [*STUDY, f"hydra.sweeper.n_trials={trials}"]
    p = ml("run", *study, env=env, cwd=cwd)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr
    ran = executions(counter)
    assert [n for n, _ in ran].count("train_data") == 1      # trials share upstream artifacts
    assert p.stdout.strip().splitlines()[-1].startswith("sweep table: ")
    assert "Best value" in p.stdout and f"job {trials}/{trials}" in p.stdout
    tables = sorted(cwd.glob("multirun/[0-9]*/*/report/toy.csv"))
    assert len(tables) == 1
    df = pd.read_csv(tables[0])
    assert len(df) == trials and (df["status"] == "ok").all()
    assert df["learner.n_neighbors"].dtype.kind == "i" and df["learner.n_neighbors"].between(1, 12).all()
    assert set(df["learner.weights"]) <= {"uniform", "distance"}
    assert df["error_cm"].dtype.kind == "f"
    # the same study with the same seed: every trial is a cache hit, nothing is computed
    n = len(ran)
    p = ml("run", *study, env=env, cwd=cwd)
    assert p.returncode == 0, p.stderr
    assert len(executions(counter)) == n
    tables = sorted(cwd.glob("multirun/[0-9]*/*/report/toy.csv"))
    assert len(tables) == 2
    again = pd.read_csv(tables[1])
    pd.testing.assert_frame_equal(df.drop(columns=[c for c in df if "time" in c]),
                                  again.drop(columns=[c for c in again if "time" in c]))


@optuna
def test_optuna_trials_are_prevalidated(ws):
    store, counter, cwd, env = ws
    p = ml("run", "-m", "experiment=toy", "hydra/sweeper=optuna", "objective=error_cm",
           "learner.n_neighbourz=int(interval(1,12))", env=env, cwd=cwd)
    assert p.returncode == 2 and "n_neighbourz" in p.stderr and "Traceback" not in p.stderr, p.stderr
    p = ml("run", "-m", "experiment=toy", "hydra/sweeper=optuna", "objective=error_cm",
           "learner.n_neighbors=int(interval(-5,-1))", env=env, cwd=cwd)
    assert p.returncode == 2 and "n_neighbors" in p.stderr, p.stderr
    assert executions(counter) == [] and not (cwd / "multirun").exists()
    p = ml("run", "-m", "experiment=toy", "learner.n_neighbors=interval(1,3)", env=env, cwd=cwd)
    assert p.returncode == 2 and "hydra/sweeper=optuna" in p.stderr, p.stderr
    p = ml("run", "experiment=toy", "objective=3", env=env, cwd=cwd)
    assert p.returncode == 2 and "objective" in p.stderr


def test_progress_lines_quiet_and_last_line(ws):
    store, counter, cwd, env = ws
    env = dict(env, MOTORLAB_PROGRESS="lines")
    p = ml("run", "experiment=toy", env=env, cwd=cwd)
    assert p.returncode == 0, p.stderr
    out = p.stdout + p.stderr
    assert "\r" not in out
    assert "stage 1/8 train_design, 0 cached, ETA" in out and "stage 8/8 report" in out
    assert p.stdout.strip().splitlines()[-1].startswith("report: ")
    p = ml("run", "-q", "experiment=toy", "learner=rf", env=env, cwd=cwd)
    assert p.returncode == 0, p.stderr
    lines = (p.stdout + p.stderr).strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("report: "), lines
    p = ml("run", "-m", "experiment=toy", "learner.n_neighbors=2,3", env=env, cwd=cwd)
    assert p.returncode == 0
    assert "job 1/2" in p.stdout and "job 2/2" in p.stdout and "5 cached" in p.stdout
    assert p.stdout.strip().splitlines()[-1].startswith("sweep table: ")
