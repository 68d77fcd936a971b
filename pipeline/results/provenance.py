"""What a tracker records about a run: the git commit and dirty flag of the project
and of Motorlab (when each is a git checkout), Python and platform, and the composed config —
written to ``report/provenance.json``, the job record, MLflow params (the composed config,
flattened) and tags."""
from __future__ import annotations

import platform
import subprocess
import sys
from functools import lru_cache
from typing import Any


@lru_cache(maxsize=8)
def git_state(path: str) -> dict[str, Any] | None:
    """``{"commit", "dirty", "root"}`` of the git checkout holding ``path``, or None (not a
    checkout, or no git). ``dirty``: tracked files differ from the commit (untracked files do not
    count)."""
    def git(*args: str) -> str | None:
        try:
            r = subprocess.run(["git", "-C", path, *args], capture_output=True, text=True, timeout=10)
        except (OSError, subprocess.SubprocessError):
            return None
        return r.stdout.strip() if r.returncode == 0 else None

    commit = git("rev-parse", "HEAD")
    if not commit:
        return None
    status = git("status", "--porcelain", "--untracked-files=no")
    return {"commit": commit, "dirty": bool(status) if status is not None else None,
            "root": git("rev-parse", "--show-toplevel")}


def code_state() -> dict[str, Any]:
    """Git state of Motorlab and of the user's project (None where not a git checkout)."""
    from motorlab.pipeline.core.paths import project_root
    from motorlab.pipeline.core.project import find_project

    out: dict[str, Any] = {"motorlab": git_state(str(project_root()))}
    try:
        project = find_project()
    except Exception:
        project = None
    out["project"] = git_state(str(project.root)) if project is not None else None
    return out


def platform_state() -> dict[str, str]:
    return {"python": sys.version.split()[0], "implementation": platform.python_implementation(),
            "platform": platform.platform(), "machine": platform.machine()}


def flatten(cfg: Any, prefix: str = "") -> dict[str, str]:
    """A nested config as ``{"learner.n_neighbors": "3", …}`` (lists as JSON), for MLflow params
    and ``compare``."""
    import json

    out: dict[str, str] = {}
    if isinstance(cfg, dict):
        if not cfg and prefix:
            out[prefix] = "{}"
        for k, v in cfg.items():
            out.update(flatten(v, f"{prefix}.{k}" if prefix else str(k)))
    elif prefix:
        out[prefix] = cfg if isinstance(cfg, str) else json.dumps(cfg, default=str)
    return out


def provenance(plain: dict[str, Any]) -> dict[str, Any]:
    """The tracker fields of one run: code (git), platform, the composed config (without the
    stage graph, which the keys cover)."""
    cfg = {k: v for k, v in plain.items() if k != "pipeline"}
    return {"code": code_state(), "platform": platform_state(),
            "scale": str((plain.get("scale") or {}).get("name") or ""), "config": cfg}


def tags(prov: dict[str, Any]) -> dict[str, str]:
    """MLflow tags from :func:`provenance`: ``motorlab.git.<which>.commit`` / ``.dirty``, the
    scale, Python and platform (plus MLflow's own ``mlflow.source.git.commit`` for the project,
    else Motorlab)."""
    out: dict[str, str] = {}
    code = prov.get("code") or {}
    for which in ("project", "motorlab"):
        g = code.get(which)
        if g:
            out[f"motorlab.git.{which}.commit"] = str(g.get("commit"))
            out[f"motorlab.git.{which}.dirty"] = str(g.get("dirty")).lower()
    main = code.get("project") or code.get("motorlab")
    if main:
        out["mlflow.source.git.commit"] = str(main.get("commit"))
    plat = prov.get("platform") or {}
    out["motorlab.python"] = str(plat.get("python", ""))
    out["motorlab.platform"] = str(plat.get("platform", ""))
    if prov.get("scale"):
        out["motorlab.scale"] = str(prov["scale"])
    return out

