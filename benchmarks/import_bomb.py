"""Peak memory of `motorlab import` on a decompression bomb (issue 15, "bounded import").

    python benchmarks/import_bomb.py                    # 1.5 GiB member of zeros, every variant
    python benchmarks/import_bomb.py --gb 0.5 --json out.json
    python benchmarks/import_bomb.py --root /path/to/another/checkout   # measure other code

Builds a real pack (`motorlab run experiment=toy` + `export`), then bombs made from it — a
single member of zeros, a few MB compressed:

* ``swapped``: one object member replaced by the zeros; the index still lists the small size.
* ``listed``: the zeros added as an extra object, listed in the index with their true digest and
  size (a consistent index), over the default import limit (1 GiB).
* ``listed-cap-raised``: the same with ``--max-bytes 4 GiB`` (refused: no manifest references it).
* ``longname-header`` / ``pax-header`` (issue 25): after a valid ``PACK.json`` (whose index
  lists a large object, so the stream cap is high) a GNU long-name or a pax extended header
  that claims ``--header-mb`` MiB (default 400) of non-zero bytes — tar headers are read into
  memory whole by ``tarfile``; Motorlab bounds them like members (64 KiB).

Each import runs in a fresh interpreter; its peak RSS (``VmHWM``) is printed beside an ordinary
import of the same pack — the ratio is the number that matters (target: refused, ≤ 100 MB).
"""
from __future__ import annotations

import argparse
import gzip
import json
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from tests.helpers import env_for, motorlab  # noqa: E402
from tests.reliability.test_packs import read_pack, write_pack  # noqa: E402

CHILD = r"""
import sys
from motorlab.pipeline.cli.main import main
code = main(["import", sys.argv[1], "--store", sys.argv[2]] + sys.argv[3:])
hwm = next(l for l in open("/proc/self/status") if l.startswith("VmHWM:")).split()[1]
print("hwm_kb", hwm, file=sys.stderr)
sys.exit(code)
"""


VARIANTS = ("swapped", "listed", "listed-cap-raised", "longname-header", "pax-header")


def write_header_bomb(path: Path, members: list[tuple[str, bytes]], kind: bytes, size: int) -> None:
    """A pack whose second header is a GNU long-name / pax header of ``size`` bytes of ``a``
    (streamed; never held in memory here); its index also lists a 900 MiB object so that the
    stream cap taken from the index does not stop it."""
    index = json.loads(dict(members)["PACK.json"])
    index["members"]["objects/00/" + "0" * 64] = {"sha256": "0" * 64, "size": 900 << 20}
    ib = json.dumps(index).encode()
    with open(path, "wb") as raw, gzip.GzipFile(fileobj=raw, mode="wb", compresslevel=1) as gz:
        info = tarfile.TarInfo("PACK.json")
        info.size = len(ib)
        gz.write(info.tobuf(format=tarfile.USTAR_FORMAT) + ib + bytes(-len(ib) % 512))
        hdr = tarfile.TarInfo("././@LongLink" if kind == tarfile.GNUTYPE_LONGNAME else "././@PaxHeader")
        hdr.type, hdr.size = kind, size
        gz.write(hdr.tobuf(format=tarfile.USTAR_FORMAT))
        block = b"a" * (1 << 20)
        for _ in range(size >> 20):
            gz.write(block)
        gz.write(bytes(-size % 512))
        last = tarfile.TarInfo("objects/00/" + "0" * 64)
        gz.write(last.tobuf(format=tarfile.USTAR_FORMAT) + bytes(1024))


def measure(root: Path, pack: Path, store: Path, *extra: str) -> dict:
    env = env_for(store)
    env["PYTHONPATH"] = str(root)
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, "-c", CHILD, str(pack), str(store), *extra], capture_output=True,
                       text=True, env=env, cwd=store.parent, timeout=3600)
    kb = [int(ln.split()[1]) for ln in p.stderr.splitlines() if ln.startswith("hwm_kb")]
    msg = [ln for ln in p.stderr.splitlines() if ln.startswith("motorlab: error")
           or "Error" in ln][-1:] or [p.stdout.strip()[-200:]]
    return {"exit": p.returncode, "peak_rss_mb": round(kb[0] / 1024, 1) if kb else None,
            "seconds": round(time.perf_counter() - t0, 1), "says": msg[0][:200]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--gb", type=float, default=1.5, help="size of the member of zeros")
    ap.add_argument("--header-mb", type=int, default=400, help="size a bomb's tar header claims (MiB)")
    ap.add_argument("--root", default=str(ROOT), help="checkout whose pipeline/ does the import")
    ap.add_argument("--json")
    a = ap.parse_args(argv)
    size = int(a.gb * (1 << 30)) >> 20 << 20
    res: dict = {"member_bytes": size}
    with tempfile.TemporaryDirectory(prefix="motorlab-bomb-") as t:
        tmp = Path(t)
        (tmp / "cwd").mkdir()
        env = env_for(tmp / "store")
        motorlab("run", "experiment=toy", env=env, cwd=tmp / "cwd")
        pack = tmp / "pack.tgz"
        motorlab("export", "--to", str(pack), "experiment=toy", env=env, cwd=tmp / "cwd")
        members = read_pack(pack)
        res["ordinary"] = measure(Path(a.root), pack, tmp / "ordinary")
        obj = next(n for n, _ in members if n.startswith("objects/"))
        import hashlib

        h = hashlib.sha256()
        for _ in range(size >> 20):
            h.update(bytes(1 << 20))
        bomb_name = f"objects/{h.hexdigest()[:2]}/{h.hexdigest()}"
        variants = {
            "swapped": (dict(fix_index=False, extra=(obj, size, b"\0")), [n for n, _ in members if n != obj], []),
            "listed": (dict(extra=(bomb_name, size, b"\0")), None, []),
            "listed-cap-raised": (dict(extra=(bomb_name, size, b"\0")), None, ["--max-bytes", str(4 << 30)]),
        }
        for name, (kw, keep, extra) in variants.items():
            bomb = tmp / f"{name}.tgz"
            write_pack(bomb, [(n, b) for n, b in members if keep is None or n in keep], **kw)
            r = measure(Path(a.root), bomb, tmp / f"store-{name}", *extra)
            r["pack_mb"] = round(bomb.stat().st_size / 1e6, 1)
            res[name] = r
            bomb.unlink()
        for name, kind in (("longname-header", tarfile.GNUTYPE_LONGNAME), ("pax-header", tarfile.XHDTYPE)):
            bomb = tmp / f"{name}.tgz"
            write_header_bomb(bomb, members, kind, a.header_mb << 20)
            r = measure(Path(a.root), bomb, tmp / f"store-{name}")
            r["pack_mb"] = round(bomb.stat().st_size / 1e6, 1)
            res[name] = r
            bomb.unlink()
    base = res["ordinary"]["peak_rss_mb"]
    print(f"member of zeros: {size / 1e9:.2f} GB; ordinary import of the same pack: peak RSS {base} MB")
    for name in VARIANTS:
        r = res[name]
        print(f"{name:18s} pack {r['pack_mb']:5.1f} MB  exit {r['exit']}  peak RSS {r['peak_rss_mb']} MB "
              f"({(r['peak_rss_mb'] or 0) / base:.2f}x ordinary)  {r['seconds']} s  {r['says']}")
    if a.json:
        Path(a.json).write_text(json.dumps(res, indent=1))
    ok = all(res[n]["exit"] != 0 and (res[n]["peak_rss_mb"] or 1e9) <= 100 for n in VARIANTS)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
