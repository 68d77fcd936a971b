"""Issue 27, item 5: what a run shows while it works — an ETA from the store's timing records
(by stage function and scale), else from the chunk rate; library warnings counted in one line
per stage with the full text in the job log; the cache log says where a result came from."""
from __future__ import annotations

import logging
import warnings

from motorlab.pipeline.engine.progress import LineProgress, RunProgress, StageWarnings, timing_record
from motorlab.pipeline.store.store import Store


def test_timing_records_by_function_and_scale(tmp_path):
    store = Store(tmp_path / "store")
    assert timing_record(store, "motorlab.stages.fit.inverse", "quick") is None
    timing_record(store, "motorlab.stages.fit.inverse", "quick", 12.5)
    assert timing_record(store, "motorlab.stages.fit.inverse", "quick") == 12.5
    assert timing_record(store, "motorlab.stages.fit.inverse", "thesis") is None


class _Engine:
    def __init__(self, times, keys, computed=()):
        self.times, self.keys, self.computed_keys = times, keys, {k: "x" for k in computed}

    def previous_compute_s(self, n):
        return self.times.get(n)

    def key(self, n):
        return self.keys[n]


def test_eta_sums_known_times_and_counts_the_unknown():
    eng = _Engine({"a": 30.0, "b": 60.0}, {"a": "ka", "b": "kb", "c": "kc"})
    p = RunProgress(eng, ["a", "b", "c"], {"a": False, "b": False, "c": False})
    assert p.eta(["a", "b", "c"]) == "90 s + 1 stage never timed here"
    assert p.eta(["a", "b"]) == "90 s"
    eng.times["c"] = 300.0                      # timed meanwhile (same function, same scale)
    assert p.eta(["c"]) == "5.0 min"
    eng.computed_keys["kb"] = "a"               # b's key was computed earlier in this run
    assert p.eta(["b"]) == "0 s"
    assert RunProgress(_Engine({}, {"x": "k"}), ["x"], {"x": False}).eta(["x"]).startswith("?")


def test_line_progress_eta_from_the_chunk_rate(monkeypatch):
    import motorlab.pipeline.engine.progress as prog

    now = [100.0]
    monkeypatch.setattr(prog.time, "monotonic", lambda: now[0])
    bar = LineProgress(1000, "train_data: chunks", every=1e9)
    bar.update(200)                     # cached chunks at start: not part of the rate
    now[0] += 10.0
    bar.update(200)                     # 200 rows in 10 s → 600 left → 30 s
    assert bar.eta(now[0]) == "30 s"
    assert "ETA 30 s" in bar._line(now[0])


def test_warnings_are_counted_in_one_line_and_kept_whole_in_the_log(tmp_path, caplog):
    from sklearn.exceptions import ConvergenceWarning

    log_file = tmp_path / "job.log"
    fh = logging.FileHandler(log_file)
    root = logging.getLogger()
    root.addHandler(fh)
    try:
        with caplog.at_level(logging.INFO, logger="motorlab"):
            with StageWarnings("table_4_2/predictor"):
                for _ in range(12):
                    warnings.warn("lbfgs failed to converge (status=1)", ConvergenceWarning)
                warnings.warn("a deprecated thing", FutureWarning)
    finally:
        root.removeHandler(fh)
        fh.close()
    lines = [r.getMessage() for r in caplog.records if "predictor" in r.getMessage()]
    summary = [ln for ln in lines if "12 ConvergenceWarning" in ln]
    assert len(summary) == 1 and "1 FutureWarning" in summary[0] and str(log_file) in summary[0]
    text = log_file.read_text()
    assert text.count("ConvergenceWarning: lbfgs failed to converge (status=1)") == 1   # each distinct text once
    assert "a deprecated thing" in text


def test_warnings_of_sharded_chunks_in_worker_processes_are_counted(tmp_path, caplog):
    """A sharded stage's chunks run in spawned worker processes; their library warnings used to
    vanish there (only the parent's were counted). Now each worker returns what it caught and
    the parent counts it in the stage's one line."""
    import numpy as np

    from motorlab.pipeline.engine.engine import Engine
    from motorlab.pipeline.engine.graph import Graph

    spec = {"stages": {
        "d": {"run": "motorlab.stages.design.sample", "with": {"kind": "uniform", "n": 40, "dim": 2}},
        "s": {"run": "tests.engine._warn_stage.noisy", "inputs": {"design": "d"},
              "shard": {"input": "design", "size": 10}}}}
    engine = Engine(Graph.from_spec(spec), Store(tmp_path / "store"),
                    executor={"kind": "local", "workers": 2})
    with caplog.at_level(logging.INFO, logger="motorlab"):
        out = engine.run(["s"])["s"]
    assert out["x"].shape == (40, 2) and np.all(out["x"] <= 2.0)
    summary = [r.getMessage() for r in caplog.records if r.getMessage().startswith("s: ")
               and "ConvergenceWarning" in r.getMessage()]
    assert len(summary) == 1 and "4 ConvergenceWarning" in summary[0], summary
