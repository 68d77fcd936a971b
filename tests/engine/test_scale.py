"""Scale-out: sharded simulate survives SIGKILL, packs move stores, launchers share upstream work."""
from __future__ import annotations

import importlib.util
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from motorlab.pipeline.store.store import Store
from tests import forkrun
from tests.helpers import ROOT, copy_checkout, env_for, executions, motorlab, plan

BIG = ["experiment=toy", "scale.n_train=16000", "scale.chunk=400", "executor.workers=1"]


def _train_data(store: Path, key: str) -> dict:
    return Store(store).load(key)


def test_sigkill_mid_shard_then_rerun_computes_only_missing(tmp_path):
    store, counter, cwd = tmp_path / "store", tmp_path / "counter", tmp_path / "cwd"
    cwd.mkdir()
    env = env_for(store, counter)
    env["PYTHONPATH"] = str(ROOT)
    proc = subprocess.Popen([sys.executable, "-m", "motorlab.pipeline", "run", *BIG], cwd=cwd, env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.time() + 120
    while time.time() < deadline:
        done = [n for n, _ in executions(counter) if n.startswith("train_data#chunk")]
        if len(done) >= 5:
            break
        if proc.poll() is not None:
            pytest.fail("run finished before it could be killed")
        time.sleep(0.005)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    before = [k for n, k in executions(counter) if n.startswith("train_data#chunk")]
    assert 5 <= len(before) < 40
    motorlab("run", *BIG, env=env, cwd=cwd)
    after = [k for n, k in executions(counter) if n.startswith("train_data#chunk")]
    new = after[len(before):]
    assert len(new) == 40 - len(before), (len(before), len(new))
    assert not set(new) & set(before)
    # bit-identical to an uninterrupted run with another chunking
    st = plan(*BIG, env=env, cwd=cwd)
    key = st["train_data"]["key"]
    other, ocounter = tmp_path / "other", tmp_path / "oc"
    env2 = env_for(other, ocounter)
    motorlab("run", "experiment=toy", "scale.n_train=16000", "scale.chunk=16000", env=env2, cwd=cwd)
    a, b = _train_data(store, key), _train_data(other, key)
    for k in ("u", "q", "converged", "steps"):
        assert np.array_equal(a[k], b[k]), k


def test_local_process_executor_matches_in_process(tmp_path):
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    s1, s2 = tmp_path / "s1", tmp_path / "s2"
    base = ["experiment=toy", "scale.n_train=3000", "scale.chunk=1000"]
    motorlab("run", *base, "executor.workers=2", env=env_for(s1), cwd=cwd)
    motorlab("run", *base, "executor.workers=1", env=env_for(s2), cwd=cwd)
    key = plan(*base, env=env_for(s1), cwd=cwd)["train_data"]["key"]
    a, b = _train_data(s1, key), _train_data(s2, key)
    assert all(np.array_equal(a[k], b[k]) for k in a)


def test_export_import_elsewhere_then_nothing_computes(tmp_path):
    store, cwd = tmp_path / "store", tmp_path / "cwd"
    cwd.mkdir()
    motorlab("run", "experiment=toy", env=env_for(store), cwd=cwd)
    pack = tmp_path / "pack.tgz"
    motorlab("export", "experiment=toy", "--to", str(pack), env=env_for(store), cwd=cwd)
    # another store, another checkout path
    other_store, counter = tmp_path / "imported", tmp_path / "counter"
    checkout = copy_checkout(tmp_path / "checkout2")
    env = env_for(other_store, counter)
    motorlab("import", str(pack), env=env, cwd=cwd, root=checkout)
    st = plan("experiment=toy", env=env, cwd=cwd, root=checkout)
    assert all(s["status"] == "cached" for s in st.values()), st
    motorlab("run", "experiment=toy", env=env, cwd=cwd, root=checkout)
    assert executions(counter) == []
    assert list(cwd.glob("outputs/*/*/report/toy.csv"))


@pytest.mark.parametrize("how", ["flip", "truncate"])
def test_tampered_pack_is_refused_and_nothing_imported(tmp_path, how):
    store, cwd = tmp_path / "store", tmp_path / "cwd"
    cwd.mkdir()
    motorlab("run", "experiment=toy", env=env_for(store), cwd=cwd)
    pack = tmp_path / "pack.tgz"
    motorlab("export", "experiment=toy", "--to", str(pack), env=env_for(store), cwd=cwd)
    data = bytearray(pack.read_bytes())
    if how == "flip":
        data[len(data) // 2] ^= 0x01
    else:
        data = data[: len(data) * 2 // 3]
    pack.write_bytes(bytes(data))
    target = tmp_path / "target"
    p = motorlab("import", str(pack), env=env_for(target), cwd=cwd, check=False)
    assert p.returncode != 0 and "refused" in p.stderr
    assert not (target / "manifests").exists() or not any((target / "manifests").rglob("*.json"))
    assert not (target / "objects").exists() or not any(f.is_file() for f in (target / "objects").rglob("*"))


def test_key_command_is_stable_and_sensitive(tmp_path):
    cwd = tmp_path
    env = env_for(tmp_path / "store")
    a = motorlab("key", "experiment=toy", env=env, cwd=cwd).stdout.strip()
    b = motorlab("key", "experiment=toy", env=env, cwd=cwd).stdout.strip()
    c = motorlab("key", "experiment=toy", "seed=1", env=env, cwd=cwd).stdout.strip()
    assert a == b != c and len(a) == 64


needs_ray = pytest.mark.skipif(importlib.util.find_spec("ray") is None or
                               importlib.util.find_spec("hydra_plugins.hydra_ray_launcher") is None,
                               reason="Ray launcher not installed (pip install 'motorlab[ray]')")
needs_submitit = pytest.mark.skipif(importlib.util.find_spec("hydra_plugins.hydra_submitit_launcher") is None,
                                    reason="submitit launcher not installed (pip install 'motorlab[slurm]')")


@needs_ray
@pytest.mark.ray
def test_ray_launcher_sweep_shares_upstream(tmp_path):
    store, counter, cwd = tmp_path / "store", tmp_path / "counter", tmp_path / "cwd"
    cwd.mkdir()
    env = env_for(store, counter, RAY_ADDRESS="", RAY_AUTH_MODE="disabled")
    motorlab("run", "-m", "experiment=toy", "learner=knn,rf,mlp", "hydra/launcher=ray",
             env=env, cwd=cwd, timeout=900)
    ran = executions(counter)
    for s in ("train_design", "train_data", "test_targets"):
        assert sum(1 for n, _ in ran if n == s) == 1, (s, ran)
    tables = list(cwd.glob("multirun/[0-9]*/*/report/toy.csv"))
    assert len(tables) == 1
    df = pd.read_csv(tables[0])
    assert sorted(df["learner"]) == ["knn", "mlp", "rf"] and (df["status"] == "ok").all()


@needs_ray
@pytest.mark.ray
def test_ray_executor_matches_local(tmp_path):
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    base = ["experiment=toy", "scale.n_train=3000", "scale.chunk=1000"]
    s1, s2 = tmp_path / "s1", tmp_path / "s2"
    motorlab("run", *base, "executor=ray", "executor.num_cpus=2",
             env=env_for(s1, RAY_ADDRESS="", RAY_AUTH_MODE="disabled"), cwd=cwd, timeout=900)
    motorlab("run", *base, "executor.workers=1", env=env_for(s2), cwd=cwd)
    key = plan(*base, env=env_for(s1), cwd=cwd)["train_data"]["key"]
    a, b = _train_data(s1, key), _train_data(s2, key)
    assert all(np.array_equal(a[k], b[k]) for k in a)


@needs_submitit
def test_submitit_local_dry_run_and_slurm_preset_composes(tmp_path):
    store, counter, cwd = tmp_path / "store", tmp_path / "counter", tmp_path / "cwd"
    cwd.mkdir()
    env = env_for(store, counter)
    motorlab("run", "-m", "experiment=toy", "learner=knn,rf", "hydra/launcher=submitit_local",
             env=env, cwd=cwd, timeout=900)
    tables = list(cwd.glob("multirun/[0-9]*/*/report/toy.csv"))
    assert len(tables) == 1 and len(pd.read_csv(tables[0])) == 2
    code = ("from hydra import compose, initialize_config_dir; from motorlab.pipeline.core.paths import conf_dir\n"
            "with initialize_config_dir(config_dir=str(conf_dir()), version_base=None):\n"
            "    c = compose('config', overrides=['experiment=toy', 'hydra/launcher=slurm_partition'],"
            " return_hydra_config=True)\n"
            "    print(c.hydra.launcher._target_, c.hydra.launcher.partition)")
    script = tmp_path / "compose_slurm.py"   # a script, so that it runs forked (tests/forkrun.py)
    script.write_text(code + "\n")
    p = forkrun.run([sys.executable, str(script)], env=dict(env, PYTHONPATH=str(ROOT),
                    MOTORLAB_SLURM_PARTITION="debug"), capture_output=True, text=True, check=True)
    assert "SlurmLauncher" in p.stdout and "debug" in p.stdout
