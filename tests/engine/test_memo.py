"""The per-user memo (pipeline/core/memo.py): facts learnt by importing code or reading files are
reused across processes only while what they were learnt from is unchanged, and a fully cached
run imports none of the libraries its stages use."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from motorlab.pipeline.config import components
from motorlab.pipeline.core import memo
from motorlab.pipeline.engine import execution_only as eo
from motorlab.pipeline.engine import fingerprint
from tests.helpers import ROOT, env_for, motorlab


@pytest.fixture
def cache(tmp_path, monkeypatch):
    d = tmp_path / "cache"
    monkeypatch.setenv("MOTORLAB_CACHE", str(d))
    monkeypatch.setattr(memo, "RACY_S", 0.0)   # files written by the test count as settled
    return d


def test_entry_used_only_while_identity_unchanged(cache, tmp_path):
    f = tmp_path / "a.txt"
    f.write_text("one")
    m = memo.Memo("t-identity")
    ident = memo.identity(f.stat())
    m.put("k", ident, {"v": 1})
    m.flush()
    again = memo.Memo("t-identity")            # another process: read from disk
    assert again.get("k", memo.identity(f.stat())) == {"v": 1}
    time.sleep(0.01)
    f.write_text("two")
    assert again.get("k", memo.identity(f.stat())) is None
    assert json.loads((cache / "t-identity.json").read_text())["v"] == 1


def test_recent_file_is_not_settled(tmp_path, monkeypatch):
    f = tmp_path / "new.txt"
    f.write_text("x")
    monkeypatch.setattr(memo, "RACY_S", 2.0)
    assert not memo.settled(f.stat())
    old = time.time() - 10
    os.utime(f, (old, old))
    assert not memo.settled(f.stat()), "ctime is now: a back-dated mtime must not make it settled"


def test_off_writes_nothing(tmp_path, monkeypatch):
    monkeypatch.setenv("MOTORLAB_CACHE", "off")
    m = memo.Memo("t-off")
    m.put("k", [1], 2)
    m.flush()
    assert m.get("k", [1]) is None
    assert memo.cache_dir() is None


def _plant_module(dirpath: Path, body: str) -> None:
    (dirpath / "memo_plant_mod.py").write_text(textwrap.dedent(body))


def _plant_source(check_config: str, imports: str = "from pathlib import Path") -> str:
    """A stand-in plant class ``P`` (the facts plan reads: settle, activation_bounds,
    model_files) whose ``check_config`` classmethod is ``check_config`` (indented source)."""
    return (f"{imports}\n\nclass P:\n    def settle(self): ...\n    def activation_bounds(self): ...\n"
            f"    def model_files(self): ...\n\n    @classmethod\n{check_config}")


PLANT = _plant_source('''    def check_config(cls, model):
        names = Path(model).read_text().split()
        return names, [str(Path(model).resolve())]
''')


def test_plant_info_follows_model_file_and_code(cache, tmp_path, monkeypatch):
    pkg = tmp_path / "code"
    pkg.mkdir()
    _plant_module(pkg, PLANT)
    monkeypatch.syspath_prepend(str(pkg))
    fingerprint.clear_caches()
    model = tmp_path / "arm.txt"
    model.write_text("m1 m2")
    params = json.dumps({"model": str(model)})
    components._plant_info_at.cache_clear()
    assert components._plant_info("memo_plant_mod.P", params)[0] == ("m1", "m2")
    assert (cache / "components.json").exists() or components._FACTS._dirty
    # the model file changes: the memo must not answer
    time.sleep(0.01)
    model.write_text("m1 m2 m3")
    components._plant_info_at.cache_clear()
    assert components._plant_info("memo_plant_mod.P", params)[0] == ("m1", "m2", "m3")
    # the code changes (another answer for the same file): the memo must not answer
    _plant_module(pkg, PLANT.replace("split()", "split()[:1]"))
    sys.modules.pop("memo_plant_mod", None)
    fingerprint.clear_caches()
    components._plant_info_at.cache_clear()
    assert components._plant_info("memo_plant_mod.P", params)[0] == ("m1",)


def test_class_facts_and_execution_only_follow_code(cache, tmp_path, monkeypatch):
    pkg = tmp_path / "code2"
    pkg.mkdir()
    (pkg / "memo_comp_mod.py").write_text("class C:\n    execution_only = ('a',)\n")
    monkeypatch.syspath_prepend(str(pkg))
    fingerprint.clear_caches()
    eo.execution_only.cache_clear()
    assert eo.execution_only("memo_comp_mod.C") == {"a"}
    assert components.class_facts("memo_comp_mod.C") == {"plant": False, "check_at_plan": False}
    (pkg / "memo_comp_mod.py").write_text("class C:\n    execution_only = ('b',)\n    _check_at_plan_ = True\n")
    sys.modules.pop("memo_comp_mod", None)
    fingerprint.clear_caches()
    eo.execution_only.cache_clear()
    assert eo.execution_only("memo_comp_mod.C") == {"b"}
    assert components.class_facts("memo_comp_mod.C")["check_at_plan"] is True


def _imported(stderr: str) -> set[str]:
    out = set()
    for line in stderr.splitlines():
        if line.startswith("import time:") and "|" in line:
            out.add(line.rsplit("|", 1)[1].strip().split(".")[0])
    return out


def test_cached_rerun_imports_no_stage_library(tmp_path):
    """A fully cached run answers from the store and the memo: scikit-learn, SciPy, pandas and
    MuJoCo (what the stages import) are not imported, and every stage is reported cached."""
    counter = tmp_path / "counter"
    env = env_for(tmp_path / "store", counter, MOTORLAB_CACHE=str(tmp_path / "cache"))
    motorlab("run", "experiment=bench10", env=env, cwd=tmp_path)
    ran = (counter / "executions.log").read_text().splitlines()
    assert len(ran) >= 13, ran   # the check below sees executions at all
    time.sleep(memo.RACY_S + 0.1)   # the store's files written above settle (git's racy rule)
    motorlab("run", "experiment=bench10", env=env, cwd=tmp_path)   # fills the memo
    env2 = dict(env, PYTHONPATH=str(ROOT) + os.pathsep + env.get("PYTHONPATH", ""))
    p = subprocess.run([sys.executable, "-X", "importtime", "-m", "motorlab.pipeline", "run",
                        "experiment=bench10"], cwd=tmp_path, env=env2, capture_output=True, text=True,
                       timeout=600)
    assert p.returncode == 0, p.stderr[-2000:]
    assert "report:" in p.stdout
    imported = _imported(p.stderr)
    assert "hydra" in imported   # the check sees imports at all
    assert not imported & {"sklearn", "scipy", "pandas", "mujoco", "matplotlib", "numba"}, imported
    assert (counter / "executions.log").read_text().splitlines() == ran, "a stage ran again"


def test_rerun_rewrites_no_unchanged_report_file(tmp_path):
    """Into the same run directory, a cached rerun leaves every report file whose bytes are
    unchanged untouched (its mtime too); files with new content (provenance's wall time) are
    rewritten."""
    env = env_for(tmp_path / "store", MOTORLAB_CACHE=str(tmp_path / "cache"))
    out = tmp_path / "run"
    motorlab("run", "experiment=bench10", f"hydra.run.dir={out}", env=env, cwd=tmp_path)
    files = {p: (p.stat().st_mtime_ns, p.read_bytes()) for p in (out / "report").rglob("*") if p.is_file()}
    csvs = [p for p in files if p.suffix == ".csv"]
    assert csvs
    time.sleep(0.05)
    motorlab("run", "experiment=bench10", f"hydra.run.dir={out}", env=env, cwd=tmp_path)
    for p, (mtime, data) in files.items():
        if p.read_bytes() == data:
            assert p.stat().st_mtime_ns == mtime, f"{p.name} rewritten with the same bytes"
    assert all(p.stat().st_mtime_ns == files[p][0] for p in csvs)
    assert (out / "report" / "provenance.json").read_bytes() != files[out / "report" / "provenance.json"][1]


def _conf(d: Path, value: str, extra: str = "") -> None:
    d.mkdir(parents=True, exist_ok=True)
    (d / "config.yaml").write_text(f"a: {value}\nb: ${{a}}\n{extra}")


def test_composed_config_follows_its_files(cache, tmp_path, monkeypatch):
    from motorlab.pipeline.config import compose_memo
    from motorlab.pipeline.config.compose import Source

    conf = tmp_path / "conf"
    _conf(conf, "1")
    src = Source(primary=str(conf))
    calls = []
    real = compose_memo.compose
    monkeypatch.setattr(compose_memo, "compose", lambda *a, **k: calls.append(a) or real(*a, **k))
    assert compose_memo.compose_plain([], src)["b"] == 1
    assert compose_memo.compose_plain([], src)["b"] == 1
    assert len(calls) == 1, "the second compose came from the memo"
    assert compose_memo.compose_plain(["a=2"], src)["b"] == 2   # other overrides: composed
    assert len(calls) == 2
    time.sleep(0.01)
    _conf(conf, "3")                                             # a changed file: composed
    assert compose_memo.compose_plain([], src)["b"] == 3
    (conf / "group").mkdir()
    (conf / "group" / "x.yaml").write_text("c: 1\n")             # an added file: composed
    n = len(calls)
    compose_memo.compose_plain([], src)
    assert len(calls) == n + 1


def test_time_dependent_config_is_not_memoised(cache, tmp_path, monkeypatch):
    from motorlab.pipeline.config import compose_memo
    from motorlab.pipeline.config.compose import Source

    conf = tmp_path / "conf"
    _conf(conf, "1", "when: ${now:%H-%M-%S-%f}\n")
    src = Source(primary=str(conf))
    calls = []
    real = compose_memo.compose
    monkeypatch.setattr(compose_memo, "compose", lambda *a, **k: calls.append(a) or real(*a, **k))
    compose_memo.compose_plain([], src)
    compose_memo.compose_plain([], src)
    assert len(calls) == 2


LOCATED = _plant_source('''    def check_config(cls):
        here = Path(__file__).resolve().parent
        return ["a"], [str(here / "model.xml")]
''')


def test_memo_answers_for_the_checkout_it_was_learnt_in(cache, tmp_path, monkeypatch):
    """Two copies of the same plant code (two checkouts: the same keys by design) report their
    own model files: a fact memoised in one must not answer for the other (regression: a memoised
    plant's absolute model-file paths came from another checkout and changed its keys)."""
    for d in ("one", "two"):
        (tmp_path / d).mkdir()
        (tmp_path / d / "memo_located_mod.py").write_text(LOCATED)
        (tmp_path / d / "model.xml").write_text("<mujoco/>")
    got = []
    for d in ("one", "two"):
        monkeypatch.syspath_prepend(str(tmp_path / d))
        sys.modules.pop("memo_located_mod", None)
        fingerprint.clear_caches()
        components._plant_info_at.cache_clear()
        got.append(components._plant_info("memo_located_mod.P", "{}")[1])
    assert got[0] == (str(tmp_path / "one" / "model.xml"),)
    assert got[1] == (str(tmp_path / "two" / "model.xml"),)


RESOLVING = _plant_source('''    def check_config(cls, model):
        path = next(c for c in file_candidates(model) if c.is_file()).resolve()
        return path.read_text().split(), [str(path)]
''', imports="from motorlab._paths import file_candidates")


def test_memo_follows_where_a_relative_model_name_resolves(cache, tmp_path, monkeypatch):
    """A relative model name resolves against the project root before the working directory: a
    file appearing there changes which file the config names, with every file the memo recorded
    unchanged. The memo must not answer with the other file (regression: it did, and the plant's
    ``_files_`` then came from a copy elsewhere and changed the stage's key: CI of 9ed742f)."""
    pkg, proj, work = (tmp_path / d for d in ("code", "proj", "work"))
    for d in (pkg, proj, work):
        d.mkdir()
    (pkg / "memo_resolving_mod.py").write_text(RESOLVING)
    monkeypatch.syspath_prepend(str(pkg))
    monkeypatch.chdir(work)
    monkeypatch.setenv("MOTORLAB_PROJECT_ROOT", str(proj))
    (work / "arm.xml").write_text("w1 w2")
    params = json.dumps({"model": "arm.xml"})
    fingerprint.clear_caches()
    components._plant_info_at.cache_clear()
    assert components._plant_info("memo_resolving_mod.P", params) == (("w1", "w2"), (str(work / "arm.xml"),))
    (proj / "arm.xml").write_text("p1")             # now found first
    components._plant_info_at.cache_clear()           # another process
    assert components._plant_info("memo_resolving_mod.P", params) == (("p1",), (str(proj / "arm.xml"),))


def test_composed_config_from_the_memo_keeps_key_order(cache, tmp_path):
    """Mapping order is the order of stages, controllers and table rows: a memoised config has
    it as composed (regression: the memo sorted keys, and a composite's stage order changed
    between two builds of one process)."""
    from motorlab.pipeline.config import compose_memo
    from motorlab.pipeline.config.compose import Source

    conf = tmp_path / "conf"
    conf.mkdir()
    (conf / "config.yaml").write_text("zeta: 1\nalpha: {passive: 1, baseline: 2}\nmid: 3\n")
    src = Source(primary=str(conf))
    first = compose_memo.compose_plain([], src)
    again = compose_memo.compose_plain([], src)
    assert list(first) == list(again) == ["zeta", "alpha", "mid"]
    assert list(again["alpha"]) == ["passive", "baseline"]
    assert compose_memo._COMPOSED.get(compose_memo._key([], src), compose_memo._path_ident()) is not None


EXPERIMENTS = sorted(p.stem for p in (ROOT / "conf" / "experiment").glob("*.yaml"))


@pytest.mark.parametrize("experiment", EXPERIMENTS)
def test_every_shipped_experiment_is_composed_from_the_memo(experiment):
    """Every interpolation call in a shipped experiment is one the composed-config memo trusts,
    so a cached rerun composes none of its parts again (regression: ``${motorlab_params:…}``, the
    design_range stage's, was not in the list, and every experiment with that stage — the
    thesis's chapter 4 and 5 parts, bench10 — was composed by Hydra in every process)."""
    from omegaconf import OmegaConf

    from motorlab.pipeline.config import compose_memo
    from motorlab.pipeline.config.compose import Source, compose

    full = compose([f"experiment={experiment}"], Source(), with_hydra=True)
    if not compose_memo._pure(full):
        node = OmegaConf.to_container(full, resolve=False)
        node.pop("hydra", None)
        calls = sorted({c for _, c in compose_memo._CALL.findall(json.dumps(node))})
        pytest.fail(f"experiment={experiment}: an interpolation the memo does not trust, among {calls}")


def test_stage_graph_drawn_once_per_graph_and_marks(cache, monkeypatch):
    """A fully cached rerun's report shows the same stage graphs: their PNGs come from the
    per-user cache, without matplotlib (regression: ten graphs redrawn in every cached rerun of
    the thesis, a quarter of its time); other marks or another graph are drawn."""
    from types import SimpleNamespace

    from motorlab.pipeline.results import figures

    node = lambda *ups: SimpleNamespace(inputs={"x": list(ups)} if ups else {})   # noqa: E731
    sub = SimpleNamespace(order=["a", "b"], nodes={"a": node(), "b": node("a")})
    marks = [SimpleNamespace(stage="a", status="cached"), SimpleNamespace(stage="b", status="run")]
    first = figures.graph_png(sub, marks)
    assert first.startswith(b"\x89PNG")
    drawn = []
    real = figures._draw_graph
    monkeypatch.setattr(figures, "_draw_graph", lambda *a: drawn.append(a) or real(*a))
    assert figures.graph_png(sub, marks) == first and drawn == []
    other = figures.graph_png(sub, [SimpleNamespace(stage="a", status="cached"), SimpleNamespace(stage="b", status="cached")])
    assert len(drawn) == 1 and other != first
    monkeypatch.setenv("MOTORLAB_CACHE", "off")
    assert figures.graph_png(sub, marks) == first and len(drawn) == 2   # memo off: drawn, the same picture
