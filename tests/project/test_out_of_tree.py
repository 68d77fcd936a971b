"""Issue 14: a project outside this repository — its configs beside Motorlab's, its code in the
cache keys exactly like Motorlab's own, and keys that follow only what a stage reaches."""
from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from tests.helpers import env_for, executions, motorlab, plan
from tests.project.builder import edit, make_dist, make_project, with_path


def keys(p: dict[str, dict]) -> dict[str, str]:
    return {s: v["key"] for s, v in p.items()}


@pytest.fixture
def project(tmp_path: Path) -> Path:
    return make_project(tmp_path / "proj")


def test_project_options_sit_beside_motorlabs_and_run(project, tmp_path):
    """From a subdirectory of the project (so only [tool.motorlab] makes mylab importable): the
    project's experiment runs Motorlab's pipeline with its own plant, and Motorlab's experiment
    accepts the project's plant option."""
    env = env_for(tmp_path / "store", tmp_path / "counter")
    # four chunks: the simulate stage's worker processes import the project's plant too
    motorlab("run", "experiment=mytoy", "scale.chunk=500", env=env, cwd=project / "notebooks")
    ran = {s for s, _ in executions(tmp_path / "counter")}
    assert {"train_design", "train_data", "report", "train_data#chunk3"} <= ran, ran
    assert list((project / "notebooks" / "outputs").rglob("report/mytoy.csv"))
    mixed = plan("experiment=toy", "plant=mytoy", "scale.chunk=500", env=env, cwd=project / "notebooks")
    assert all(v["status"] == "cached" for v in mixed.values()), mixed


def test_a_bad_project_table_is_one_error_line(project, tmp_path):
    edit(project / "pyproject.toml", 'packages = ["mylab"]', 'packages = ["mylab"]\nstores = "x"')
    p = motorlab("plan", "experiment=mytoy", env=env_for(tmp_path / "store"), cwd=project, check=False)
    assert p.returncode == 2
    assert p.stderr.count("\n") == 1 and "unknown key 'stores' (allowed: config_dirs, packages, store)" in p.stderr


def test_default_store_comes_from_the_project(project, tmp_path):
    env = env_for(tmp_path / "unused")
    env.pop("MOTORLAB_STORE")
    motorlab("run", "experiment=mytoy", env=env, cwd=project / "notebooks")
    assert (project / "artifacts" / "manifests").is_dir() or any((project / "artifacts").iterdir())
    assert not (tmp_path / "unused").exists()


def test_editing_project_plant_code_invalidates_simulate_and_downstream_only(project, tmp_path):
    env = env_for(tmp_path / "store")
    motorlab("run", "experiment=mytoy", env=env, cwd=project)
    before = plan("experiment=mytoy", env=env, cwd=project)
    assert all(v["status"] == "cached" for v in before.values())

    # a comment, a docstring and formatting change nothing
    edit(project / "mylab" / "myplant.py", "def reset(self) -> None:", "def reset(self) -> None:  # a comment\n")
    edit(project / "mylab" / "myplant.py", '"""A tiny linear plant', '"""An edited docstring. A tiny linear plant')
    after_comment = plan("experiment=mytoy", env=env, cwd=project)
    assert after_comment == before

    # physics: every stage that reaches the plant, and what reads them, recompute; the design does not
    edit(project / "mylab" / "myplant.py", "self.K = self.stiffness * np.eye(dim)",
         "self.K = self.stiffness * 1.0001 * np.eye(dim)")
    edited = plan("experiment=mytoy", env=env, cwd=project)
    assert edited["train_design"]["status"] == "cached"
    assert edited["train_design"]["key"] == before["train_design"]["key"]
    for s in ("train_data", "test_targets", "predictor", "reaching", "report"):
        assert edited[s]["key"] != before[s]["key"], s
        assert edited[s]["status"] == "run", s
    assert "code mylab/myplant.py" in edited["train_data"]["reason"]
    assert "code mylab/myplant.py" in edited["reaching"]["reason"]
    assert edited["predictor"]["reason"] == "input data"   # the learner's code did not change


def test_editing_a_helper_the_plant_imports_is_seen(project, tmp_path):
    env = env_for(tmp_path / "store")
    before = plan("experiment=mytoy", env=env, cwd=project)
    edit(project / "mylab" / "helper.py", "return 1.0", "return 2.0")
    after = plan("experiment=mytoy", env=env, cwd=project)
    assert after["train_design"]["key"] == before["train_design"]["key"]
    assert after["train_data"]["key"] != before["train_data"]["key"]


def test_moving_the_project_keeps_every_key(project, tmp_path):
    env = env_for(tmp_path / "store")
    here = plan("experiment=mytoy", env=env, cwd=project / "notebooks")
    moved = tmp_path / "elsewhere" / "deeper" / "proj2"
    shutil.copytree(project, moved)
    shutil.rmtree(project)
    there = plan("experiment=mytoy", env=env, cwd=moved / "notebooks")
    assert keys(there) == keys(here)


def test_installing_a_package_no_stage_imports_keeps_every_key(project, tmp_path):
    env = env_for(tmp_path / "store")
    site = tmp_path / "site"
    site.mkdir()
    without = plan("experiment=mytoy", env=with_path(env, site), cwd=project)
    make_dist(site, "unrelateddist", "3.0")
    with_it = plan("experiment=mytoy", env=with_path(env, site), cwd=project)
    assert keys(with_it) == keys(without)
    shutil.rmtree(site / "unrelateddist")
    shutil.rmtree(site / "unrelateddist-3.0.dist-info")
    assert keys(plan("experiment=mytoy", env=with_path(env, site), cwd=project)) == keys(without)


def test_upgrading_a_package_a_stage_imports_changes_exactly_the_stages_reaching_it(project, tmp_path):
    env = env_for(tmp_path / "store")
    site = tmp_path / "site"
    make_dist(site, "fakedist", "1.0")
    env = with_path(env, site)
    motorlab("run", "experiment=mytoy", env=env, cwd=project)
    make_dist(site, "fakedist", "1.1")     # the same code, a new version
    up = plan("experiment=mytoy", env=env, cwd=project)
    reached = {s for s, v in up.items() if "library fakedist" in v["reason"]}
    assert reached == {"design_range", "train_data", "reaching"}  # the stages whose plant imports it
    assert up["train_design"]["status"] == "cached"
    assert up["test_targets"]["reason"] == "input data"
    assert up["predictor"]["reason"] == "input data"


def test_a_stage_key_has_only_the_distributions_it_reaches():
    """Library versions of packages a stage never imports (smt, cvxpy, ray) are not in its key."""
    from motorlab.pipeline.cli.app import build, compose, to_plain

    plain = to_plain(compose(["experiment=toy"]))
    _, engine, targets = build(plain, ["experiment=toy"])
    design = engine.components("train_design")["libs"]
    assert "numpy" in design and "python" in design
    assert "mujoco" not in design   # (scikit-learn is reached: a design is a BaseEstimator, issue 12)
    fit = engine.components("predictor")["libs"]
    assert "scikit-learn" in fit and "numpy" in fit
    for name in engine.graph.needed(targets):
        libs = engine.components(name)["libs"]
        assert not {"smt", "cvxpy", "ray"} & set(libs), (name, libs)
