"""Draw the stage graph: Graphviz DOT and Mermaid text from a :class:`motorlab.pipeline.engine.graph.Graph` and
its plan (``motorlab plan --dot`` / ``--mermaid``).

Each node is one expanded stage, marked cached (green) or to run (orange) with the plan's reason.
The variants of a fan-out (``predictor[k=1]``, ``predictor[k=4]``, …) sit in one box named after
the stage; the parts of a composite pipeline (the thesis's ``table_4_1/…``) each get a box too.
Pure text: no Graphviz needed to produce it (``svg`` renders with ``dot`` when installed).
"""
from __future__ import annotations

import re
import shutil
import subprocess
from typing import Any, Iterable

CACHED, RUN = "#d4edda", "#ffe5b4"


def _items(items: Iterable[Any] | None) -> dict[str, Any]:
    return {i.stage: i for i in (items or [])}


def _groups(graph, names: list[str]) -> dict[str, dict[str, list[str]]]:
    """part -> base group -> node names ('' part: no composite prefix; a base group of one
    unlabelled node is the node itself)."""
    out: dict[str, dict[str, list[str]]] = {}
    for n in names:
        node = graph.nodes[n]
        part = n.split("/", 1)[0] if "/" in n else ""
        grp = f"{part}/{node.base}" if part else node.base
        out.setdefault(part, {}).setdefault(grp, []).append(n)
    return out


def _short(n: str) -> str:
    return n.split("/", 1)[1] if "/" in n else n


def _status(item: Any) -> tuple[str, str]:
    if item is None:
        return "", "#ffffff"
    if item.status == "cached":
        return "cached", CACHED
    return f"to run: {item.reason}", RUN


def _needed(graph, items) -> list[str]:
    if items:
        want = {i.stage for i in items}
        return [n for n in graph.order if n in want]
    return list(graph.order)


def _dq(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _clusters(graph, names: list[str]):
    """The one walk of the drawing's clusters, shared by :func:`to_dot` and :func:`to_mermaid`:
    yields ``(kind, text, indent, k)`` in drawing order — ``("part", label, ...)`` and
    ``("fan", label, ...)`` open a cluster numbered ``k``, ``("node", stage name, ...)`` draws a
    stage, ``("end", "", ...)`` closes the innermost cluster; ``indent`` prefixes the line."""
    k = 0
    for part, groups in _groups(graph, names).items():
        ind = "  "
        if part:
            yield "part", part, "  ", k
            k += 1
            ind = "    "
        for grp, members in groups.items():
            fan = len(members) > 1 or bool(graph.nodes[members[0]].label)
            if fan:
                yield "fan", _short(grp) + f" ({len(members)} variants)", ind, k
                k += 1
            for n in members:
                yield "node", n, ind + "  ", k
            if fan:
                yield "end", "", ind, k
        if part:
            yield "end", "", "  ", k


def _edges(graph, names: list[str], ids: dict[str, str]):
    """``(from id, to id, input name)`` for every drawn edge."""
    for n in names:
        for kw, ups in graph.nodes[n].inputs.items():
            for u in ups:
                if u in ids:
                    yield ids[u], ids[n], kw


def to_dot(graph, items: Iterable[Any] | None = None) -> str:
    """The graph as Graphviz DOT (``digraph``); ``items``: the plan (``Engine.plan``) for the
    cached / to-run marks and to restrict the drawing to the needed stages."""
    items = list(items or [])
    by = _items(items)
    names = _needed(graph, items)
    ids = {n: f"n{i}" for i, n in enumerate(names)}
    L = [f"digraph {_dq(str(graph.name))} {{", "  rankdir=LR;",
         '  node [shape=box, style="rounded,filled", fontname="Helvetica", fontsize=10];',
         '  edge [color="#666666"];']
    styles = {"part": 'style=dashed; color="#888888";',
              "fan": 'style="rounded,filled"; fillcolor="#f4f4f4"; color="#bbbbbb";'}
    for kind, text, ind, k in _clusters(graph, names):
        if kind == "node":
            st, col = _status(by.get(text))
            label = _dq(_short(text) + ("\n" + st if st else "")).replace("\n", "\\n")
            L.append(f"{ind}{ids[text]} [label={label}, fillcolor={_dq(col)}, tooltip={_dq(text)}];")
        elif kind == "end":
            L.append(f"{ind}}}")
        else:
            L.append(f"{ind}subgraph cluster_{k} {{ label={_dq(text)}; {styles[kind]}")
    for u, v, kw in _edges(graph, names, ids):
        L.append(f"  {u} -> {v} [label={_dq(kw)}, fontsize=8];")
    L.append("}")
    return "\n".join(L) + "\n"


def _mq(s: str) -> str:
    """Mermaid node text: quoted, with the characters Mermaid's parser cares about escaped."""
    return '"' + s.replace('"', "#quot;").replace("\n", "<br/>") + '"'


def to_mermaid(graph, items: Iterable[Any] | None = None) -> str:
    """The graph as a Mermaid ``flowchart LR`` (same content as :func:`to_dot`)."""
    items = list(items or [])
    by = _items(items)
    names = _needed(graph, items)
    ids = {n: f"n{i}" for i, n in enumerate(names)}
    L = ["flowchart LR", f"  classDef cached fill:{CACHED},stroke:#2e7d32",
         f"  classDef run fill:{RUN},stroke:#e65100"]
    for kind, text, ind, k in _clusters(graph, names):
        if kind == "node":
            st, _ = _status(by.get(text))
            L.append(f"{ind}{ids[text]}[{_mq(_short(text) + (chr(10) + st if st else ''))}]")
        elif kind == "end":
            L.append(f"{ind}end")
        else:
            L.append(f"{ind}subgraph g{k}[{_mq(text)}]")
    for u, v, kw in _edges(graph, names, ids):
        L.append(f"  {u} -->|{kw}| {v}")
    for n in names:
        it = by.get(n)
        if it is not None:
            L.append(f"  class {ids[n]} {'cached' if it.status == 'cached' else 'run'}")
    return "\n".join(L) + "\n"


# -- a small structural parser for the Mermaid subset written above ---------------------------------
_NODE = re.compile(r'^(n\d+)\["((?:[^"]|#quot;)*)"\]$')
_SUB = re.compile(r'^subgraph (g\d+)\["((?:[^"]|#quot;)*)"\]$')
_EDGE = re.compile(r"^(n\d+) -->\|([A-Za-z_][A-Za-z0-9_]*)\| (n\d+)$")
_CLASSDEF = re.compile(r"^classDef (\w+) [\w:#,]+$")
_CLASS = re.compile(r"^class (n\d+) (\w+)$")


def parse_mermaid(text: str) -> dict[str, Any]:
    """Check ``text`` is a well-formed flowchart of the form :func:`to_mermaid` writes and return
    ``{"nodes": {id: label}, "edges": [(a, kw, b)], "groups": {id: (label, [members])},
    "classes": {id: class}}``. Raises ValueError naming the first bad line (unbalanced
    ``subgraph``/``end``, an edge to an undeclared node, an unknown class …)."""
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    if not lines or lines[0] not in ("flowchart LR", "flowchart TD", "graph LR", "graph TD"):
        raise ValueError(f"first line must declare a flowchart, got {lines[:1]}")
    nodes: dict[str, str] = {}
    edges, stack = [], []
    groups: dict[str, tuple[str, list[str]]] = {}
    classdefs: set[str] = set()
    classes: dict[str, str] = {}
    for i, ln in enumerate(lines[1:], 2):
        if m := _SUB.match(ln):
            if m.group(1) in groups:
                raise ValueError(f"line {i}: subgraph id {m.group(1)} reused")
            groups[m.group(1)] = (m.group(2), [])
            stack.append(m.group(1))
        elif ln == "end":
            if not stack:
                raise ValueError(f"line {i}: 'end' without subgraph")
            stack.pop()
        elif m := _NODE.match(ln):
            if m.group(1) in nodes:
                raise ValueError(f"line {i}: node {m.group(1)} declared twice")
            nodes[m.group(1)] = m.group(2)
            if stack:
                groups[stack[-1]][1].append(m.group(1))
        elif m := _EDGE.match(ln):
            a, kw, b = m.groups()
            for x in (a, b):
                if x not in nodes:
                    raise ValueError(f"line {i}: edge uses undeclared node {x}")
            edges.append((a, kw, b))
        elif m := _CLASSDEF.match(ln):
            classdefs.add(m.group(1))
        elif m := _CLASS.match(ln):
            if m.group(1) not in nodes or m.group(2) not in classdefs:
                raise ValueError(f"line {i}: class for unknown node or class: {ln}")
            classes[m.group(1)] = m.group(2)
        else:
            raise ValueError(f"line {i}: not a flowchart statement: {ln!r}")
    if stack:
        raise ValueError(f"subgraph {stack[-1]} not closed with 'end'")
    return {"nodes": nodes, "edges": edges, "groups": groups, "classes": classes}


def dot_to_svg(dot: str, timeout: float = 60) -> bytes | None:
    """Render DOT with Graphviz's ``dot -Tsvg`` (None when Graphviz is not installed or fails)."""
    exe = shutil.which("dot")
    if exe is None:
        return None
    try:
        p = subprocess.run([exe, "-Tsvg"], input=dot.encode(), capture_output=True, timeout=timeout)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return p.stdout if p.returncode == 0 and p.stdout.lstrip().startswith((b"<?xml", b"<svg")) else None


# -- the report's graph figures --------------------------------------------------------------------
class _Mark:
    """A plan-item stand-in for a finished run: computed now, or taken from the store."""

    def __init__(self, stage: str, ran: bool):
        self.stage, self.status = stage, ("run" if ran else "cached")
        self.reason = "computed in this run"


class _Sub:
    """The nodes of one part of a composite graph (names keep their ``part/`` prefix)."""

    def __init__(self, graph, names: list[str], name: str):
        self.nodes = {n: graph.nodes[n] for n in names}
        self.order = names
        self.name = name


def part_graphs(graph, executed: Iterable[str] = ()) -> dict[str, tuple[Any, list[Any]]]:
    """Per part of a composite graph (``table_4_1/…``; a plain graph is one part named after it):
    its sub-graph and cached / computed-now marks."""
    ran = set(executed)
    parts: dict[str, list[str]] = {}
    for n in graph.order:
        parts.setdefault(n.split("/", 1)[0] if "/" in n else str(graph.name), []).append(n)
    return {p: (_Sub(graph, ns, p), [_Mark(n, n in ran) for n in ns]) for p, ns in parts.items()}


def embed_graphs(files: dict[str, bytes], graph, executed: Iterable[str] = ()) -> dict[str, bytes]:
    """Fill each ``<!--GRAPH:part-->`` slot of the report's HTML with that part's stage graph as a
    captioned figure: ``figures/graph_<part>.svg`` rendered by Graphviz when ``dot`` is installed,
    else ``figures/graph_<part>.png`` drawn with matplotlib (the Mermaid text beside it). The
    Markdown gets the Mermaid block either way (GitHub renders it)."""
    import html as _html

    marks = [f"<!--GRAPH:{p}-->".encode() for p in part_graphs(graph)]
    if not any(m in v for v in files.values() for m in marks):
        return files
    out = dict(files)
    for part, (sub, items) in part_graphs(graph, executed).items():
        slot = f"<!--GRAPH:{part}-->".encode()
        if not any(slot in v for v in files.values()):
            continue
        n_run = sum(i.status == "run" for i in items)
        cap = (f"Stage graph of {part}: {len(items)} stages, {n_run} computed in this run (orange), "
               f"{len(items) - n_run} from the store (green); boxes group a fan-out's variants.")
        svg = dot_to_svg(to_dot(sub, items))
        mer = to_mermaid(sub, items)
        if svg is not None:
            out[f"figures/graph_{part}.svg"] = svg
            fig = (f"<figure class='graph'><div class='scroll'><img src='figures/graph_{part}.svg' "
                   f"alt='stage graph of {_html.escape(part)}'></div><figcaption>{_html.escape(cap)}</figcaption></figure>")
        else:   # drawn with matplotlib where Graphviz is not installed
            from motorlab.pipeline.results.figures import graph_png

            out[f"figures/graph_{part}.png"] = graph_png(sub, items)
            fig = (f"<figure class='graph'><div class='scroll'><img src='figures/graph_{part}.png' "
                   f"alt='stage graph of {_html.escape(part)}'></div><figcaption>{_html.escape(cap)}"
                   f"</figcaption><details><summary>Mermaid text</summary><pre class='mermaid scroll'>"
                   f"{_html.escape(mer)}</pre></details></figure>")
        for k, v in list(out.items()):
            if slot not in v:
                continue
            if k.endswith(".html"):
                out[k] = v.replace(slot, fig.encode())
            elif k.endswith(".md"):
                out[k] = v.replace(slot, f"```mermaid\n{mer}```\n\n*{cap}*".encode())
    return out
