"""Issue 15: packs — bounded reads (memory never depends on what a pack holds), authenticated
packs (HMAC-SHA256, opt-in), and import all or nothing on a full disk. Real processes, real
files; peak memory is the child's own ru_maxrss."""
from __future__ import annotations

import gzip
import hashlib
import io
import json
import subprocess
import sys
import tarfile
from pathlib import Path

import pytest

from motorlab.pipeline.store.store import Store
from tests.reliability.harness import tree_snapshot
from tests.reliability.test_containment import one_error_line

KEY = "k" * 32


@pytest.fixture()
def pack(primed) -> tuple:
    p = primed.tmp / "pack.tgz"
    primed.run("export", "--to", str(p), "experiment=toy")
    return primed, p


def read_pack(path: Path) -> list[tuple[str, bytes]]:
    with tarfile.open(path, "r:gz") as tar:
        return [(m.name, tar.extractfile(m).read()) for m in tar]


def write_pack(path: Path, members: list[tuple[str, bytes]], *, fix_index: bool = True,
               extra: tuple[str, int, bytes] | None = None) -> None:
    """Write members (re-indexing PACK.json if ``fix_index``); ``extra``: (name, size, byte) a
    member of ``size`` repeated bytes, streamed (never held in memory) and, with ``fix_index``,
    listed in the index with its true digest and size."""
    members = dict(members)
    index = json.loads(members["PACK.json"])
    if fix_index:
        for n, b in members.items():
            if n not in ("PACK.json", "PACK.sig"):
                index["members"][n] = {"sha256": hashlib.sha256(b).hexdigest(), "size": len(b)}
        if extra is not None:
            name, size, byte = extra
            h = hashlib.sha256()
            block = byte * (1 << 20)
            for _ in range(size >> 20):
                h.update(block)
            index["members"][name] = {"sha256": h.hexdigest(), "size": size}
        members["PACK.json"] = json.dumps(index).encode()
    with open(path, "wb") as raw, gzip.GzipFile(fileobj=raw, mode="wb", compresslevel=1) as gz, \
            tarfile.open(fileobj=gz, mode="w|") as tar:
        for n, b in members.items():
            info = tarfile.TarInfo(n)
            info.size = len(b)
            tar.addfile(info, io.BytesIO(b))
        if extra is not None:
            name, size, byte = extra

            class Repeated:
                left = size

                def read(self, n=-1):
                    n = self.left if n is None or n < 0 else min(n, self.left)
                    self.left -= n
                    return byte * n

            info = tarfile.TarInfo(name)
            info.size = size
            tar.addfile(info, Repeated())


IMPORT_CHILD = r"""
import sys
from pathlib import Path
from motorlab.pipeline.cli.main import main
code = main(["import", sys.argv[1], "--store", sys.argv[2]] + sys.argv[3:])
hwm = next(l for l in open("/proc/self/status") if l.startswith("VmHWM:")).split()[1]
print("maxrss_kb", hwm, file=sys.stderr)   # VmHWM: this process's own peak (ru_maxrss survives exec)
sys.exit(code)
"""


def import_rss(ws, pack: Path, store: Path, *extra: str) -> tuple[subprocess.CompletedProcess, float]:
    """Run `motorlab import` in a fresh interpreter; returns (process, its peak RSS in MB)."""
    env = dict(ws.env, PYTHONPATH=str(ws.root))
    p = subprocess.run([sys.executable, "-c", IMPORT_CHILD, str(pack), str(store), *extra],
                       capture_output=True, text=True, env=env, cwd=ws.cwd, timeout=600)
    kb = [int(ln.split()[1]) for ln in p.stderr.splitlines() if ln.startswith("maxrss_kb")]
    p.stderr = "\n".join(ln for ln in p.stderr.splitlines() if not ln.startswith("maxrss_kb")) + "\n"
    return p, kb[0] / 1024 if kb else float("nan")


def _baseline_rss(ws, pack, tmp) -> float:
    p, rss = import_rss(ws, pack, tmp / "baseline")
    assert p.returncode == 0, p.stderr
    return rss


# -- bounded reads --------------------------------------------------------------------------------
@pytest.mark.parametrize("how", ["swapped", "listed", "listed-cap-raised", "unlisted"])
def test_import_bomb_is_refused_with_bounded_memory(pack, tmp_path, how):
    """Defect 3: a member of zeros was read whole before any size check. Here 400 MB (the
    benchmark does 1.5 GB): every variant is refused and peak memory stays within 100 MB of an
    ordinary import's, whatever the index says."""
    ws, p = pack
    members = read_pack(p)
    obj = next(n for n, _ in members if n.startswith("objects/"))
    size = 400 << 20
    bomb = tmp_path / "bomb.tgz"
    if how == "swapped":        # the index lists the object's real (small) size
        write_pack(bomb, [(n, b) for n, b in members if n != obj], fix_index=False, extra=(obj, size, b"\0"))
    elif how == "unlisted":     # an extra member the index does not list
        write_pack(bomb, members, fix_index=False, extra=("objects/00/" + "0" * 64, size, b"\0"))
    else:                       # a consistent index: the member is listed with its true digest
        h = hashlib.sha256()
        for _ in range(size >> 20):
            h.update(bytes(1 << 20))
        name = f"objects/{h.hexdigest()[:2]}/{h.hexdigest()}"
        write_pack(bomb, members, extra=(name, size, b"\0"))
    assert bomb.stat().st_size < 8 << 20
    base = _baseline_rss(ws, p, tmp_path)
    target = tmp_path / "target"
    args = ["--max-bytes", str(4 << 30)] if how == "listed-cap-raised" else []
    proc, rss = import_rss(ws, bomb, target, *args)
    one_error_line(proc, "import refused, nothing imported")
    assert rss < base + 100, (rss, base)
    assert not any((target / "manifests").rglob("*.json")) if (target / "manifests").exists() else True
    assert not (target / "tmp").exists() or not any((target / "tmp").iterdir())
    print(f"{how}: peak RSS {rss:.0f} MB (ordinary import {base:.0f} MB)")


def test_import_limit_is_configurable(pack, tmp_path):
    ws, p = pack
    total = sum(v["size"] for v in json.loads(dict(read_pack(p))["PACK.json"])["members"].values())
    p1 = ws.run("import", str(p), "--store", str(tmp_path / "a"), "--max-bytes", str(total - 1), check=False)
    one_error_line(p1, "over the import limit", str(total - 1))
    p2 = ws.run("import", str(p), "--store", str(tmp_path / "b"), check=False,
                env=dict(ws.env, MOTORLAB_IMPORT_MAX_BYTES=str(total - 1)))
    one_error_line(p2, "over the import limit")
    ws.run("import", str(p), "--store", str(tmp_path / "c"), "--max-bytes", str(total))


@pytest.mark.parametrize("what", ["manifest", "pin", "record"])
def test_oversized_store_files_are_refused_unread(primed, what):
    """Bounded reads of the store's own files: a (sparse) 512 MB manifest, pin or run record is
    refused or skipped without being read into memory (peak RSS within 100 MB of the same
    command on the store without it)."""
    ws = primed
    s = Store(ws.store)
    key = sorted(s.keys())[0]
    path = {"manifest": s.manifest_path(key), "pin": ws.store / "pins" / "big",
            "record": ws.store / "runs" / "big.json"}[what]
    env = dict(ws.env, PYTHONPATH=str(ws.root))
    verb = ["verify"] if what == "manifest" else ["gc"]
    code = ("import sys\nfrom motorlab.pipeline.cli.main import main\nc = main(sys.argv[1:])\n"
            "hwm = next(l for l in open('/proc/self/status') if l.startswith('VmHWM:')).split()[1]\n"
            "print('maxrss_kb', hwm, file=sys.stderr)\n")

    def run():
        p = subprocess.run([sys.executable, "-c", code, *verb, "--store", str(ws.store)], capture_output=True,
                           text=True, env=env, cwd=ws.cwd, timeout=300)
        assert "Traceback" not in p.stderr, p.stderr
        return p, int(next(ln for ln in p.stderr.splitlines() if ln.startswith("maxrss_kb")).split()[1]) / 1024

    _, base = run()
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "wb") as f:
        f.truncate(1 << 29)
    p, rss = run()
    assert rss < base + 100, (rss, base)
    if what == "manifest":
        assert "limit" in p.stdout, p.stdout
    if what == "pin":
        assert "pins/big" in p.stderr and "not a pin" in p.stderr


# -- authenticated packs --------------------------------------------------------------------------
def _forge(p: Path, out: Path) -> str:
    """Defect 4's consistent re-index: change a manifest, fix its digest in PACK.json, keep
    everything else (including an old PACK.sig); returns the forged manifest's key."""
    members = read_pack(p)
    out_members = []
    forged = None
    for n, b in members:
        if n.startswith("manifests/") and forged is None:
            m = json.loads(b)
            m["host"] = "forged"
            b = json.dumps(m, sort_keys=True, indent=1).encode()
            forged = n.rsplit("/", 1)[1][:-5]
        out_members.append((n, b))
    write_pack(out, out_members)
    return forged


def test_consistently_reindexed_pack_is_refused_when_a_signature_is_required(pack, tmp_path):
    """Defect 4: a forged pack with fixed digests was accepted. Unsigned packs are still
    accepted without the flag (documented); `--require-signature` refuses them."""
    ws, p = pack
    env = dict(ws.env, MOTORLAB_PACK_KEY=KEY)
    signed = tmp_path / "signed.tgz"
    ws.run("export", "--sign", "--to", str(signed), "experiment=toy", env=env)
    # the forgery: signed pack, manifest edited, PACK.json re-indexed (the old signature kept)
    forged = tmp_path / "forged.tgz"
    key = _forge(signed, forged)
    target = tmp_path / "t"
    one_error_line(ws.run("import", str(forged), "--store", str(target), "--require-signature", env=env,
                          check=False), "signature does not match")
    assert not (target / "manifests").exists() or not any((target / "manifests").rglob("*.json"))
    # an unsigned pack (the forgery without PACK.sig) is refused too
    unsigned = tmp_path / "unsigned.tgz"
    write_pack(unsigned, [(n, b) for n, b in read_pack(forged) if n != "PACK.sig"])
    one_error_line(ws.run("import", str(unsigned), "--store", str(target), "--require-signature", env=env,
                          check=False), "not signed")
    # another key: refused
    one_error_line(ws.run("import", str(signed), "--store", str(target), "--require-signature",
                          env=dict(env, MOTORLAB_PACK_KEY="x" * 32), check=False), "signature does not match")
    # no key: one line naming the variable
    one_error_line(ws.run("import", str(signed), "--store", str(target), "--require-signature",
                          env={k: v for k, v in env.items() if k != "MOTORLAB_PACK_KEY"}, check=False),
                   "MOTORLAB_PACK_KEY")
    one_error_line(ws.run("export", "--sign", "--to", str(tmp_path / "n.tgz"), "experiment=toy",
                          env={k: v for k, v in env.items() if k != "MOTORLAB_PACK_KEY"}, check=False),
                   "MOTORLAB_PACK_KEY")
    assert not (tmp_path / "n.tgz").exists()
    # the genuine signed pack imports, and the entries verify
    out = ws.run("import", str(signed), "--store", str(target), "--require-signature", env=env).stdout
    assert "signature checked" in out
    s = Store(target)
    assert key in set(s.keys())
    for k in s.keys():
        s.check(k, full=True)
    # without the flag an unsigned forgery is accepted: what "Guarantees" says digests do not do
    assert ws.run("import", str(unsigned), "--store", str(tmp_path / "u")).returncode == 0


# -- all or nothing on a full disk ------------------------------------------------------------------
def test_import_is_all_or_nothing_on_a_full_disk(pack, tmp_path):
    """Defect 7: on a full disk import said "nothing imported" and left a manifest committed.
    The disk fills after N bytes for N at every stage of the import (injected ENOSPC)."""
    ws, p = pack
    members = read_pack(p)
    objs = sum(len(b) for n, b in members if n.startswith("objects/"))
    mans = sorted(len(b) for n, b in members if n.startswith("manifests/"))
    budgets = [0, objs // 2, objs + 64, objs + mans[0] + 200, objs + sum(mans) - 10]
    for n in budgets:
        target = tmp_path / f"t{n}"
        r = ws.run("import", str(p), "--store", str(target), inject=f"enospc-after:{n}",
                   env=dict(ws.env, MOTORLAB_STORE=str(target)), check=False)
        one_error_line(r, "import refused, nothing imported")
        committed = list((target / "manifests").rglob("*.json")) if (target / "manifests").exists() else []
        assert not committed, (n, committed)
        assert not (target / "tmp").exists() or not any((target / "tmp").iterdir()), n
        # the store is usable: the same import goes through once there is space
        ws.run("import", str(p), "--store", str(target))
        v = ws.run("verify", "--store", str(target))
        assert " 0 bad" in v.stdout and "0 temp leftover" in v.stdout


def test_interrupted_import_commit_takes_back_its_manifests(pack, tmp_path, monkeypatch):
    """A failure while linking manifests (after staging) removes those this import linked."""
    from motorlab.pipeline.store import pack as packmod
    from motorlab.pipeline.store.store import Store as S

    ws, p = pack
    target = tmp_path / "t"
    real = S.link_manifest
    calls = []

    def flaky(self, key, staged):
        calls.append(key)
        if len(calls) == 3:
            raise OSError(28, "No space left on device")
        return real(self, key, staged)

    monkeypatch.setattr(S, "link_manifest", flaky)
    with pytest.raises(packmod.PackError, match="disk full"):
        packmod.import_pack(S(target), p)
    assert not list((target / "manifests").rglob("*.json"))
    assert tree_snapshot(target / "tmp") == {}
