"""motorlab.pipeline.core.safepath: the one place that decides what may be written or deleted (issue 15)."""
from __future__ import annotations

import os

import pytest

from motorlab.pipeline.core import safepath as sp


@pytest.mark.parametrize("name", ["toy", "table_5_1_probe", "thesis-v1.0", "_x", "a" * 100])
def test_plain_names_pass(name):
    assert sp.check_name(name, "pin name") == name


@pytest.mark.parametrize("name", ["", ".", "..", "../x", "a/b", "/abs", "a\\b", ".hidden", "-rf", "a\0b",
                                  "a" * 101, "x y", None, 3])
def test_paths_are_not_names(name):
    with pytest.raises(sp.UnsafePath, match="not a plain name"):
        sp.check_name(name, "pin name")


def test_inside_resolves_symlinks_and_dotdot(tmp_path):
    base = tmp_path / "base"
    (base / "d").mkdir(parents=True)
    (base / "link").symlink_to(tmp_path, target_is_directory=True)
    assert sp.inside(base, "d/x") == (base / "d" / "x").resolve()
    for bad in ("../x", "link/x", str(tmp_path / "x"), "d/../../x"):
        with pytest.raises(sp.UnsafePath, match="outside"):
            sp.inside(base, bad)


def test_no_links_refuses_any_symlinked_component(tmp_path):
    root = tmp_path / "store"
    (root / "objects").mkdir(parents=True)
    (root / "pins").symlink_to(tmp_path, target_is_directory=True)
    assert sp.no_links(root, root / "objects" / "ab" / "new") == root / "objects" / "ab" / "new"
    with pytest.raises(sp.UnsafePath, match="symlink"):
        sp.no_links(root, root / "pins" / "x")
    with pytest.raises(sp.UnsafePath):
        sp.no_links(root, tmp_path / "elsewhere")


def test_only_digest_named_regular_files_are_deleted(tmp_path):
    root = tmp_path / "store"
    d = "ab" + "c" * 62
    (root / "objects" / "ab").mkdir(parents=True)
    good = root / "objects" / "ab" / d
    good.write_bytes(b"x")
    for rel in ("objects/ab/notes.txt", "objects/cd/" + d, "objects/ab/" + d[:-1], "manifests/ab/" + d):
        p = root / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_bytes(b"keep")
        with pytest.raises(sp.UnsafePath):
            sp.unlink_object(root, p)
        assert p.exists()
    (root / "objects" / "ab" / ("ab" + "d" * 62)).mkdir()
    with pytest.raises(sp.UnsafePath, match="not a regular file"):
        sp.unlink_object(root, root / "objects" / "ab" / ("ab" + "d" * 62))
    assert sp.unlink_object(root, good) and not good.exists()


def test_output_file_refuses_a_directory_and_a_missing_parent(tmp_path):
    with pytest.raises(sp.UnsafePath, match="is a directory"):
        sp.output_file(tmp_path)
    with pytest.raises(sp.UnsafePath, match="does not exist"):
        sp.output_file(tmp_path / "nope" / "p.tgz")
    assert sp.output_file(tmp_path / "p.tgz") == tmp_path / "p.tgz"


def test_check_creatable_dir(tmp_path):
    (tmp_path / "f").write_text("x")
    assert sp.check_creatable_dir(tmp_path / "a" / "b") == tmp_path / "a" / "b"
    with pytest.raises(sp.UnsafePath, match="is not a directory"):
        sp.check_creatable_dir(tmp_path / "f" / "x", "hydra.run.dir")
    if os.geteuid() == 0:
        with pytest.raises(sp.UnsafePath, match="cannot be created"):
            sp.check_creatable_dir("/proc/nope/x", "hydra.run.dir")


def test_first_non_utf8(tmp_path):
    (tmp_path / "a.yaml").write_text("a: 1\n")
    assert sp.first_non_utf8(tmp_path) is None
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "bin.yaml").write_bytes(b"\xff\xfe\x00binary")
    assert sp.first_non_utf8(tmp_path) == tmp_path / "sub" / "bin.yaml"
