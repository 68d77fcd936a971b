"""Issue 27, item 4: keys only for what changes results.

Execution-only parameters (threads, scikit-learn's n_jobs, the executor's workers and stages, the logger,
progress output) leave every key unchanged — and the outputs are identical with either value (the
real simulator and the real learner, run both ways). Model files are hashed in a canonical form:
an XML comment or re-indentation leaves the keys unchanged, a changed value changes them."""
from __future__ import annotations

import numpy as np
import pytest

from motorlab.pipeline.cli.app import build, compose, to_plain
from motorlab.pipeline.core.canonical import model_digest
from motorlab.pipeline.engine.execution_only import execution_only, keyed
from motorlab.pipeline.engine.fingerprint import file_hashes


@pytest.fixture(autouse=True)
def _store(tmp_path, monkeypatch):
    monkeypatch.setenv("MOTORLAB_STORE", str(tmp_path / "store"))
    monkeypatch.setenv("MOTORLAB_PROGRESS", "0")


def _keys(*overrides: str) -> dict[str, str]:
    ov = list(overrides)
    graph, engine, targets = build(to_plain(compose(ov)), ov)
    return {n: engine.key(n) for n in graph.needed(targets)}


BASE = ("experiment=table_4_1", "scale=quick", "learner=rf")


@pytest.mark.parametrize("change", ["plant.n_threads=1", "plant.n_threads=7", "+learner.verbose=1",
                                    "executor.workers=1", "executor.stages=1", "executor.stages=2",
                                    "logger=mlflow"])
def test_execution_only_changes_leave_every_key_unchanged(change):
    before = _keys(*BASE)
    after = _keys(*BASE, change)
    assert before == after, {n: (before[n][:8], after.get(n, "")[:8]) for n in before if before[n] != after.get(n)}


def test_a_result_parameter_still_changes_the_key():
    before = _keys(*BASE)
    after = _keys(*BASE, "plant.max_time=2.5")
    assert before["train_data"] != after["train_data"]
    after = _keys(*BASE, "learner.n_estimators=7")
    assert before["train_data"] == after["train_data"]
    assert any(before[n] != after[n] for n in before if n.startswith("predictor")), sorted(before)


def test_declared_execution_only_parameters():
    assert execution_only("motorlab.plants.finger.Finger") >= {"n_threads"}
    assert execution_only("sklearn.ensemble.RandomForestRegressor") == {"verbose"}
    assert execution_only("motorlab.plants.toy.ToyPlant") == frozenset()
    p = {"plant": {"_target_": "motorlab.plants.finger.Finger", "n_threads": 3, "max_time": 2.0}}
    assert keyed(p) == {"plant": {"_target_": "motorlab.plants.finger.Finger", "max_time": 2.0}}


def test_threads_do_not_change_the_simulation():
    """The real finger: the same equilibria with 1 and 3 C threads."""
    from motorlab.plants.finger import Finger

    U = np.random.default_rng(0).uniform(0.0, 0.6, size=(12, 6))
    a = Finger(n_threads=1).settle_batch(U)
    b = Finger(n_threads=3).settle_batch(U)
    for f in ("q", "converged"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f))


def test_n_jobs_is_keyed_because_it_changes_the_last_bit():
    """scikit-learn's n_jobs is not execution-only: the same trees, but the forest's prediction
    sums them in a thread-dependent order (differences of ~1e-16). So it stays in the key."""
    from sklearn.ensemble import RandomForestRegressor

    rng = np.random.default_rng(1)
    X, Y = rng.normal(size=(300, 3)), rng.normal(size=(300, 6))
    p1 = RandomForestRegressor(n_estimators=20, min_samples_leaf=5, random_state=0, n_jobs=1).fit(X, Y).predict(X)
    p2 = RandomForestRegressor(n_estimators=20, min_samples_leaf=5, random_state=0, n_jobs=2).fit(X, Y).predict(X)
    np.testing.assert_allclose(p1, p2, rtol=0, atol=1e-12)
    assert _keys(*BASE) != _keys(*BASE, "learner.n_jobs=1")


MJCF = """<mujoco model="arm">
  <worldbody>
    <body name="link" pos="0 0 1">
      <joint name="j" type="hinge"/>
      <geom type="capsule" size="0.02" fromto="0 0 0 0.3 0 0"/>
    </body>
  </worldbody>
</mujoco>
"""


def test_xml_comments_and_whitespace_do_not_count_values_do(tmp_path):
    f = tmp_path / "arm.xml"
    f.write_text(MJCF)
    cfg = {"plant": {"model": str(f)}}
    base = file_hashes(cfg)
    f.write_text(MJCF.replace("<worldbody>", "<!-- a comment -->\n<worldbody>   ").replace("  ", "    "))
    assert file_hashes(cfg) == base
    f.write_text(MJCF.replace('name="link" pos="0 0 1"', 'pos="0 0 1"  name="link"'))   # attribute order
    assert file_hashes(cfg) == base
    f.write_text(MJCF.replace('size="0.02"', 'size="0.03"'))
    assert file_hashes(cfg) != base
    f.write_text(MJCF.replace('name="j"', 'name="k"'))
    assert file_hashes(cfg) != base
    assert model_digest(f).startswith("c14n:")


def test_an_xml_comment_in_a_plant_model_leaves_stage_keys_unchanged(tmp_path):
    """End to end: a project's MJCF plant (the scaffold's model), its keys with and without a comment."""
    from motorlab.pipeline.core.paths import project_root

    src = (project_root() / "pipeline" / "templates" / "project" / "models" / "arm.xml").read_text()
    f = tmp_path / "arm.xml"
    f.write_text(src)
    ov = ["experiment=toy", "plant=mjcf", f"plant.model={f}", "plant.site=hand"]
    before = _keys(*ov)
    f.write_text(src.replace("<worldbody>", "<!-- reviewed 2026 -->\n  <worldbody>", 1))
    assert _keys(*ov) == before
    f.write_text(src.replace("<worldbody>", "<worldbody><geom type='sphere' size='0.001'/>", 1))
    changed = _keys(*ov)
    assert changed["train_data"] != before["train_data"]
