"""Issue 17: a remote store (S3 via moto's real server on 127.0.0.1, and file://).

Acceptance: push -> pull into an empty store elsewhere -> plan all cached, run executes nothing;
a flipped byte in a remote object -> that entry refused and recomputed, nothing else affected;
a transfer killed with SIGKILL -> both sides verify clean and a retry completes; two stores
pushing the same entries at once -> one copy, identical bytes; bad input -> one line naming the
remote, bounded time, nothing written locally. The CLI tests are marked slow (each runs the
CLI several times); tests/remote/test_fast.py checks the same in process for CI.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from motorlab.pipeline.store.remote import Remote, RemoteError
from motorlab.pipeline.store.serialize import encode
from motorlab.pipeline.store.store import CorruptEntry, Store
from tests.helpers import ROOT, executions, motorlab, plan
from tests.remote.conftest import free_port

TOY = ["experiment=toy"]


def _boto(endpoint: str):
    import boto3

    return boto3.client("s3", endpoint_url=endpoint, aws_access_key_id="testing",
                        aws_secret_access_key="testing", region_name="us-east-1")


def _split(url: str) -> tuple[str, str]:
    bucket, _, prefix = url[len("s3://"):].partition("/")
    return bucket, prefix


def _remote_files(url: str) -> dict[str, bytes]:
    """Every file under the remote prefix, by relative path."""
    c = _boto(os.environ["AWS_ENDPOINT_URL"])
    bucket, prefix = _split(url)
    out = {}
    for page in c.get_paginator("list_objects_v2").paginate(Bucket=bucket, Prefix=prefix + "/"):
        for o in page.get("Contents", []):
            out[o["Key"][len(prefix) + 1:]] = c.get_object(Bucket=bucket, Key=o["Key"])["Body"].read()
    return out


def _synthetic(store: Path, n: int, size: int = 48 << 10, seed: int = 0) -> list[str]:
    """``n`` entries of ``size`` random bytes each, committed with the store's own protocol."""
    import hashlib

    s = Store(store)
    rng = np.random.default_rng(seed)
    keys = []
    for i in range(n):
        key = hashlib.sha256(f"synthetic {seed} {i}".encode()).hexdigest()
        kind, parts = encode({"x": rng.integers(0, 255, size, dtype=np.uint8)})
        s.commit(key, kind, parts, {"stage": f"syn{i}"})
        keys.append(key)
    return keys


# -- push -> pull -> cached --------------------------------------------------------------------
@pytest.mark.slow   # several CLI runs (tests/remote/test_fast.py covers it in process)
def test_push_pull_into_empty_store_then_everything_cached(ws):
    env_a = ws["env"](ws["a"], ws["counter"] / "a")
    env_b = ws["env"](ws["b"], ws["counter"] / "b")
    cwd = ws["cwd"]
    motorlab("remote", "add", "lab", ws["url"], env=env_a, cwd=cwd)
    motorlab("run", *TOY, env=env_a, cwd=cwd)
    p = motorlab("push", *TOY, env=env_a, cwd=cwd)
    assert "pushed 10 entries" in p.stdout, p.stdout
    p = motorlab("pull", "-r", "lab", *TOY, env=env_b, cwd=cwd)
    assert "pulled 10 entries" in p.stdout and "every digest verified" in p.stdout, p.stdout
    st = plan(*TOY, env=env_b, cwd=cwd)
    assert {s["status"] for s in st.values()} == {"cached"}, st
    motorlab("run", *TOY, env=env_b, cwd=cwd)
    assert executions(ws["counter"] / "b") == []
    # the remote's layout is the store's own: a file-by-file copy of it is a store that verifies
    files = _remote_files(ws["url"])
    assert "motorlab-store.json" in files
    assert {f.split("/")[0] for f in files} == {"motorlab-store.json", "objects", "manifests"}
    for rel, data in files.items():
        if rel.startswith("manifests/"):
            assert (ws["b"] / rel).read_bytes() == data
    assert motorlab("verify", env=env_b, cwd=cwd).returncode == 0
    p = motorlab("remote", "verify", env=env_b, cwd=cwd)
    assert "checked 10 entries" in p.stdout and ": 0 bad" in p.stdout
    # a cached pull transfers nothing
    p = motorlab("pull", *TOY, env=env_b, cwd=cwd)
    assert "pulled 0 entries" in p.stdout and "10 already here" in p.stdout, p.stdout


@pytest.mark.slow   # several CLI runs (tests/remote/test_fast.py covers it in process)
def test_flipped_byte_on_remote_refused_and_only_that_entry_recomputed(ws):
    env_a = ws["env"](ws["a"])
    env_b = ws["env"](ws["b"], ws["counter"])
    cwd = ws["cwd"]
    motorlab("run", *TOY, env=env_a, cwd=cwd)
    motorlab("push", *TOY, f"remote.url={ws['url']}", env=env_a, cwd=cwd)
    pred = plan(*TOY, env=env_a, cwd=cwd)["predictor"]["key"]
    man = json.loads((Store(ws["a"]).manifest_path(pred)).read_bytes())
    digest = man["outputs"][0]["digest"]
    c = _boto(os.environ["AWS_ENDPOINT_URL"])
    bucket, prefix = _split(ws["url"])
    okey = f"{prefix}/objects/{digest[:2]}/{digest}"
    data = bytearray(c.get_object(Bucket=bucket, Key=okey)["Body"].read())
    data[len(data) // 2] ^= 0x01
    c.put_object(Bucket=bucket, Key=okey, Body=bytes(data))

    p = motorlab("pull", *TOY, f"remote.url={ws['url']}", env=env_b, cwd=cwd, check=False)
    assert p.returncode == 1
    assert f"refused {pred[:12]}" in p.stderr and "does not match its digest" in p.stderr, p.stderr
    assert "pulled 9 entries" in p.stdout, p.stdout
    assert Store(ws["b"]).manifest(pred) is None        # nothing of it is visible
    st = plan(*TOY, env=env_b, cwd=cwd)
    assert [n for n, s in st.items() if s["status"] != "cached"] == ["predictor"], st
    # a run with the run-cache: looks it up again (refused again), recomputes it alone, and its
    # push repairs the altered object on the remote
    motorlab("run", *TOY, f"remote.url={ws['url']}", "remote.pull=true", "remote.push=true", env=env_b, cwd=cwd)
    assert [n for n, _ in executions(ws["counter"])] == ["predictor"]
    r = Remote("lab", ws["url"])
    n, problems = r.verify()       # the remote entry was replaced by the recomputed one
    assert n == 10 and problems == []
    assert _remote_files(ws["url"])[f"manifests/{pred[:2]}/{pred}.json"] == \
        Store(ws["b"]).read_manifest_bytes(pred)


# -- SIGKILL midway ----------------------------------------------------------------------------
PUSH = """
import sys
from motorlab.pipeline.store.remote import Remote
from motorlab.pipeline.store.store import Store
store = Store(sys.argv[1]); r = Remote("lab", sys.argv[2], workers=4)
getattr(r, sys.argv[3])(store, list(store.keys()) if sys.argv[3] == "push" else sys.argv[4].split(","))
print("done")
"""


def _kill_when(proc: subprocess.Popen, ready, timeout: float = 60) -> bool:
    deadline = time.time() + timeout
    while time.time() < deadline:
        if proc.poll() is not None:
            return False
        if ready():
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
            return True
        time.sleep(0.02)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    return False


def test_sigkill_midway_leaves_both_sides_clean_and_a_retry_completes(ws, tmp_path):
    keys = _synthetic(ws["a"], 160)
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    c = _boto(os.environ["AWS_ENDPOINT_URL"])
    bucket, prefix = _split(ws["url"])

    def n_remote(sub: str) -> int:
        r = c.list_objects_v2(Bucket=bucket, Prefix=f"{prefix}/{sub}/")
        return r.get("KeyCount", 0)

    proc = subprocess.Popen([sys.executable, "-c", PUSH, str(ws["a"]), ws["url"], "push"], env=env,
                            start_new_session=True, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
    assert _kill_when(proc, lambda: n_remote("objects") >= 20), "push finished before it could be killed"
    r = Remote("lab", ws["url"])
    n, problems = r.verify()
    assert problems == [] and n < 160, (n, problems)      # no manifest without its objects
    # pull what the remote has into b, killed midway too
    if n:
        have = [k for k in keys if k in r.has_manifests(keys)]
        proc = subprocess.Popen([sys.executable, "-c", PUSH, str(ws["b"]), ws["url"], "pull", ",".join(have)],
                                env=env, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        _kill_when(proc, lambda: (ws["b"] / "objects").is_dir() and sum(1 for _ in (ws["b"] / "objects").rglob("*")) > 3)
        p = motorlab("verify", "--store", str(ws["b"]), env=ws["env"](ws["b"]), cwd=ws["cwd"], check=False)
        assert p.returncode in (0, 2), p.stdout + p.stderr      # 2: killed before the store existed
        assert "BAD" not in p.stdout, p.stdout
    # retries complete
    res = r.push(Store(ws["a"]), keys)
    assert len(res.transferred) + res.skipped == 160 and not res.refused
    assert r.verify() == (160, [])
    res = r.pull(Store(ws["b"]), keys)
    assert not res.refused and not res.missing
    b = Store(ws["b"])
    for k in keys:
        b.check(k, full=True)
    assert motorlab("verify", "--store", str(ws["b"]), env=ws["env"](ws["b"]), cwd=ws["cwd"]).returncode == 0


# -- two pushers at once -------------------------------------------------------------------------
@pytest.mark.slow   # several CLI runs (tests/remote/test_fast.py covers it in process)
def test_two_stores_pushing_the_same_entries_at_once_leave_one_copy(ws):
    cwd = ws["cwd"]
    env_a, env_b = ws["env"](ws["a"]), ws["env"](ws["b"])
    motorlab("run", *TOY, env=env_a, cwd=cwd)
    motorlab("run", *TOY, env=env_b, cwd=cwd)     # the same keys, computed independently
    procs = [subprocess.Popen([sys.executable, "-m", "motorlab.pipeline", "push", *TOY, f"remote.url={ws['url']}"],
                              cwd=cwd, env=dict(e, PYTHONPATH=str(ROOT)), stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for e in (env_a, env_b)]
    outs = [p.communicate(timeout=300) for p in procs]
    assert all(p.returncode == 0 for p in procs), outs
    pushed = [int(o.split("pushed ")[1].split(" ")[0]) for o, _ in outs]
    assert sum(pushed) == 10, outs          # every manifest written exactly once (first writer wins)
    files = _remote_files(ws["url"])
    mans = {rel: data for rel, data in files.items() if rel.startswith("manifests/")}
    assert len(mans) == 10
    for rel, data in mans.items():
        assert data in ((ws["a"] / rel).read_bytes(), (ws["b"] / rel).read_bytes())
    for rel, data in files.items():     # content-addressed: each equals the file of its name
        if rel.startswith("objects/"):
            assert data in [(s / rel).read_bytes() for s in (ws["a"], ws["b"]) if (s / rel).exists()]
    assert Remote("lab", ws["url"]).verify() == (10, [])


def test_conditional_manifest_write_first_writer_wins(s3):
    """In-process race on one key: exactly one writer's manifest is kept (If-None-Match: *)."""
    r = Remote("lab", s3)
    key = "ab" * 32
    wins = []
    barrier = threading.Barrier(8)

    def w(i):
        barrier.wait()
        wins.append((i, r.put_manifest(key, f"writer {i}".encode())))
    ts = [threading.Thread(target=w, args=(i,)) for i in range(8)]
    [t.start() for t in ts]
    [t.join() for t in ts]
    winners = [i for i, won in wins if won]
    assert len(winners) == 1 and r.conditional
    assert _remote_files(s3)[f"manifests/ab/{key}.json"] == f"writer {winners[0]}".encode()


# -- run-cache ---------------------------------------------------------------------------------
@pytest.mark.slow   # several CLI runs (tests/remote/test_fast.py covers it in process)
def test_run_cache_pull_and_push_and_plan_marks_remote(ws):
    cwd = ws["cwd"]
    env_a = ws["env"](ws["a"], ws["counter"] / "a")
    env_b = ws["env"](ws["b"], ws["counter"] / "b")
    rc = [f"remote.url={ws['url']}", "remote.pull=true", "remote.push=true"]
    motorlab("run", *TOY, *rc, env=env_a, cwd=cwd)       # commits go to the remote
    assert len([n for n, _ in executions(ws["counter"] / "a") if "#" not in n]) == 8
    st = plan(*TOY, *rc, env=env_b, cwd=cwd)
    assert {s["status"] for s in st.values()} == {"remote"}, st
    assert {s["status"] for s in plan(*TOY, env=env_b, cwd=cwd).values()} == {"run"}   # not asked
    motorlab("run", *TOY, *rc, env=env_b, cwd=cwd)
    assert executions(ws["counter"] / "b") == []         # every stage (and the rendering) pulled
    assert {s["status"] for s in plan(*TOY, env=env_b, cwd=cwd).values()} == {"cached"}
    # a changed stage: only it and its downstream run; they reach the remote
    motorlab("run", *TOY, *rc, "learner=rf", env=env_b, cwd=cwd)
    assert sorted(n for n, _ in executions(ws["counter"] / "b")) == ["predictor", "reaching", "report"]
    r = Remote("lab", ws["url"])
    assert r.verify() == (14, [])   # 8 stages, a chunk, a rendering; then 3 stages, a rendering


# -- bad input ---------------------------------------------------------------------------------
def _one_line_naming(p, name: str) -> str:
    assert p.returncode == 2, (p.returncode, p.stdout, p.stderr)
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("motorlab: error: ") and f"remote {name}" in lines[0], p.stderr
    assert "Traceback" not in p.stderr
    return lines[0]


@pytest.mark.slow   # several CLI runs (tests/remote/test_fast.py covers it in process)
def test_bad_input_one_line_bounded_time_nothing_written(ws, tmp_path, s3_endpoint):
    cwd, store = ws["cwd"], tmp_path / "never"
    env = ws["env"](store)
    t0 = time.time()
    p = motorlab("remote", "add", "odd", "ftp://host/x", env=env, cwd=cwd, check=False)
    assert "unknown scheme 'ftp://'" in _one_line_naming(p, "odd")
    assert not (cwd / ".motorlab").exists()
    motorlab("remote", "add", "lab", ws["url"], env=env, cwd=cwd)
    cases = {
        "unreachable": ({"AWS_ENDPOINT_URL": f"http://127.0.0.1:{free_port()}"}, ws["url"], "cannot reach"),
        "nocreds": ({"AWS_ACCESS_KEY_ID": "", "AWS_SECRET_ACCESS_KEY": ""}, ws["url"], "no credentials"),
        "nobucket": ({}, "s3://no-such-bucket-17/x", "bucket 'no-such-bucket-17' does not exist"),
    }
    for name, (extra, url, words) in cases.items():
        e = dict(env, **extra)
        for k in [k for k, v in extra.items() if v == ""]:
            e.pop(k)
        motorlab("remote", "add", name, url, env=env, cwd=cwd)
        for verb in ("pull", "push"):
            t = time.time()
            p = motorlab(verb, "-r", name, *TOY, env=e, cwd=cwd, check=False, timeout=60)
            assert words in _one_line_naming(p, name), (name, verb, p.stderr)
            assert time.time() - t < 30, (name, verb)
    p = motorlab("pull", "-r", "nosuch", *TOY, env=env, cwd=cwd, check=False)
    assert p.returncode == 2 and "no remote named 'nosuch'" in p.stderr
    assert not store.exists(), "a refused pull/push wrote into the local store"
    assert time.time() - t0 < 240


def test_remote_config_add_list_remove_default(tmp_path):
    from motorlab.pipeline.store import remote as rm

    proj = tmp_path / "proj"
    (proj / "conf").mkdir(parents=True)
    sub = proj / "sub"
    sub.mkdir()
    text = '[project]\nname = "p"  # keep me\n\n[tool.motorlab]\nconfig_dirs = ["conf"]\n'
    (proj / "pyproject.toml").write_text(text)
    assert rm.read_config(sub) == {"default": None, "remotes": {}}
    rm.add_remote("lab", "s3://lab-bucket/m", start=sub)
    p = rm.add_remote("share", "file:///mnt/share/m", start=sub)
    assert p == proj.resolve() / ".motorlab" / "config"     # beside the project's pyproject
    assert (proj / "pyproject.toml").read_text() == text     # byte-identical
    cfg = rm.read_config(sub)
    assert cfg == {"default": "lab", "remotes": {"lab": "s3://lab-bucket/m", "share": "file:///mnt/share/m"}}
    rm.remove_remote("share", start=sub)
    rm.add_remote("share", "file:///mnt/share/m", start=sub, default=True)
    assert rm.read_config(sub)["default"] == "share"
    with pytest.raises(RemoteError, match="already exists"):
        rm.add_remote("share", "file:///x", start=sub)
    with pytest.raises(RemoteError, match="no remote named 'nope'"):
        rm.remove_remote("nope", start=sub)
    rm.remove_remote("share", start=sub)
    assert rm.read_config(sub)["default"] == "lab"         # the default moves to what is left
    assert rm.resolve(None, start=sub).url == "s3://lab-bucket/m"
    assert "AWS" not in (proj / ".motorlab" / "config").read_text().replace("AWS_*", "")
    for name in ("../x", "a.b", "x\n"):     # issue 25: a.b broke the TOML config
        with pytest.raises(RemoteError, match="not a plain name"):
            rm.add_remote(name, "file:///x", start=sub)
    for bad, why in [("s3://", "no valid bucket"), ("file://rel/x", "absolute"), ("s3://b/../x", "'..'"),
                     ("nourl", "not a URL")]:
        with pytest.raises(RemoteError, match=why):
            rm.parse_url("x", bad)
    # no project: .motorlab/config in the working directory
    lone = tmp_path / "lone"
    lone.mkdir()
    assert rm.config_path(lone) == lone / ".motorlab" / "config"


# -- file:// remotes: the same code ---------------------------------------------------------------
def test_file_remote_push_pull_first_writer_wins(tmp_path):
    share = tmp_path / "share"
    share.mkdir()
    a, b = tmp_path / "a", tmp_path / "b"
    keys = _synthetic(a, 12, size=4096)
    r = Remote("share", f"file://{share}")
    res = r.push(Store(a), keys)
    assert len(res.transferred) == 12 and res.objects == 12
    assert Store(share).kind() == "store" and sorted(Store(share).keys()) == sorted(keys)
    for k in keys:
        Store(share).check(k, full=True)            # the remote IS a store (same layout)
    assert not any((share / "tmp").iterdir())        # temp names renamed into place
    assert r.push(Store(a), keys).skipped == 12
    res = r.pull(Store(b), keys)
    assert len(res.transferred) == 12 and r.pull(Store(b), keys).skipped == 12
    # first writer wins (os.link): a second writer's manifest of the same key is not kept
    assert r.put_manifest(keys[0], b"other") is False
    assert (share / "manifests" / keys[0][:2] / f"{keys[0]}.json").read_bytes() == \
        Store(a).read_manifest_bytes(keys[0])
    # flipped byte on the share: refused, others fine
    d = Store(a).manifest(keys[3])["outputs"][0]["digest"]
    f = share / "objects" / d[:2] / d
    raw = bytearray(f.read_bytes())
    raw[100] ^= 0xFF
    f.write_bytes(bytes(raw))
    c = tmp_path / "c"
    res = r.pull(Store(c), keys)
    assert list(res.refused) == [keys[3]] and len(res.transferred) == 11
    # a symlink planted in the share's layout is never followed
    k = keys[5]
    (share / "manifests" / k[:2]).rename(tmp_path / "elsewhere")
    (share / "manifests" / k[:2]).symlink_to(tmp_path / "elsewhere")
    with pytest.raises(CorruptEntry, match="symlink"):    # issue 25: that entry is refused, not the pull
        r.manifest(k)
    res = r.pull(Store(tmp_path / "d"), keys)
    assert keys[5] in res.refused and len(res.transferred) == 10


# -- the verbs ---------------------------------------------------------------------------------
@pytest.mark.parametrize("verb", ["remote", "push", "pull"])
def test_new_verbs_explain_their_options_and_refuse_bare_use(verb, tmp_path):
    from motorlab.pipeline.cli.main import VERBS, _parser

    env = {k: v for k, v in os.environ.items() if not k.startswith("AWS_")}
    env["MOTORLAB_STORE"] = str(tmp_path / "store")
    p = motorlab(verb, "--help", env=env, cwd=tmp_path)
    assert p.stdout.startswith(f"usage: motorlab {verb}")
    for a in _parser(VERBS[verb])._actions:
        assert a.help, (verb, a.dest)
        for s in a.option_strings:
            assert s in p.stdout, (verb, s)
    p = motorlab(verb, env=env, cwd=tmp_path, check=False)
    assert p.returncode == 2 and p.stderr.strip() and "Traceback" not in p.stderr, p.stderr
    assert not (tmp_path / "store").exists()
    p = motorlab(verb, "--no-such-option", env=env, cwd=tmp_path, check=False)
    assert p.returncode == 2 and ("--no-such-option" in p.stderr or "required" in p.stderr)
