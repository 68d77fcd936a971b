"""Item 4 of issue 13: every verb parses its own arguments, explains them, exits 0/1/2, is quiet
on a closed pipe and on Ctrl-C, and never prints a raw traceback for a user error."""
from __future__ import annotations

import signal
import subprocess
import time

import pytest

from motorlab.pipeline.cli.main import VERBS
from tests.cli.conftest import BIN, ml
from tests.cli.test_hydra_flags import _nothing_ran

# exit code of each verb with no arguments at all (the default store is the test's, which does not
# exist yet: verify and gc refuse a directory that is not a store, issue 15)
BARE = {"run": 2, "plan": 2, "key": 2, "export": 2, "pin": 2, "show": 2, "import": 2,
        "verify": 2, "gc": 2}


def test_every_verb_is_covered():
    assert set(BARE) <= set(VERBS), set(BARE) - set(VERBS)


@pytest.mark.parametrize("verb", sorted(BARE))
def test_help_bad_option_and_no_arguments(ws, verb):
    store, counter, cwd, env = ws
    p = ml(verb, "--help", env=env, cwd=cwd)
    assert p.returncode == 0, p.stderr
    assert "Traceback" not in p.stdout + p.stderr
    if verb != "run":   # run --help is Hydra's application help (tested with the Hydra flags)
        assert p.stdout.startswith(f"usage: motorlab {verb}"), p.stdout
        actions = [a for a in __import__("motorlab.pipeline.cli.main", fromlist=["_parser"])._parser(VERBS[verb])._actions]
        for a in actions:   # every option is explained
            assert a.help, (verb, a.option_strings or a.dest)
            for s in a.option_strings:
                assert s in p.stdout, (verb, s)
    p = ml(verb, "--no-such-option", env=env, cwd=cwd)
    assert p.returncode == 2, (verb, p.returncode, p.stderr)
    assert "Traceback" not in p.stderr and ("--no-such-option" in p.stderr or "required" in p.stderr)
    p = ml(verb, env=env, cwd=cwd)
    assert p.returncode == BARE[verb], (verb, p.returncode, p.stderr)
    assert "Traceback" not in p.stdout + p.stderr
    if BARE[verb] == 2:
        assert p.stderr.strip(), verb
    if verb in ("run", "plan", "key"):
        assert "experiment=NAME" in p.stderr and "table_4_1" in p.stderr and "toy" in p.stderr


def _piped(args: list[str], env, cwd) -> subprocess.CompletedProcess:
    cmd = " ".join([str(BIN)] + args) + " | head -1; echo \"status=${PIPESTATUS[0]}\" >&2"
    return subprocess.run(["bash", "-c", cmd], cwd=cwd, env=env, capture_output=True, text=True, timeout=600)


@pytest.mark.parametrize("args", [["--help"], ["run", "--help"], ["run", "--cfg", "all", "experiment=toy"],
                                  ["plan", "--help"], ["plan", "experiment=toy"], ["key", "experiment=toy"], ["gc", "--help"]])
def test_closed_pipe_is_quiet(ws, args):
    store, counter, cwd, env = ws
    p = _piped(args, env, cwd)
    assert "Traceback" not in p.stderr and "BrokenPipe" not in p.stderr, p.stderr
    status = int(p.stderr.strip().splitlines()[-1].split("=")[1])
    assert status in (0, 141), p.stderr
    assert p.stdout.strip(), args


def test_top_level(ws):
    store, counter, cwd, env = ws
    p = ml("--help", env=env, cwd=cwd)
    assert p.returncode == 0
    for word in list(BARE) + ["MOTORLAB_PROGRESS", "MOTORLAB_STORE", "MOTORLAB_CONF", "exit codes", "130"]:
        assert word in p.stdout, word
    p = ml(env=env, cwd=cwd)
    assert p.returncode == 2 and "usage: motorlab" in p.stderr
    p = ml("frobnicate", env=env, cwd=cwd)
    assert p.returncode == 2 and "unknown command 'frobnicate'" in p.stderr and "plan" in p.stderr


def test_user_errors_keep_hydras_whole_hint(ws):
    store, counter, cwd, env = ws
    p = ml("plan", "experiment=toy", "learner=knn,rf", env=env, cwd=cwd)
    assert p.returncode == 2 and "add --multirun" in p.stderr and "Traceback" not in p.stderr
    p = ml("run", "experiment=toy", "learner=nope", env=env, cwd=cwd)   # one line, every option (issue 27)
    assert p.returncode == 2 and "Traceback" not in p.stderr and len(p.stderr.strip().splitlines()) == 1
    for opt in ("knn", "lsh", "mlp", "rf", "kriging"):
        assert f" {opt}," in p.stderr or f" {opt})" in p.stderr, (opt, p.stderr)
    p = ml("pin", "x", "experiment=toy", "seed=abc", env=env, cwd=cwd)
    assert p.returncode == 2 and p.stderr.strip() == \
        "motorlab: error: seed: expected a non-negative integer, got 'abc'", p.stderr
    p = ml("key", "-m", "experiment=toy", "+typo=1,2", env=env, cwd=cwd)
    assert p.returncode == 2 and "typo" in p.stderr and "Traceback" not in p.stderr


def test_a_failed_run_exits_1_with_its_log(ws):
    store, counter, cwd, env = ws
    p = ml("run", "experiment=toy", "plant.nan_above=0.5", env=env, cwd=cwd)
    assert p.returncode == 1, p.stderr
    assert "Traceback" not in p.stderr
    last = p.stderr.strip().splitlines()[-1]
    assert last.startswith("motorlab: error:") and "(log: " in last
    log = last.rsplit("(log: ", 1)[1].rstrip(")")
    assert "Traceback" in open(log).read()   # the full traceback is in the job's log file


def test_ctrl_c_prints_one_line_and_exits_130(ws):
    store, counter, cwd, env = ws
    env = dict(env, MOTORLAB_PROGRESS="lines")
    proc = subprocess.Popen([str(BIN), "run", "experiment=toy", "scale.n_train=400000", "scale.chunk=400000",
                             "executor.workers=1"], cwd=cwd, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            # a shell's background job (`.ci/run &`) ignores SIGINT and so would
                            # the run it starts: give the run a terminal's default disposition
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.time() + 120
    assert proc.stdout is not None
    for line in proc.stdout:   # wait until a stage is computing
        if "train_data: running" in line or time.time() > deadline:
            break
    time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, (proc.returncode, err, out[-3000:])
    assert "Traceback" not in err and err.strip().splitlines()[-1] == "motorlab: interrupted", err


def test_a_binary_experiment_file_is_named(ws):
    """Issue 15, item 10: a binary file as an experiment YAML -> one line naming the file, exit 2."""
    store, counter, cwd, env = ws
    (cwd / "conf" / "experiment").mkdir(parents=True)
    bad = cwd / "conf" / "experiment" / "bad.yaml"
    bad.write_bytes(bytes(range(128, 256)) * 3)
    p = ml("run", "-cd", "conf", "experiment=bad", env=env, cwd=cwd)
    assert p.returncode == 2, p.stderr
    assert "Traceback" not in p.stderr and len(p.stderr.strip().splitlines()) == 1, p.stderr
    assert str(bad) in p.stderr and "UTF-8" in p.stderr, p.stderr
    _nothing_ran(counter, cwd)


def test_an_output_dir_that_cannot_be_created_is_refused_before_running(ws, tmp_path):
    """Issue 15, item 10: an unwritable / uncreatable hydra.run.dir -> one line, exit 2, nothing run."""
    store, counter, cwd, env = ws
    blocker = tmp_path / "a_file"
    blocker.write_text("not a directory")
    for args in (["experiment=toy", f"hydra.run.dir={blocker}/run"],
                 ["-m", "experiment=toy", "seed=0,1", f"hydra.sweep.dir={blocker}/sweep"]):
        p = ml("run", *args, env=env, cwd=cwd)
        assert p.returncode == 2, p.stderr
        assert "Traceback" not in p.stderr and "hydra." in p.stderr and str(blocker) in p.stderr, p.stderr
    _nothing_ran(counter, cwd)
