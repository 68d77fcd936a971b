"""logger=mlflow (issue 16): jobs logged to a real local MLflow store (SQLite), a sweep as a parent
run with nested children; the logged metrics equal the report table's."""
from __future__ import annotations

import json

import pandas as pd
import pytest

from tests.helpers import env_for, motorlab

mlflow = pytest.importorskip("mlflow")
SMALL = ["experiment=toy", "scale.n_train=200", "scale.n_test=10"]


@pytest.fixture(scope="module")
def tracked(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("mlflow")
    cwd = tmp / "cwd"
    cwd.mkdir()
    env = env_for(tmp / "store")
    motorlab("run", *SMALL, "logger=mlflow", env=env, cwd=cwd)  # default tracking_uri: ./mlflow.db
    single = (cwd / "outputs" / "latest").resolve()
    uri = f"sqlite:///{tmp / 'elsewhere' / 'sweeps.db'}"
    (tmp / "elsewhere").mkdir()
    motorlab("run", "-m", *SMALL, "logger=mlflow", f"logger.tracking_uri={uri}", "learner.n_neighbors=1,2,3",
             env=env, cwd=cwd)
    sweep = (cwd / "multirun" / "latest").resolve()
    return {"cwd": cwd, "single": single, "sweep": sweep, "sweep_uri": uri}


def test_single_run_logged_with_table_metrics_params_tags_artifacts(tracked):
    from mlflow.tracking import MlflowClient

    cwd, run_dir = tracked["cwd"], tracked["single"]
    assert (cwd / "mlflow.db").is_file()  # MLflow's local default, in the working directory
    client = MlflowClient(tracking_uri=f"sqlite:///{cwd / 'mlflow.db'}")
    exp = client.get_experiment_by_name("toy")
    (run,) = client.search_runs([exp.experiment_id])
    table = pd.read_csv(run_dir / "report" / "toy.csv")
    expected = {c: float(table[c].iloc[0]) for c in table.columns if pd.api.types.is_numeric_dtype(table[c])
                and not pd.api.types.is_bool_dtype(table[c])}
    assert expected and {k: run.data.metrics[k] for k in expected} == expected
    assert run.data.params["scale.n_train"] == "200" and run.data.params["experiment"] == "toy"
    job = json.loads((run_dir / "job.json").read_text())
    assert {k: run.data.tags[f"motorlab.key.{k}"] for k in job["keys"]} == job["keys"]
    assert run.info.status == "FINISHED" and run.data.tags["motorlab.status"] == "ok"
    # issue 27: the composed config as params (not only the overrides), git and platform as tags
    assert run.data.params["learner.n_neighbors"] == str(job["provenance"]["config"]["learner"]["n_neighbors"])
    assert run.data.params["plant._target_"] == "motorlab.plants.toy.ToyPlant"
    assert len(run.data.tags["motorlab.git.motorlab.commit"]) == 40
    assert run.data.tags["motorlab.git.motorlab.dirty"] in ("true", "false")
    assert run.data.tags["motorlab.python"] and run.data.tags["motorlab.scale"] == "quick"
    arts = {a.path for a in client.list_artifacts(run.info.run_id, "report")}
    assert {"report/toy.csv", "report/toy.parquet", "report/provenance.json"} <= arts


def test_sweep_is_a_parent_with_nested_children(tracked):
    from mlflow.tracking import MlflowClient

    client = MlflowClient(tracking_uri=tracked["sweep_uri"])
    exp = client.get_experiment_by_name("toy")
    runs = client.search_runs([exp.experiment_id])
    parents = [r for r in runs if "mlflow.parentRunId" not in r.data.tags]
    assert len(parents) == 1 and parents[0].info.run_name == tracked["sweep"].name
    kids = [r for r in runs if r.data.tags.get("mlflow.parentRunId") == parents[0].info.run_id]
    assert len(kids) == 3 and parents[0].info.status == "FINISHED"
    sweep_tab = pd.read_csv(tracked["sweep"] / "report" / "toy.csv")
    by_k = {int(r.data.params["learner.n_neighbors"]): r for r in kids}
    for _, row in sweep_tab.iterrows():
        k = int(row["learner.n_neighbors"])
        assert by_k[k].data.metrics["error_cm"] == float(row["error_cm"])


def test_multi_row_tables_become_labelled_metrics(tmp_path):
    from motorlab.pipeline.results.mlflow_logger import table_metrics

    df = pd.DataFrame({"k": [1, 4], "error_cm": [0.5, 0.25], "thesis_error_cm": [0.19, float("nan")],
                       "note": ["a", "b"]})
    (tmp_path / "report").mkdir()
    df.to_parquet(tmp_path / "report" / "t.parquet")
    assert table_metrics(tmp_path / "report", "t") == {"k_1/error_cm": 0.5, "k_4/error_cm": 0.25,
                                                       "k_1/thesis_error_cm": 0.19}
