"""Item 1 of issue 13: Hydra's own flags through `motorlab run`, with Hydra's meaning."""
from __future__ import annotations

import shutil
import subprocess
import textwrap

import pytest

from tests.cli.conftest import ml
from tests.helpers import executions


def _nothing_ran(counter, cwd):
    assert executions(counter) == []
    assert not (cwd / "outputs").exists() and not (cwd / "multirun").exists()


def test_version(ws):
    store, counter, cwd, env = ws
    from importlib.metadata import version

    mine = f"motorlab {version('motorlab')}"
    p = ml("--version", env=env, cwd=cwd)
    assert p.returncode == 0 and p.stdout.startswith(mine), p
    p = ml("run", "--version", env=env, cwd=cwd)   # Motorlab's version, with Hydra's
    assert p.returncode == 0 and p.stdout.startswith(mine) and "hydra-core 1.3" in p.stdout, p


def test_cfg_job_prints_config_and_runs_nothing(ws):
    store, counter, cwd, env = ws
    p = ml("run", "--cfg", "job", "experiment=toy", env=env, cwd=cwd)
    assert p.returncode == 0, p.stderr
    assert "name: toy" in p.stdout and "plant:" in p.stdout and "hydra:" not in p.stdout
    p = ml("run", "-c", "job", "--resolve", "experiment=toy", env=env, cwd=cwd)
    # resolved: the design's dimension is the toy plant's actuator count (${motorlab_actuators:${plant}})
    assert p.returncode == 0 and "motorlab_actuators" not in p.stdout and "dim: 6" in p.stdout, p.stdout
    p = ml("run", "--cfg", "job", "--package", "learner", "experiment=toy", "learner=rf", env=env, cwd=cwd)
    assert p.returncode == 0 and "RandomForestRegressor" in p.stdout and "plant" not in p.stdout, p.stdout
    p = ml("run", "--cfg", "hydra", "experiment=toy", env=env, cwd=cwd)
    assert p.returncode == 0 and "hydra:" in p.stdout and "sweeper:" in p.stdout
    p = ml("run", "--cfg", "all", "experiment=toy", env=env, cwd=cwd)
    assert p.returncode == 0 and "hydra:" in p.stdout and "name: toy" in p.stdout
    _nothing_ran(counter, cwd)


def test_help_and_hydra_help_and_info(ws):
    store, counter, cwd, env = ws
    p = ml("run", "--help", env=env, cwd=cwd)
    assert p.returncode == 0, p.stderr
    for word in ("== Config groups ==", "experiment:", "table_4_1", "--quiet", "--cfg", "Exit codes"):
        assert word in p.stdout, word
    p = ml("run", "--hydra-help", env=env, cwd=cwd)
    assert p.returncode == 0 and "--cfg" in p.stdout and "Hydra" in p.stdout
    p = ml("run", "--info", "searchpath", "experiment=toy", env=env, cwd=cwd)
    assert p.returncode == 0 and "conf" in p.stdout and "| main" in p.stdout, p.stdout
    p = ml("run", "--info", "defaults", "experiment=toy", env=env, cwd=cwd)
    assert p.returncode == 0 and "experiment/toy" in p.stdout
    both = (p.stdout + p.stderr).splitlines()   # each line once (issue 27: it was printed twice)
    assert sum("experiment/toy" in ln for ln in both) == 1, both
    _nothing_ran(counter, cwd)
    p = ml("run", "--cfg", "nope", "experiment=toy", env=env, cwd=cwd)
    assert p.returncode == 2 and "Traceback" not in p.stderr and "invalid choice" in p.stderr


@pytest.fixture()
def user_conf(tmp_path):
    d = tmp_path / "myconf"
    (d / "experiment").mkdir(parents=True)
    (d / "experiment" / "mine.yaml").write_text(textwrap.dedent("""\
        # @package _global_
        defaults:
          - override /plant: toy
          - override /pipeline: reaching
        name: mine
        seed: 5
        """))
    (d / "alt.yaml").write_text("defaults:\n  - config\n  - _self_\nseed: 7\n")
    solo = tmp_path / "solo"
    solo.mkdir()
    (solo / "standalone.yaml").write_text("name: standalone\nseed: 3\n")
    return d, solo


def test_config_dir_and_searchpath_reach_prevalidation_and_the_run(ws, user_conf):
    store, counter, cwd, env = ws
    d, solo = user_conf
    for flags in (["-cd", str(d)], ["--config-dir", str(d)], [f"hydra.searchpath=[file://{d}]"]):
        p = ml("run", "--cfg", "job", *flags, "experiment=mine", env=env, cwd=cwd)
        assert p.returncode == 0 and "name: mine" in p.stdout and "seed: 5" in p.stdout, (flags, p.stderr)
        p = ml("plan", "--json", *flags, "experiment=mine", env=env, cwd=cwd)
        assert p.returncode == 0 and '"train_design"' in p.stdout, (flags, p.stderr)
    p = ml("run", "-cd", str(d), "-cn", "alt", "--cfg", "job", "experiment=toy", env=env, cwd=cwd)
    assert p.returncode == 0 and "seed: 7" in p.stdout, p.stderr
    p = ml("run", "-cp", str(solo), "-cn", "standalone", "--cfg", "job", env=env, cwd=cwd)
    assert p.returncode == 0 and "name: standalone" in p.stdout and "plant" not in p.stdout, p.stderr
    _nothing_ran(counter, cwd)
    # a real run through the user's directory (pre-validation found the experiment too)
    p = ml("run", f"hydra.searchpath=[file://{d}]", "experiment=mine", env=env, cwd=cwd)
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip().splitlines()[-1].startswith("report: ")
    assert list(cwd.glob("outputs/*/*/report/mine.csv"))
    p = ml("run", "--run", "-cd", str(d), "experiment=mine", env=env, cwd=cwd)
    assert p.returncode == 0, p.stderr
    # without the directory the experiment is not found: one line with every available option
    p = ml("run", "experiment=mine", env=env, cwd=cwd)
    assert p.returncode == 2 and "Traceback" not in p.stderr and len(p.stderr.strip().splitlines()) == 1
    assert "experiment=mine: unknown option of group 'experiment'" in p.stderr
    for opt in ("bench10", "table_4_1", "table_5_2_probe", "thesis", "toy"):
        assert f" {opt}," in p.stderr or f" {opt})" in p.stderr, opt


def test_project_search_path_is_used_by_prevalidation_and_run(ws, user_conf, monkeypatch):
    """motorlab.pipeline.core.paths.project_search_path() entries are put on the search path (one place)."""
    from motorlab.pipeline.cli import app
    from motorlab.pipeline.core import paths

    d, _ = user_conf
    monkeypatch.setattr(paths, "project_search_path", lambda: [f"file://{d}"])
    ov = app.with_searchpath(["experiment=mine"])
    assert ov[-1] == f"hydra.searchpath=['file://{d}']"
    plain = app.to_plain(app.compose(["experiment=mine"]))
    assert plain["name"] == "mine" and plain["seed"] == 5
    # the user's own entries are kept beside the project's
    ov = app.with_searchpath(["experiment=mine", "hydra.searchpath=[file:///x]"], ["file:///y"])
    assert ov == ["experiment=mine", f"hydra.searchpath=['file:///y','file://{d}','file:///x']"]


@pytest.mark.skipif(shutil.which("bash") is None, reason="needs bash")
def test_bash_completion_in_a_real_shell(ws):
    store, counter, cwd, env = ws
    p = ml("run", "-sc", "install=bash", env=env, cwd=cwd)
    assert p.returncode == 0 and "complete" in p.stdout and "motorlab" in p.stdout, p.stderr
    script = cwd / "completion.bash"
    script.write_text(p.stdout)

    def complete(line: str) -> list[str]:
        words = line.split(" ")
        sh = (f"source {script}\nCOMP_LINE='{line}'\nCOMP_POINT={len(line)}\n"
              f"COMP_WORDS=({' '.join(words)})\nCOMP_CWORD={len(words) - 1}\n"
              "hydra_bash_completion\nprintf '%s\\n' \"${COMPREPLY[@]}\"\n")
        r = subprocess.run(["bash", "--norc", "--noprofile", "-c", sh], cwd=cwd, env=env,
                           capture_output=True, text=True, timeout=120)
        assert r.returncode == 0, r.stderr
        return [w for w in r.stdout.split() if w]

    got = complete("motorlab run experiment=t")
    tables = {"experiment=table_3_1", "experiment=table_4_1", "experiment=table_5_2", "experiment=thesis",
              "experiment=toy"}
    assert tables <= set(got), got
    assert all(w.startswith("experiment=t") for w in got)
    assert "learner=" in " ".join(complete("motorlab run experiment=toy lea"))        # groups
    assert "learner=rf" in complete("motorlab run experiment=toy learner=r")            # options
    assert any(w.startswith("learner.n_neighbors") for w in complete("motorlab run learner."))  # keys
    assert "plan" in complete("motorlab pl")                                           # verbs
    _nothing_ran(counter, cwd)


@pytest.mark.parametrize("shell", ["zsh", "fish"])
def test_other_shells_get_a_script(ws, shell):
    store, counter, cwd, env = ws
    p = ml("run", "-sc", f"install={shell}", env=env, cwd=cwd)
    assert p.returncode == 0 and "motorlab" in p.stdout and "Traceback" not in p.stderr, p.stderr
