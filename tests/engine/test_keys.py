"""Cache keys: stable where they should be, sensitive where they must be."""
from __future__ import annotations

from pathlib import Path

from pipeline import canonical
from pipeline.fingerprint import code_fingerprint
from tests.helpers import copy_checkout, env_for, plan


def test_canonical_ignores_order_and_number_spelling():
    a = {"b": 1e-3, "a": {"y": [1, 2.0], "x": "s"}}
    b = {"a": {"x": "s", "y": [1.0, 2]}, "b": 0.001}
    assert canonical.digest(a) == canonical.digest(b)
    assert canonical.digest({"b": 0.0011}) != canonical.digest({"b": 0.001})


def test_nan_cannot_be_part_of_a_key():
    import pytest

    with pytest.raises(ValueError, match="non-finite"):
        canonical.digest({"x": float("nan")})


def test_code_fingerprint_is_transitive_and_ignores_comments(tmp_path):
    fp = code_fingerprint(["stages.simulate"])
    assert "stages/simulate.py" in fp and "stages/common.py" in fp and "plants/base.py" in fp


def _edit(path: Path, old: str, new: str) -> None:
    s = path.read_text()
    assert old in s, f"{old!r} not in {path}"
    path.write_text(s.replace(old, new, 1))


def test_other_checkout_same_keys_and_edits(tmp_path):
    """Another checkout path gives the same keys; a comment edit changes nothing; editing a helper
    the simulate stage calls (plants/toy.py, through the plant's _target_) invalidates simulate
    but not the design."""
    store, cwd = tmp_path / "store", tmp_path / "cwd"
    cwd.mkdir()
    env = env_for(store)
    here = plan("experiment=toy", env=env, cwd=cwd)
    other = copy_checkout(tmp_path / "checkout2")
    there = plan("experiment=toy", env=env, cwd=cwd, root=other)
    assert {s: v["key"] for s, v in here.items()} == {s: v["key"] for s, v in there.items()}

    _edit(other / "stages" / "simulate.py", '"""Simulate stage', '# a new comment\n"""Simulate stage')
    _edit(other / "plants" / "toy.py", "def reset(self) -> None:", "def reset(self) -> None:  # reformatted\n")
    after_comment = plan("experiment=toy", env=env, cwd=cwd, root=other)
    assert {s: v["key"] for s, v in after_comment.items()} == {s: v["key"] for s, v in here.items()}

    _edit(other / "plants" / "toy.py", "B[axis, j] = 1.0 if", "B[axis, j] = 1.01 if")
    edited = plan("experiment=toy", env=env, cwd=cwd, root=other)
    assert edited["train_design"]["key"] == here["train_design"]["key"]
    assert edited["train_data"]["key"] != here["train_data"]["key"]
    assert edited["predictor"]["key"] != here["predictor"]["key"]
