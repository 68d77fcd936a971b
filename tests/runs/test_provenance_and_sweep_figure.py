"""Issue 27: provenance a tracker would record (items 3) and a figure beside every sweep table
with one point per job (item 6) — one real toy sweep, read back from its files."""
from __future__ import annotations

import json

import pandas as pd
import pytest

from tests.helpers import env_for, motorlab

SMALL = ["experiment=toy", "scale.n_train=200", "scale.n_test=10"]


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("sweepfig")
    cwd = tmp / "cwd"
    cwd.mkdir()
    env = env_for(tmp / "store")
    motorlab("run", "-m", *SMALL, "learner.n_neighbors=1,2,4", "learner.weights=uniform,distance",
             "objective=error_cm", env=env, cwd=cwd)
    return (cwd / "multirun" / "latest").resolve(), env, cwd


def test_sweep_figure_has_one_point_per_job(sweep):
    from PIL import Image

    d, _, _ = sweep
    table = pd.read_csv(d / "report" / "toy.csv")
    assert len(table) == 6
    fig = d / "report" / "figures" / "toy_sweep.png"
    meta = json.loads(Image.open(fig).text["Description"])
    assert meta["metric"] == "error_cm"
    assert meta["points"] == {"learner.n_neighbors": 6, "learner.weights": 6, "history": 6}
    assert "figures/toy_sweep.png" in (d / "report" / "toy.md").read_text()
    assert "figures/toy_sweep.png" in (d / "report" / "index.html").read_text()


def test_provenance_fields(sweep):
    d, _, _ = sweep
    prov = json.loads((d / "0" / "report" / "provenance.json").read_text())
    git = prov["code"]["motorlab"]
    assert len(git["commit"]) == 40 and isinstance(git["dirty"], bool)   # this checkout is git
    assert prov["code"]["project"] is None                               # not inside a project
    assert prov["platform"]["python"].count(".") == 2 and prov["platform"]["platform"]
    assert prov["scale"] == "quick"
    assert prov["config"]["learner"]["n_neighbors"] == 1 and prov["config"]["scale"]["n_train"] == 200
    assert (d / "0" / "report" / "toy.md").read_text().startswith("*Scale: quick")   # scale on every page
    job = json.loads((d / "0" / "job.json").read_text())
    assert job["provenance"]["config"] == prov["config"]


def test_runs_shows_objective_and_metrics_and_compare_diffs_composed(sweep):
    d, env, cwd = sweep
    p = motorlab("runs", env=env, cwd=cwd)
    header, row = p.stdout.splitlines()[:2]
    assert "objective" in header and "metrics" in header
    best = pd.read_csv(d / "report" / "toy.csv")["error_cm"].min()
    assert f"{best:.4g}" in row
    p = motorlab("compare", str(d / "0"), str(d / "5"), env=env, cwd=cwd)
    assert "learner.n_neighbors" in p.stdout and "learner.weights" in p.stdout
    assert "scale.n_train" not in p.stdout      # equal in both: not a difference
