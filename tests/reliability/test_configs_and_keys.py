"""Promise 7 (bad input is rejected before anything is written) and promise 8 + the invalidation
tests (keys change exactly when code, helpers or model files change; proved by the execution
counter). The NaN-inside-a-multirun case is tests/engine/test_cli_toy.py::test_failed_job_in_sweep_is_named."""
from __future__ import annotations

import ast
import json
from pathlib import Path

import pytest

from tests.helpers import copy_checkout
from tests.reliability.harness import complete_conf

EXTRA_CONF = {
    "plant/missing_model.yaml": "_target_: motorlab.plants.mjcf.MjcfPlant\n_muscles_: 2\nmodel: no/such/model.xml\nsite: tip\n",
    "pipeline/ghost.yaml": ("name: ghost\nreport: report\nstages:\n  report:\n    run: motorlab.stages.report.table\n"
                            "    inputs: {results: ghost_stage}\n"),
}

BAD = [
    ("+typo=1", "typo"),
    ("seed=abc", "seed"),
    ("plant.stiffness=abc", "stiffness"),          # wrong type
    ("plant.nan_above=2.0", "nan_above"),          # out of range [0, 1]
    ("plant.damping=nan", "damping"),              # NaN
    ("learner.n_neighbors=1.5", "n_neighbors"),    # wrong type for sklearn's own constraints
    ("outputs=[no_such_stage]", "no_such_stage"),  # unknown stage requested
    ("pipeline=ghost", "ghost_stage"),             # pipeline reads an unknown stage
    pytest.param("plant=missing_model", "no/such/model.xml", id="plant=missing_model"),  # model file missing
]


@pytest.fixture()
def bad_ws(ws):
    for rel, text in EXTRA_CONF.items():
        p = ws.conf / rel
        if not p.exists():
            p.write_text(text)
    return ws


def _cases():
    for b in BAD:
        p = b if hasattr(b, "marks") else pytest.param(*b, id=b[0])
        yield pytest.param(*p.values, False, marks=p.marks, id=p.id)
        if p.values[0] in ("plant.nan_above=2.0", "+typo=1", "plant=missing_model"):
            yield pytest.param(*p.values, True, marks=p.marks, id=p.id + "-multirun")


@pytest.mark.parametrize("bad, word, multirun", list(_cases()))
def test_bad_config_rejected_before_anything_is_written(bad_ws, bad, word, multirun):
    ws = bad_ws
    args = ["run", "-m", "experiment=toy", "seed=0,1", bad] if multirun else ["run", "experiment=toy", bad]
    p = ws.run(*args, check=False)
    assert p.returncode != 0
    assert word in p.stderr, p.stderr
    assert not ws.store.exists() or not any(ws.store.rglob("*")), list(ws.store.rglob("*"))
    assert not (ws.cwd / "outputs").exists() and not (ws.cwd / "multirun").exists()
    assert not ws.executions()


# -- invalidation, proved by the execution counter -------------------------------------------
def _insert_statement(path: Path, func: str, stmt: str, cls: str | None = None) -> None:
    """Insert ``stmt`` as the first statement (after the docstring) of ``[cls.]func`` in ``path``."""
    src = path.read_text()
    tree = ast.parse(src)
    scope = tree.body
    if cls:
        scope = next(n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == cls).body
    fn = next(n for n in scope if isinstance(n, ast.FunctionDef) and n.name == func)
    first = fn.body[1] if isinstance(fn.body[0], ast.Expr) and isinstance(fn.body[0].value, ast.Constant) \
        and len(fn.body) > 1 else fn.body[0]
    lines = src.splitlines(keepends=True)
    indent = " " * first.col_offset
    lines.insert(first.lineno - 1, f"{indent}{stmt}\n")
    path.write_text("".join(lines))


def test_editing_code_changes_exactly_the_right_keys(ws, tmp_path):
    co = copy_checkout(tmp_path / "checkout")
    complete_conf(co / "conf")
    env = dict(ws.env, MOTORLAB_CONF=str(co / "conf"))

    def run():
        n0 = len(ws.executions())
        ws.run("run", "experiment=toy", "outputs=[train_data]", env=env, root=co)
        return {n.split("#")[0] for n, _ in ws.executions()[n0:]}

    def keys():
        p = ws.run("plan", "--json", "experiment=toy", "outputs=[train_data]", env=env, root=co)
        return {s["stage"]: s["key"] for s in json.loads(p.stdout)["stages"]}

    assert run() == {"train_design", "design_range", "train_data"}
    k0 = keys()
    # 1. comments, blank lines and formatting only: same keys, nothing runs
    sim = co / "stages" / "simulate.py"
    sim.write_text("# a comment at the top\n" + sim.read_text().replace("\n\n\ndef ", "\n\n\n# about this function\ndef ", 1) + "\n# trailing\n")
    _insert_statement(sim, "equilibria", "# a comment inside the body")
    assert keys() == k0
    assert run() == set()
    # 2. the stage's own body: the simulate stage reruns, its upstream does not
    _insert_statement(sim, "equilibria", "_edited_body = 1")
    k1 = keys()
    assert k1["train_data"] != k0["train_data"] and k1["train_design"] == k0["train_design"]
    assert run() == {"train_data"}
    # 3. a helper in another module that the simulation calls (the plant's settle_batch)
    _insert_statement(co / "plants" / "toy.py", "settle_batch", "_edited_helper = 1", cls="ToyPlant")
    k2 = keys()
    assert k2["train_data"] not in (k0["train_data"], k1["train_data"])
    assert k2["train_design"] == k0["train_design"]
    assert run() == {"design_range", "train_data"}   # design_range reads the plant (ctrlrange; auto settles pilots)
    # 4. the same code at another checkout path gives the same keys as this one
    co2 = copy_checkout(tmp_path / "elsewhere" / "checkout2")
    for rel in ("stages/simulate.py", "plants/toy.py"):
        (co2 / rel).write_text((co / rel).read_text())
    complete_conf(co2 / "conf")
    p = ws.run("plan", "--json", "experiment=toy", "outputs=[train_data]",
               env=dict(ws.env, MOTORLAB_CONF=str(co2 / "conf")), root=co2)
    assert {s["stage"]: s["key"] for s in json.loads(p.stdout)["stages"]} == k2


def test_mjcf_include_changes_the_key(tmp_path):
    """Unit level (the MuJoCo plant is a colleague's work in progress): the engine hashes files
    named in a stage's config and their <include>s (pipeline.fingerprint.file_hashes)."""
    from motorlab.pipeline.engine.engine import Engine
    from motorlab.pipeline.engine.fingerprint import file_hashes
    from motorlab.pipeline.engine.graph import Graph
    from motorlab.pipeline.store.store import Store

    d = tmp_path / "model"
    d.mkdir()
    (d / "main.xml").write_text('<mujoco>\n  <include file="arm.xml"/>\n  <worldbody/>\n</mujoco>\n')
    (d / "arm.xml").write_text('<mujoco><worldbody><body name="a"><geom size="0.1"/></body></worldbody></mujoco>\n')
    (d / "unrelated.xml").write_text("<mujoco/>\n")

    def key():
        spec = {"stages": {"sim": {"run": "motorlab.stages.simulate.equilibria",
                                   "with": {"plant": {"_target_": "motorlab.plants.mjcf.MjcfPlant",
                                                      "model": str(d / "main.xml"), "site": "tip"}}}}}
        e = Engine(Graph.from_spec(spec), Store(tmp_path / "store"))
        return e.key("sim"), e.components("sim")["files"]

    k0, files0 = key()
    assert len(files0) == 2, files0                  # main.xml and its include
    assert file_hashes({"m": str(d / "main.xml")}) == files0
    (d / "unrelated.xml").write_text("<mujoco><!-- changed --></mujoco>\n")
    assert key()[0] == k0
    (d / "arm.xml").write_text('<mujoco><worldbody><body name="a"><geom size="0.2"/></body></worldbody></mujoco>\n')
    k1, files1 = key()
    assert k1 != k0 and files1 != files0
    # a nested include is followed too
    (d / "arm.xml").write_text('<mujoco><include file="sub/hand.xml"/></mujoco>\n')
    (d / "sub").mkdir()
    (d / "sub" / "hand.xml").write_text("<mujoco/>\n")
    k2, files2 = key()
    assert len(files2) == 3
    (d / "sub" / "hand.xml").write_text("<mujoco><!-- v2 --></mujoco>\n")
    assert key()[0] == k2        # models are hashed in canonical form: a comment is not a change
    (d / "sub" / "hand.xml").write_text('<mujoco><option timestep="0.001"/></mujoco>\n')
    assert key()[0] != k2        # every value is
