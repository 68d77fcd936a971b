"""Issue 17 item 4: a Ray-launcher sweep whose jobs each have a PRIVATE local store and share only
the remote (moto's S3 server) gets one table. Jobs that start together race on the upstream
stages: each may compute them, the results are identical (deterministic stages, content-addressed
objects) and the remote keeps exactly one entry per key (the first complete writer's)."""
from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest

from motorlab.pipeline.store.remote import Remote
from motorlab.pipeline.store.store import Store
from tests.engine.test_scale import needs_ray
from tests.helpers import executions, motorlab, plan

UPSTREAM = ("train_design", "train_data", "test_targets")


@needs_ray
@pytest.mark.ray
@pytest.mark.slow
def test_ray_sweep_private_stores_share_only_the_remote(ws, tmp_path):
    cwd, counter = ws["cwd"], ws["counter"]
    priv = tmp_path / "private"
    env = ws["env"](tmp_path / "unused", counter, RAY_ADDRESS="", RAY_AUTH_MODE="disabled")
    rc = [f"remote.url={ws['url']}", "remote.pull=true", "remote.push=true"]
    conf = cwd / "conf" / "experiment"      # a project whose experiment gives each job its own store
    conf.mkdir(parents=True)
    (cwd / "pyproject.toml").write_text('[tool.motorlab]\nconfig_dirs = ["conf"]\n')
    toy = (Path(__file__).resolve().parents[2] / "conf" / "experiment" / "toy.yaml").read_text()
    # one private store per job: an interpolation each job resolves with its own learner
    (conf / "toy_private.yaml").write_text(toy + f"store: {priv}/" + "${learner._target_}\n")
    p = motorlab("run", "-m", "experiment=toy_private", "learner=knn,rf,mlp", "hydra/launcher=ray", *rc,
                 env=env, cwd=cwd, timeout=900)
    tables = list(cwd.glob("multirun/[0-9]*/*/report/toy.csv"))   # the sweep table
    assert len(tables) == 1, p.stdout + p.stderr
    df = pd.read_csv(tables[0])
    assert sorted(df["learner"]) == ["knn", "mlp", "rf"] and (df["status"] == "ok").all()
    stores = sorted(d for d in priv.iterdir() if d.is_dir())
    assert len(stores) == 3                                 # nothing shared on disk
    ran = executions(counter)
    r = Remote("lab", ws["url"])
    for stage in UPSTREAM:
        keys = {k for n, k in ran if n == stage}
        assert len(keys) == 1, (stage, ran)                 # one key per upstream stage
        (key,) = keys
        assert key in r.has_manifests([key])
        remote_man, _ = r.manifest(key)
        for s in stores:   # every job holds it (computed or pulled), with the remote's outputs
            local = Store(s).manifest(key)
            assert local is not None
            assert [o["digest"] for o in local["outputs"]] == [o["digest"] for o in remote_man["outputs"]]
        n = sum(1 for n, _ in ran if n == stage)
        assert 1 <= n <= 3, (stage, n)       # computed once, or by racing jobs with identical results
    n, problems = r.verify()
    assert problems == [] and n >= 3 + 3 * 3            # upstream once; predictor/reaching/report per job
    # a fourth machine with an empty store plans everything as on the remote
    st = plan("experiment=toy", "learner=rf", *rc, env=ws["env"](tmp_path / "fourth"), cwd=cwd)
    assert {s["status"] for s in st.values()} == {"remote"}, json.dumps(st)[:500]
