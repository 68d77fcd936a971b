"""End-to-end behaviour of `motorlab run/plan` on the toy experiment (real processes, real files)."""
from __future__ import annotations

import json

import pandas as pd
import pytest

from tests.helpers import env_for, executions, motorlab, plan


@pytest.fixture()
def ws(tmp_path):
    store, counter, cwd = tmp_path / "store", tmp_path / "counter", tmp_path / "cwd"
    cwd.mkdir()
    return store, counter, cwd, env_for(store, counter)


def test_run_then_everything_cached(ws):
    store, counter, cwd, env = ws
    motorlab("run", "experiment=toy", env=env, cwd=cwd)
    ran = [s for s, _ in executions(counter)]
    assert {"train_design", "train_data", "test_targets", "predictor", "reaching", "report"} <= set(ran)
    csvs = list(cwd.glob("outputs/*/*/report/toy.csv"))
    assert len(csvs) == 1
    df = pd.read_csv(csvs[0])
    assert len(df) == 1 and df["error_cm"].iloc[0] >= 0
    stages = plan("experiment=toy", env=env, cwd=cwd)
    assert stages and all(s["status"] == "cached" for s in stages.values()), stages
    # a rerun executes nothing
    n = len(executions(counter))
    motorlab("run", "experiment=toy", env=env, cwd=cwd)
    assert len(executions(counter)) == n


def test_swapping_learner_keeps_simulation(ws):
    store, counter, cwd, env = ws
    motorlab("run", "experiment=toy", env=env, cwd=cwd)
    st = plan("experiment=toy", "learner=rf", env=env, cwd=cwd)
    for s in ("train_design", "train_data", "test_targets"):
        assert st[s]["status"] == "cached", st[s]
    for s in ("predictor", "reaching", "report"):
        assert st[s]["status"] == "run", st[s]
    assert "config learner" in st["predictor"]["reason"]
    assert "input" in st["reaching"]["reason"]
    # plan --json prints JSON and nothing else on stdout
    p = motorlab("plan", "--json", "experiment=toy", env=env, cwd=cwd)
    assert set(json.loads(p.stdout)) == {"stages"}


def test_changing_a_parameter_names_it(ws):
    store, counter, cwd, env = ws
    motorlab("run", "experiment=toy", "learner=rf", env=env, cwd=cwd)
    st = plan("experiment=toy", "learner=rf", "learner.n_estimators=7", env=env, cwd=cwd)
    assert st["predictor"]["reason"] == "config learner.n_estimators"
    assert st["train_data"]["status"] == "cached"


@pytest.mark.parametrize("bad, word", [("+typo=1", "typo"), ("seed=abc", "seed"),
                                       ("learner.n_neighbors=-3", "n_neighbors"),
                                       ("plant.damping=-1", "damping")])
def test_bad_config_rejected_before_anything_is_written(ws, bad, word):
    store, counter, cwd, env = ws
    p = motorlab("run", "experiment=toy", bad, env=env, cwd=cwd, check=False)
    assert p.returncode != 0
    assert word in p.stderr
    assert len(p.stderr.strip().splitlines()) <= 2, p.stderr
    assert not store.exists() or not any(store.rglob("*.json"))
    assert not (cwd / "outputs").exists() and not (cwd / "multirun").exists()


def test_multirun_shares_upstream_and_tables(ws):
    store, counter, cwd, env = ws
    motorlab("run", "-m", "experiment=toy", "learner=knn,rf", "hydra/launcher=joblib",
             "hydra.launcher.n_jobs=2", env=env, cwd=cwd)
    ran = executions(counter)
    for s in ("train_design", "train_data", "test_targets"):
        assert sum(1 for n, _ in ran if n == s) == 1, ran
    assert sum(1 for n, _ in ran if n == "predictor") == 2
    tables = list(cwd.glob("multirun/[0-9]*/*/report/toy.csv"))
    assert len(tables) == 1
    df = pd.read_csv(tables[0])
    assert len(df) == 2 and set(df["learner"]) == {"knn", "rf"} and "error_cm" in df
    assert (df["status"] == "ok").all()
    # the sweep table can be rebuilt from the store
    sweep_id = tables[0].parent.parent.name
    p = motorlab("show", "--sweep", sweep_id, env=env, cwd=cwd)
    assert "knn" in p.stdout and "rf" in p.stdout


def test_failed_job_in_sweep_is_named(ws):
    store, counter, cwd, env = ws
    p = motorlab("run", "-m", "experiment=toy", "plant.nan_above=null,0.5", env=env, cwd=cwd, check=False)
    assert p.returncode != 0
    assert "nan_above=0.5" in p.stderr
    tables = list(cwd.glob("multirun/[0-9]*/*/report/toy.csv"))
    assert len(tables) == 1
    df = pd.read_csv(tables[0])
    assert sorted(df["status"]) == ["failed", "ok"]
    # the failing simulate stage was not cached: one train_data entry (the good job's) in the store
    from motorlab.pipeline.store.store import Store

    s = Store(store)
    stages = [s.manifest(k)["stage"] for k in s.keys()]
    assert stages.count("train_data") == 1
