"""Issue 25 at the command line: every hostile input gives one `motorlab: error:` line naming the
culprit, the documented exit code (2: usage/config, 1: failure, e.g. entries refused), and
writes nothing. Every command runs with a timeout, so a command that blocks fails the test."""
from __future__ import annotations

import json
import os
import stat

import pytest

from tests.reliability.harness import tree_snapshot
from tests.reliability.test_containment import one_error_line

T = 120   # seconds any one command may take here (a blocked read fails instead of hanging)


def _code(p) -> int:
    return p.returncode


@pytest.mark.parametrize("args,words", [
    (["remote", "add", "a.b", "file:///tmp/x"], ["remote name", "'a.b'"]),
    (["remote", "add", "lab", "s3://AKIA:SuperSecret@bucket/p"], ["credentials", "AWS_ACCESS_KEY_ID"]),
    (["remote", "add", "lab", "s3://bucket/p?aws_secret_access_key=SuperSecret"], ["credentials"]),
    (["pin", "x\n"], ["pin name"]),
    (["gc", "--keep-days", "nan"], ["--keep-days"]),
    (["gc", "--keep-days", "-1"], ["--keep-days"]),
    (["gc", "--keep-days", "inf"], ["--keep-days"]),
])
def test_bad_names_urls_and_numbers_are_one_line_and_write_nothing(ws, args, words):
    p = ws.run(*args, check=False, timeout=T)
    line = one_error_line(p, *words)
    assert _code(p) == 2, p.stderr
    assert "SuperSecret" not in p.stderr + p.stdout, line
    assert not (ws.cwd / ".motorlab").exists()
    assert not ws.store.exists()


def test_export_refuses_to_replace_a_fifo(ws):
    fifo = ws.tmp / "out.tgz"
    os.mkfifo(fifo)
    p = ws.run("export", "--to", str(fifo), "experiment=toy", check=False, timeout=T)
    one_error_line(p, str(fifo), "not a regular file")
    assert _code(p) == 2 and stat.S_ISFIFO(os.lstat(fifo).st_mode)


def test_compare_out_onto_a_file_is_one_line(primed):
    ws = primed
    f = ws.tmp / "afile"
    f.write_text("keep me\n")
    p = ws.run("compare", "--experiment", "toy", "--out", str(f), check=False, timeout=T)
    one_error_line(p, str(f))
    assert _code(p) == 2 and f.read_text() == "keep me\n"


@pytest.mark.parametrize("args,words", [
    (["new", "afile/sub"], ["afile"]),
    (["new", "x" * 300], ["255"]),
    (["new", "ok", "--package", "json"], ["'json'", "standard-library"]),
    (["new", "ok", "--package", "class"], ["'class'", "keyword"]),
    (["new", "ok", "--package", "ｊｓｏｎ"], ["ASCII"]),
])
def test_new_refuses_bad_directories_and_package_names(ws, args, words):
    (ws.cwd / "afile").write_text("")
    before = tree_snapshot(ws.cwd)
    p = ws.run(*args, check=False, timeout=T)
    one_error_line(p, *words)
    assert _code(p) == 2 and tree_snapshot(ws.cwd) == before


def test_new_package_tasks_writes_a_project_that_imports(ws):
    """``tasks`` is no longer a Motorlab top-level name (the namespace freed it)."""
    ws.run("new", "proj", "--package", "tasks", timeout=T)
    import subprocess
    import sys

    proj = ws.cwd / "proj"
    assert (proj / "tasks" / "stages.py").is_file()
    p = subprocess.run([sys.executable, "-c", "import tasks.stages, sys; print(tasks.stages.__file__)"],
                       cwd=proj, capture_output=True, text=True, timeout=T,
                       env=dict(ws.env, PYTHONPATH=f"{proj}{os.pathsep}{ws.root}"))
    assert p.returncode == 0 and str(proj) in p.stdout, p.stderr


@pytest.mark.parametrize("override,words", [
    ("design.low=nan", ["design.low", "nan"]),
    ("scale.n_train=1e3", ["scale.n_train", "1000.0", "write 1000"]),
])
def test_plan_and_run_refuse_what_a_stage_would_reject_before_any_run_directory(ws, override, words):
    run_dir = ws.tmp / "run"
    for verb in ("plan", "run"):
        p = ws.run(verb, "experiment=toy", override, f"hydra.run.dir={run_dir}", check=False, timeout=T)
        one_error_line(p, *words)
        assert _code(p) == 2
    assert not run_dir.exists() and not ws.store.exists()


def test_a_sweep_subdir_shared_by_all_jobs_is_refused(ws):
    d = ws.tmp / "sweep"
    p = ws.run("run", "-m", "experiment=toy", "seed=1,2", f"hydra.sweep.dir={d}", "hydra.sweep.subdir=same",
               check=False, timeout=T)
    one_error_line(p, "hydra.sweep.subdir", "every job")
    assert _code(p) == 2 and not d.exists()


def test_a_deep_toml_config_is_one_line(ws):
    cfg = ws.cwd / ".motorlab" / "config"
    cfg.parent.mkdir()
    cfg.write_text("a = " + "[" * 100_000 + "]" * 100_000 + "\n")
    p = ws.run("remote", "list", check=False, timeout=T)
    one_error_line(p, str(cfg), "deeper")
    assert _code(p) == 2


def test_verify_reports_a_malformed_manifest_repair_removes_it_and_gc_keeps_working(primed):
    ws = primed
    from motorlab.pipeline.store.store import Store

    s = Store(ws.store)
    key = sorted(s.keys())[0]
    path = s.manifest_path(key)
    m = json.loads(path.read_text())
    m["chunks"] = 5
    path.write_text(json.dumps(m))
    p = ws.run("verify", check=False, timeout=T)
    assert _code(p) == 1 and f"BAD {key}" in p.stdout and "chunks" in p.stdout
    ws.run("gc", timeout=T)                          # a TypeError on every call before
    ws.run("verify", "--repair", timeout=T)
    assert not path.exists()
    ws.run("verify", timeout=T)


def test_adoption_of_an_unmarked_store_is_explicit(primed):
    ws = primed
    from motorlab.pipeline.store.store import MARKER

    (ws.store / MARKER).unlink()
    before = tree_snapshot(ws.store)
    for args in (["gc", "--yes"], ["verify", "--repair"]):
        p = ws.run(*args, check=False, timeout=T)
        one_error_line(p, "verify --adopt")
        assert _code(p) == 2
    assert tree_snapshot(ws.store) == before
    p = ws.run("verify", "--adopt", str(ws.store), timeout=T)
    assert "adopted" in p.stdout and (ws.store / MARKER).is_file()
    ws.run("gc", timeout=T)


def test_pull_with_one_bad_entry_pulls_the_rest_and_exits_1(primed, tmp_path):
    ws = primed
    from motorlab.pipeline.store.store import Store

    share = tmp_path / "share"
    share.mkdir()
    url = f"file://{share}"
    ws.run("push", "experiment=toy", f"remote.url={url}", timeout=T)
    mans = {p.stem: json.loads(p.read_text()) for p in (share / "manifests").rglob("*.json")}
    keys = sorted(mans)
    users: dict[str, list[str]] = {}
    for k, m in mans.items():
        for o in m["outputs"]:
            users.setdefault(o["digest"], []).append(k)
    obj, (bad,) = next((d, ks) for d, ks in sorted(users.items()) if len(ks) == 1)   # one entry's own object
    target = share / "objects" / obj[:2] / obj
    target.unlink()
    os.mkfifo(target)
    fresh = tmp_path / "fresh"
    p = ws.run("pull", "experiment=toy", f"remote.url={url}", check=False, timeout=T,
               env=dict(ws.env, MOTORLAB_STORE=str(fresh)))
    assert _code(p) == 1, p.stderr
    assert f"refused {bad[:12]}" in p.stderr and "Traceback" not in p.stderr
    assert Store(fresh).manifest(bad) is None
    assert sum(1 for _ in Store(fresh).keys()) == len(keys) - 1
