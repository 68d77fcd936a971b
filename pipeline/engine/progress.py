"""What a run shows while it works: progress bars or lines, the run's stage line with an ETA, and
library warnings counted per stage.

The ETA of a stage comes from the store: the compute time recorded when the same stage (same
experiment and stage name) was last committed, else the time last recorded for the same stage
function at the same scale (``<store>/index/timings/``, written after every computed stage);
stages with neither are counted, not guessed; a stage with progress lines adds its own ETA from
its chunk rate."""
from __future__ import annotations

import hashlib
import json
import logging
import os
import sys
import time
import warnings
from contextlib import contextmanager
from typing import Any, Iterator

log = logging.getLogger("motorlab")


def progress_mode() -> str:
    """``bar`` (tqdm, on a terminal), ``lines`` (plain periodic log lines) or ``off``.

    ``MOTORLAB_PROGRESS``: ``0`` off, ``bar``/``lines`` to force one, unset/``1``: bars on a
    terminal, lines otherwise (logs and pipes never get ``\\r`` fragments)."""
    env = os.environ.get("MOTORLAB_PROGRESS", "").strip().lower()
    if env in ("0", "off", "false", "no"):
        return "off"
    if env in ("bar", "lines"):
        return env
    try:
        return "bar" if sys.stderr.isatty() else "lines"
    except (AttributeError, ValueError):
        return "lines"


def _dur(t: float) -> str:
    return f"{t:.0f} s" if t < 120 else f"{t / 60:.1f} min"


class LineProgress:
    """A tqdm-like counter that logs ``stage: desc n/total (p%, t s, ETA e)`` at most every
    ``every`` seconds; the ETA is the remaining count at the rate so far."""

    def __init__(self, total: int | None, desc: str, every: float = 10.0):
        self.total, self.desc, self.every, self.n = total, desc, every, 0
        self._t0 = self._last = time.monotonic()
        self._n0: int | None = None   # the count when counting started (cached chunks excluded)

    def update(self, n: int = 1) -> None:
        if self._n0 is None:
            self._n0, self._t0 = self.n + n, time.monotonic()   # the first update: already done
        self.n += n
        now = time.monotonic()
        if now - self._last >= self.every:
            self._last = now
            log.info("%s", self._line(now))

    def eta(self, now: float) -> str | None:
        done = self.n - (self._n0 or 0)
        if not self.total or done <= 0:
            return None
        return _dur((now - self._t0) * (self.total - self.n) / done)

    def _line(self, now: float) -> str:
        if self.total:
            eta = self.eta(now)
            return (f"{self.desc} {self.n}/{self.total} ({100 * self.n / self.total:.0f}%, "
                    f"{now - self._t0:.0f} s{', ETA ' + eta if eta else ''})")
        return f"{self.desc} {self.n} ({now - self._t0:.0f} s)"

    def set_postfix(self, *a: Any, **k: Any) -> None:
        pass

    def set_description(self, desc: str, *a: Any, **k: Any) -> None:
        self.desc = desc

    def close(self) -> None:
        pass


class _Off(LineProgress):
    def update(self, n: int = 1) -> None:
        self.n += n


def tqdm_progress(stage: str):
    mode = progress_mode()

    @contextmanager
    def progress(total: int | None = None, desc: str = "") -> Iterator[Any]:
        label = f"{stage}{': ' + desc if desc else ''}"
        if mode == "bar":
            from tqdm.auto import tqdm

            bar = tqdm(total=total, desc=label, file=sys.stderr, mininterval=0.5, leave=False,
                       dynamic_ncols=True)
        else:
            bar = LineProgress(total, label) if mode == "lines" else _Off(total, label)
        try:
            yield bar
        finally:
            bar.close()

    return progress


# -- timing records: the ETA of a stage never run under this key ----------------------------------
def _timing_path(store: Any, run: str, scale: str) -> Any:
    h = hashlib.sha256(f"{run}@{scale}".encode()).hexdigest()[:24]
    return f"index/timings/{h}.json"   # beside the stage index (a store directory of its own layout)


def timing_record(store: Any, run: str, scale: str, compute_s: float | None = None) -> float | None:
    """Read (``compute_s`` None) or write the last compute time of stage function ``run`` at
    ``scale`` in ``<store>/index/timings/``. Never raises."""
    rel = _timing_path(store, run, scale)
    if compute_s is not None:
        store.write_record(rel, {"run": run, "scale": scale, "compute_s": float(compute_s),
                                 "at": time.time()})
        return compute_s
    try:
        t = json.loads((store.root / rel).read_text()).get("compute_s")
        return float(t) if isinstance(t, (int, float)) else None
    except (OSError, ValueError, AttributeError):
        return None


class RunProgress:
    """The overall line of a run: ``stage 7/12 select_schedule, 3 cached, ETA 40 s (this stage
    12 s)``. The run's ETA sums the recorded compute times of the remaining stages (see
    :meth:`eta`)."""

    def __init__(self, engine: Any, needed: list[str], cached: dict[str, bool], parallel: int = 1):
        self.engine, self.needed, self.cached = engine, needed, cached
        self.parallel = max(1, int(parallel))   # stages computed at once (executor.stages)
        self.n_cached = sum(cached.values())
        self.todo = [n for n in needed if not cached[n]]
        self.prior = {n: engine.previous_compute_s(n) for n in self.todo}
        self.done = 0

    def _refresh(self, remaining: list[str]) -> None:
        """A stage whose key this run has computed already costs nothing; one with no time yet
        may have one now (the same function at the same scale just ran)."""
        done = getattr(self.engine, "computed_keys", {})
        for n in remaining:
            if self.engine.key(n) in done:
                self.prior[n] = 0.0
            elif self.prior.get(n) is None:
                self.prior[n] = self.engine.previous_compute_s(n)

    def eta(self, remaining: list[str]) -> str:
        """The remaining stages' recorded times summed; stages with no recorded time are
        counted, not guessed (``ETA 40 s + 3 stages never timed here``)."""
        self._refresh(remaining)
        if not remaining:
            return "0 s"
        known = [self.prior[n] for n in remaining if self.prior.get(n) is not None]
        unknown = len(remaining) - len(known)
        if not known:
            return "? (no earlier run of these stages in this store)"
        # n stages at a time: the sum spread over them, never less than the longest stage
        t = _dur(max(sum(known) / min(self.parallel, len(remaining)), max(known)))
        return t if not unknown else f"{t} + {unknown} stage{'s' if unknown > 1 else ''} never timed here"

    def start(self, name: str, remaining: list[str] | None = None) -> None:
        """Log the run's line as ``name`` starts. ``remaining``: the stages not finished yet
        (concurrent runs; default: those after ``name`` in run order)."""
        i = self.needed.index(name) + 1
        if remaining is None:
            rest = self.todo[self.todo.index(name):] if name in self.todo else []
        else:
            rest = remaining
        own = self.prior.get(name)
        log.info("stage %d/%d %s, %d cached, ETA %s%s", i, len(self.needed), name, self.n_cached,
                 self.eta(rest), f" (this stage {_dur(own)})" if own is not None and len(rest) > 1 else "")


# -- library warnings: one line per stage on the console, the full text in the job log ------------
class StageWarnings:
    """Collects the warnings a stage raises (``with StageWarnings(name):``); on exit logs one
    line counting them by category, and writes each distinct warning in full to the log files
    (Hydra's job log) only."""

    def __init__(self, stage: str):
        self.stage = stage
        self._cm = warnings.catch_warnings(record=True)
        self.caught: list[warnings.WarningMessage] = []

    def __enter__(self) -> "StageWarnings":
        self.caught = self._cm.__enter__()
        warnings.simplefilter("always")
        return self

    def __exit__(self, *exc: Any) -> None:
        self._cm.__exit__(*exc)
        if self.caught:
            self.report()

    def counts(self) -> dict[str, int]:
        out: dict[str, int] = {}
        for w in self.caught:
            out[w.category.__name__] = out.get(w.category.__name__, 0) + 1
        return out

    def report(self) -> None:
        files = [h for h in logging.getLogger().handlers
                 if isinstance(h, logging.FileHandler) and h.baseFilename != os.devnull]
        where = f"full text in {files[0].baseFilename}" if files else "rerun with -v for the text"
        summary = ", ".join(f"{n} {c}" for c, n in sorted(self.counts().items()))
        log.warning("%s: %s (%s)", self.stage, summary, where)
        seen: set[str] = set()
        for w in self.caught:
            text = warnings.formatwarning(w.message, w.category, w.filename, w.lineno).rstrip()
            if text in seen:
                continue
            seen.add(text)
            rec = log.makeRecord(log.name, logging.WARNING, w.filename, w.lineno,
                                 "%s: %s", (self.stage, text), None)
            for h in files:
                h.handle(rec)
            if not files:
                log.debug("%s: %s", self.stage, text)
