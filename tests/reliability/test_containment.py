"""Issue 15: path containment for every verb that writes or deletes (gc, pin, verify --repair,
import, export, run's `name`), the store marker, and one clear line for each bad input.

Each test runs the real CLI in a subprocess on real files and checks that nothing outside the
store (or the file the user named) changed — by a snapshot of the tree, not by log text.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import time
from pathlib import Path

import pytest

from motorlab.pipeline.store.store import MARKER, Store
from tests.reliability.harness import tree_snapshot

OLD = time.time() - 2 * 86400


def _age(path: Path) -> None:
    for dirpath, dirnames, filenames in os.walk(path, followlinks=False):
        for n in dirnames + filenames:
            os.utime(Path(dirpath) / n, (OLD, OLD), follow_symlinks=False)


def one_error_line(p: subprocess.CompletedProcess, *words: str) -> str:
    """The run failed with exactly one `motorlab: error:` line containing ``words``, no traceback."""
    assert p.returncode != 0, (p.stdout, p.stderr)
    assert "Traceback" not in p.stderr, p.stderr
    lines = [ln for ln in p.stderr.splitlines() if ln.startswith("motorlab: error:")]
    assert len(lines) == 1, p.stderr
    for w in words:
        assert w in lines[0], (w, lines[0])
    return lines[0]


def _fake_digest_files(d: Path, n: int = 3) -> None:
    import hashlib

    for i in range(n):
        h = hashlib.sha256(f"x{i}".encode()).hexdigest()
        (d / h[:2]).mkdir(parents=True, exist_ok=True)
        (d / h[:2] / h).write_bytes(b"not motorlab's")


# -- gc -------------------------------------------------------------------------------------------
def test_gc_refuses_a_git_repository(ws, tmp_path):
    """Defect 1: `gc --store <repo>/.git --yes` deleted git's loose objects."""
    if shutil.which("git") is None:
        pytest.skip("git not installed")
    repo = tmp_path / "repo"
    env = dict(os.environ, GIT_AUTHOR_NAME="t", GIT_AUTHOR_EMAIL="t@t", GIT_COMMITTER_NAME="t",
               GIT_COMMITTER_EMAIL="t@t")
    subprocess.run(["git", "init", "-q", str(repo)], check=True, env=env)
    for i in range(3):
        (repo / f"f{i}.txt").write_text(f"file {i}\n")
    subprocess.run(["git", "-C", str(repo), "add", "-A"], check=True, env=env)
    subprocess.run(["git", "-C", str(repo), "commit", "-qm", "c"], check=True, env=env)
    _age(repo / ".git")
    before = tree_snapshot(repo / ".git")
    for args in (["gc", "--yes", "--keep-days", "0"], ["verify", "--repair"], ["gc"]):
        p = ws.run(*args, "--store", str(repo / ".git"), check=False)
        one_error_line(p, "not a Motorlab store", str(repo / ".git"))
    assert tree_snapshot(repo / ".git") == before
    assert subprocess.run(["git", "-C", str(repo), "fsck", "--strict"], capture_output=True).returncode == 0


def test_gc_refuses_any_non_store_directory(ws, tmp_path):
    d = tmp_path / "notes"
    _fake_digest_files(d / "objects")
    (d / "todo.txt").write_text("mine\n")
    _age(d)
    before = tree_snapshot(d)
    one_error_line(ws.run("gc", "--yes", "--keep-days", "0", "--store", str(d), check=False), "not a Motorlab store")
    assert tree_snapshot(d) == before


def test_gc_does_not_delete_through_a_symlinked_objects_dir(primed, tmp_path):
    """Defect 1: through a symlinked `objects/` GC deleted files in the link's target."""
    ws = primed
    outside = tmp_path / "outside"
    _fake_digest_files(outside)
    (outside / "readme.txt").write_text("keep\n")
    _age(outside)
    shutil.move(ws.store / "objects", tmp_path / "real-objects")
    (ws.store / "objects").symlink_to(outside, target_is_directory=True)
    _age(ws.store)
    before = tree_snapshot(outside)
    ws.run("gc", "--yes", "--keep-days", "0", "--store", str(ws.store))
    assert tree_snapshot(outside) == before


def test_gc_deletes_only_digest_named_objects(primed):
    """Only regular files at `objects/ab/<sha256>` are ever deleted; other files there stay."""
    ws = primed
    od = ws.store / "objects"
    (od / "README").write_text("not an object\n")
    (od / "ab").mkdir(exist_ok=True)
    (od / "ab" / "notes.txt").write_text("not an object\n")
    (od / "ab" / ("ab" + "0" * 61)).write_text("63 hex digits\n")
    (od / "cd").mkdir(exist_ok=True)
    (od / "cd" / ("ab" + "0" * 62)).write_text("wrong prefix\n")
    _age(ws.store)
    strays = ["README", "ab/notes.txt", "ab/ab" + "0" * 61, "cd/ab" + "0" * 62]
    p = ws.run("gc", "--yes", "--keep-days", "0", "--store", str(ws.store))
    assert not p.stdout.startswith("removed 0 unreachable entries and 0 object"), p.stdout
    for s in strays:
        assert (od / s).is_file(), s
    # a real unreferenced object of the store is removed
    assert not any(Store(ws.store).keys())


def test_gc_with_legacy_nested_pin_and_bad_pins(primed):
    """Defect 2: `pin thesis/v1` (older versions) made every later gc crash; a non-UTF-8 file in
    pins/ gave a traceback. Nested pins are read and kept; a file that is not a pin stops gc
    with one line naming it, and nothing is deleted."""
    ws = primed
    keys = ws.keys("experiment=toy")
    (ws.store / "pins" / "thesis").mkdir(parents=True)
    (ws.store / "pins" / "thesis" / "v1").write_text("\n".join(keys.values()) + "\n")
    _age(ws.store)
    p = ws.run("gc", "--yes", "--keep-days", "0", "--store", str(ws.store))
    assert "Traceback" not in p.stderr
    s = Store(ws.store)
    for k in keys.values():
        s.check(k, full=True)
    (ws.store / "pins" / "binary").write_bytes(b"\xff\xfe\x00garbage")
    (ws.store / "pins" / "thesis" / "v1").unlink()
    before = tree_snapshot(ws.store)
    one_error_line(ws.run("gc", "--yes", "--keep-days", "0", "--store", str(ws.store), check=False),
                   "pins/binary", "UTF-8")
    assert tree_snapshot(ws.store) == before


# -- pin ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["../../outside/x", "ABS", "thesis/v1", "..", ".hidden", "a\\b", ""])
def test_pin_names_are_names_not_paths(ws, name):
    """Defect 2: `pin ../../outside/x` and `pin /tmp/notes.txt` wrote outside the store."""
    if name == "ABS":
        name = str(ws.tmp / "notes.txt")
    (ws.tmp / "outside").mkdir()
    before = tree_snapshot(ws.tmp)
    p = ws.run("pin", name, "experiment=toy", check=False)
    one_error_line(p, "pin name", "not a plain name")
    after = tree_snapshot(ws.tmp)
    assert after == before or set(after) - set(before) <= {"store", "store/" + MARKER}, set(after) ^ set(before)


def test_pin_does_not_follow_a_symlinked_pins_dir(primed, tmp_path):
    ws = primed
    outside = tmp_path / "outside"
    outside.mkdir()
    (outside / "v1").write_text("precious\n")
    (ws.store / "pins").symlink_to(outside, target_is_directory=True)
    before = tree_snapshot(outside)
    one_error_line(ws.run("pin", "v1", "experiment=toy", check=False), "symlink")
    assert tree_snapshot(outside) == before


def test_pin_writes_a_plain_name_and_gc_keeps_it(primed):
    ws = primed
    keys = ws.keys("experiment=toy")
    ws.run("pin", "thesis-v1.0", "experiment=toy")
    assert (ws.store / "pins" / "thesis-v1.0").read_text().split() == list(keys.values())
    _age(ws.store)
    ws.run("gc", "--yes", "--keep-days", "0", "--store", str(ws.store))
    s = Store(ws.store)
    for k in keys.values():
        s.check(k, full=True)


def test_pin_on_a_read_only_store_is_one_line(primed):
    from tests.reliability.test_degraded import _mount, _umount

    ws = primed
    ro = ws.tmp / "ro"
    ro.mkdir()
    mounted = _mount("--bind", str(ws.store), str(ro)) and _mount("-o", "remount,ro,bind", str(ro))
    try:
        env = dict(ws.env, MOTORLAB_STORE=str(ro if mounted else ws.store))
        before = tree_snapshot(ws.store)
        p = ws.run("pin", "v1", "experiment=toy", env=env, check=False, inject=None if mounted else "erofs")
        one_error_line(p, "pin v1", "nothing was pinned")
        assert tree_snapshot(ws.store) == before
    finally:
        _umount(ro)


# -- run: `name` ----------------------------------------------------------------------------------
@pytest.mark.parametrize("multirun", [False, True])
def test_name_cannot_escape_the_run_or_sweep_dir(ws, multirun):
    """Defect 6: `run -m experiment=toy "name='../../../../../sweeppwn'" seed=0,1` wrote
    /tmp/sweeppwn.{csv,md,parquet}."""
    depth = "../" * 6
    args = ["run"] + (["-m"] if multirun else []) + ["experiment=toy", f"name='{depth}pwn'"] \
        + (["seed=0,1"] if multirun else [])
    p = ws.run(*args, check=False)
    one_error_line(p, "name", "not a plain name")
    hits = [q for q in Path(ws.tmp).parent.rglob("pwn.*")] + list(Path(ws.tmp).rglob("pwn.*"))
    assert not hits, hits
    assert not (ws.cwd / "multirun").exists() and not (ws.cwd / "outputs").exists()


# -- export / import / verify / show --------------------------------------------------------------
def test_export_to_a_directory_is_refused_and_leaves_nothing(primed):
    ws = primed
    d = ws.tmp / "packs"
    d.mkdir()
    before = tree_snapshot(ws.tmp / "packs"), sorted(os.listdir(ws.tmp))
    one_error_line(ws.run("export", "--to", str(d), "experiment=toy", check=False), "is a directory")
    assert (tree_snapshot(ws.tmp / "packs"), sorted(os.listdir(ws.tmp))) == before


def test_import_refuses_a_directory_that_is_not_a_store(primed, tmp_path):
    ws = primed
    pack = tmp_path / "p.tgz"
    ws.run("export", "--to", str(pack), "experiment=toy")
    home = tmp_path / "home"
    (home / "docs").mkdir(parents=True)
    (home / "docs" / "a.txt").write_text("a\n")
    before = tree_snapshot(home)
    one_error_line(ws.run("import", str(pack), "--store", str(home), check=False), "not a Motorlab store")
    assert tree_snapshot(home) == before


def test_marker_is_written_at_creation_and_legacy_stores_are_recognised(primed, tmp_path):
    ws = primed
    info = json.loads((ws.store / MARKER).read_text())
    assert info == {"format": "motorlab.store", "version": 1}
    # a store made by an older Motorlab (no marker): recognised by its layout, read, and marked
    # only when adopted explicitly (issue 25: gc adopted it and deleted digest-named files)
    (ws.store / MARKER).unlink()
    assert Store(ws.store).kind() == "legacy"
    ws.run("verify", "--store", str(ws.store))                    # reading it is fine
    one_error_line(ws.run("gc", "--store", str(ws.store), check=False), "verify --adopt")
    assert not (ws.store / MARKER).exists()
    ws.run("verify", "--adopt", str(ws.store))
    ws.run("verify", "--repair", "--store", str(ws.store))
    assert json.loads((ws.store / MARKER).read_text()) == info
    # an imported-into new directory becomes a store
    pack = tmp_path / "p.tgz"
    ws.run("export", "--to", str(pack), "experiment=toy")
    ws.run("import", str(pack), "--store", str(tmp_path / "fresh"))
    assert Store(tmp_path / "fresh").kind() == "store"


def test_verify_on_a_missing_store_is_an_error(ws):
    """Defect 10: `verify` on a store that does not exist said "0 bad" and exited 0."""
    p = ws.run("verify", "--store", str(ws.tmp / "nope"), check=False)
    one_error_line(p, "does not exist", str(ws.tmp / "nope"))
    assert "0 bad" not in p.stdout
    assert not (ws.tmp / "nope").exists()


@pytest.mark.parametrize("verb", [["verify"], ["verify", "--repair"], ["gc"], ["gc", "--yes"], ["show", "abc"],
                                  ["import", "PACK"]])
def test_store_naming_a_file_is_one_line(ws, verb):
    """Defect 10: MOTORLAB_STORE naming a file gave raw tracebacks."""
    f = ws.tmp / "afile"
    f.write_text("not a store\n")
    verb = [str(ws.tmp / "x.tgz") if v == "PACK" else v for v in verb]
    p = ws.run(*verb, env=dict(ws.env, MOTORLAB_STORE=str(f)), check=False)
    one_error_line(p, str(f), "not a directory")
    assert f.read_text() == "not a store\n"


@pytest.mark.parametrize("content", [b"\x89PNG\r\n\x1a\n\x00\x00binary", b"a,b\n1,2\n"])
def test_show_on_a_non_table_file_is_one_line(ws, content):
    f = ws.tmp / ("image.png" if content.startswith(b"\x89") else "table.txt")
    f.write_bytes(content)
    one_error_line(ws.run("show", str(f), check=False), "not a table file", str(f))
    bad = ws.tmp / "broken.parquet"
    bad.write_bytes(b"PAR1 not really")
    one_error_line(ws.run("show", str(bad), check=False), "cannot read table", str(bad))


# -- a directory at an object's path ----------------------------------------------------------------
def _train_data_object(ws) -> tuple[str, Path]:
    key = ws.keys("experiment=toy")["train_data"]
    s = Store(ws.store)
    digest = s.manifest(key)["outputs"][0]["digest"]
    return key, s.object_path(digest)


def test_directory_at_an_object_path_is_reported_and_repaired(primed):
    """Defect 8: `verify` reported 0 bad and `--repair` could not fix it."""
    ws = primed
    key, obj = _train_data_object(ws)
    Store(ws.store).manifest_path(key).unlink()
    obj.unlink()
    (obj / "inner").mkdir(parents=True)
    p = ws.run("verify", "--store", str(ws.store), check=False)
    assert p.returncode == 1 and "a directory at an object's path" in p.stdout, p.stdout
    assert obj.name in p.stdout
    ws.run("verify", "--repair", "--store", str(ws.store))
    assert not obj.exists()
    assert list((ws.store / "quarantine").glob(f"{obj.name}.*/{obj.name}/inner"))
    v = ws.run("verify", "--store", str(ws.store))
    assert " 0 bad" in v.stdout


def test_directory_at_an_object_path_does_not_make_a_stage_uncacheable(primed):
    """Defect 8: a directory at an object's path made that stage uncacheable forever."""
    ws = primed
    key, obj = _train_data_object(ws)
    Store(ws.store).manifest_path(key).unlink()
    obj.unlink()
    obj.mkdir()
    p = ws.run("run", "experiment=toy")
    assert "ERROR" not in p.stderr, p.stderr
    assert "train_data" in {n for n, _ in ws.executions()}
    ws.counter.joinpath("executions.log").unlink()
    ws.run("run", "experiment=toy")
    assert not ws.executions()
    Store(ws.store).check(key, full=True)


def test_the_checkouts_default_store_is_a_store():
    """artifacts/ ships with its README; without the shipped marker it would count as a foreign
    directory and a run from the checkout would cache nothing."""
    from motorlab.pipeline.core.paths import project_root
    from motorlab.pipeline.store.store import Store

    assert Store(project_root() / "artifacts").kind() == "store"
