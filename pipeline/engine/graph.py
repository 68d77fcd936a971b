"""The stage graph, read from a pipeline config (data, not code).

A pipeline config looks like::

    name: toy
    report: report            # the stage whose output feeds report/<experiment>.*
    stages:
      train_design:
        run: motorlab.stages.design.sample          # module.function
        with: [${design}, {n: ${scale.n_train}, dim: 6}]   # kwargs: a mapping or a list merged in order
                                           # (a component's config in the list: its parameters)
      train_data:
        run: motorlab.stages.simulate.equilibria
        inputs: {design: train_design}     # kwarg name -> upstream stage
        with: {plant: ${plant}}            # subtrees with _target_ are instantiated
      predictor:
        run: motorlab.stages.fit.inverse
        inputs: {data: train_data}
        with: {learner: ${learner}}
        foreach: {param: learner.n_neighbors, values: [1, 4], label: k}   # optional fan-out
      table:
        run: motorlab.stages.report.sweep_table
        inputs: {results: reaching}
        gather: true                       # receives lists over the fan-out, plus `labels`

Each stage may also set ``version`` (int, part of the key) and ``allow_nonfinite`` (bool).
"""
from __future__ import annotations

import copy
import importlib
import inspect
from dataclasses import dataclass, field
from typing import Any, Callable

from motorlab.pipeline.core.errors import code_error

STAGE_KEYS = {"run", "inputs", "with", "version", "foreach", "gather", "allow_nonfinite", "doc", "shard",
              "priority"}


class GraphError(ValueError):
    """The pipeline config is not a valid stage graph (the message names the culprit)."""


@dataclass
class Node:
    name: str             # expanded name, e.g. "predictor[k=4]"
    base: str             # name in the config
    run: str
    func_path: str
    params: dict[str, Any]        # resolved kwargs config (plain containers)
    inputs: dict[str, list[str]]  # kwarg -> upstream expanded names (list when gathered)
    gathered: set[str] = field(default_factory=set)
    labels: list[dict[str, Any]] | None = None   # for gather stages: one per gathered variant
    label: dict[str, Any] = field(default_factory=dict)  # this variant's label
    version: int = 1
    allow_nonfinite: bool = False
    uses_rng: bool = False
    uses_progress: bool = False
    shard: dict[str, Any] | None = None   # {"input": kwarg, "size": rows per chunk}
    param_names: frozenset = frozenset()
    # execution-only (in no key): among stages ready at the same time, a higher priority starts
    # first when independent stages run at once (executor.stages > 1), as Snakemake's `priority`
    priority: float = 0.0

    @property
    def func(self) -> Callable[..., Any]:
        """The stage function, imported on first use (plans never import stage code)."""
        return resolve_function(self.func_path, self.base)


@dataclass(frozen=True)
class Param:
    name: str
    kind: str   # "keyword", "var_keyword", "var_positional"


def _ast_signature(path: str, stage: str) -> list[Param] | None:
    """Parameter list of a first-party function read from its source (no import: fast plans)."""
    from motorlab.pipeline.engine.fingerprint import function_facts, module_file

    mod_name, _, fn_name = path.rpartition(".")
    f = module_file(mod_name) if mod_name else None
    if f is None:
        return None
    try:
        facts = function_facts(f, fn_name)
    except SyntaxError as e:
        raise GraphError(f"stage {stage!r}: cannot read {path!r}: {code_error(e)}") from None
    if facts is None:
        raise GraphError(f"stage {stage!r}: unknown function {path!r}")
    return [Param(str(n), str(k)) for n, k in facts["params"]]


def signature_of(path: str, stage: str) -> list[Param]:
    ps = _ast_signature(path, stage)
    if ps is not None:
        return ps
    fn = resolve_function(path, stage)
    out = []
    for p in inspect.signature(fn).parameters.values():
        kinds: dict[Any, str] = {p.VAR_KEYWORD: "var_keyword", p.VAR_POSITIONAL: "var_positional"}
        kind = kinds.get(p.kind, "keyword")
        out.append(Param(p.name, kind))
    return out


def resolve_function(path: str, stage: str) -> Callable[..., Any]:
    mod_name, _, fn_name = path.rpartition(".")
    if not mod_name:
        raise GraphError(f"stage {stage!r}: run must be 'module.function', got {path!r}")
    try:
        mod = importlib.import_module(mod_name)
    except ModuleNotFoundError as e:
        if e.name and mod_name.startswith(e.name):
            raise GraphError(f"stage {stage!r}: cannot import module {mod_name!r} ({e})") from None
        raise GraphError(f"stage {stage!r}: cannot import module {mod_name!r}: {code_error(e)}") from None
    except Exception as e:   # a syntax or other error in the module's code: its file and line
        raise GraphError(f"stage {stage!r}: cannot import module {mod_name!r}: {code_error(e)}") from None
    fn = getattr(mod, fn_name, None)
    if not callable(fn):
        raise GraphError(f"stage {stage!r}: unknown function {path!r}")
    return fn


def merge_with(spec: Any, stage: str) -> dict[str, Any]:
    """A stage's ``with``: a mapping, or a list of mappings merged in order. A list item that is
    a component's config (``with: ["${design}", {n: …}]``: the design group's option) gives the
    stage its parameters as keywords; its ``_target_`` names the class whose contract they follow
    (checked when the config is composed) and is not a keyword."""
    if spec is None:
        return {}
    if isinstance(spec, dict):
        return dict(spec)
    if isinstance(spec, list):
        out: dict[str, Any] = {}
        for part in spec:
            if part is None:
                continue
            if not isinstance(part, dict):
                raise GraphError(f"stage {stage!r}: every item of 'with' must be a mapping")
            out.update((k, v) for k, v in part.items() if k != "_target_")
        return out
    raise GraphError(f"stage {stage!r}: 'with' must be a mapping or a list of mappings")


def _set_path(d: dict[str, Any], path: str, value: Any, stage: str) -> None:
    """Set ``a.b.0.c`` inside nested dicts/lists (list items by index)."""
    parts = path.split(".")
    cur: Any = d
    for p in parts[:-1]:
        if isinstance(cur, list) and p.isdigit() and int(p) < len(cur):
            cur = cur[int(p)]
        elif isinstance(cur, dict) and isinstance(cur.get(p), (dict, list)):
            cur = cur[p]
        else:
            raise GraphError(f"stage {stage!r}: foreach param {path!r} does not name a config entry")
    last = parts[-1]
    if isinstance(cur, list):
        if not (last.isdigit() and int(last) < len(cur)):
            raise GraphError(f"stage {stage!r}: foreach param {path!r} does not name a config entry")
        cur[int(last)] = copy.deepcopy(value)
    else:
        cur[last] = copy.deepcopy(value)


def _fmt(v: Any) -> str:
    return str(v) if not isinstance(v, dict) else str(v.get("name", v.get("_target_", "cfg")))


class Graph:
    """Validated, expanded stage graph."""

    def __init__(self, nodes: dict[str, Node], order: list[str], report: str | None, name: str):
        self.nodes, self.order, self.report, self.name = nodes, order, report, name

    def prefixed(self, prefix: str) -> tuple[dict[str, Node], list[str]]:
        """This graph's nodes renamed ``prefix/name`` (keys are unchanged: ``base`` stays)."""
        ren = {n: f"{prefix}/{n}" for n in self.nodes}
        out = {}
        for n, node in self.nodes.items():
            c = copy.copy(node)
            c.name = ren[n]
            c.inputs = {kw: [ren[u] for u in ups] for kw, ups in node.inputs.items()}
            out[ren[n]] = c
        return out, [ren[n] for n in self.order]

    @classmethod
    def from_spec(cls, spec: dict[str, Any], parts: dict[str, "Graph"] | None = None) -> "Graph":
        """Build from a pipeline config. ``parts`` (for composite pipelines such as the thesis)
        are whole sub-graphs merged in under ``<part>/``; a stage reads their report stages as
        the gathered input ``parts``."""
        from motorlab.pipeline.core.legacy import upgrade_names

        stages = _check_spec(upgrade_names(spec))
        nodes, order, variants = _merge_parts(parts)
        _check_stages(stages, variants)
        base_order = _toposort({n: [u for u in _inputs_of(s, n).values() if u in stages]
                                for n, s in stages.items()})
        for base in base_order:
            s = stages[base]
            params, inputs, common = _stage_parts(base, s)
            fan = [variants[u] for u in inputs.values() if len(variants[u]) > 1]
            if s.get("gather", False):
                expanded = _expand_gather(base, params, inputs, common, variants)
            elif s.get("foreach") is not None:
                if fan:
                    raise GraphError(f"stage {base!r}: foreach on a stage whose inputs already fan out")
                expanded = _expand_foreach(base, s["foreach"], params, inputs, common, variants)
            elif fan:
                expanded = _expand_zip(base, fan, params, inputs, common, variants)
            else:
                expanded = [({}, Node(name=base, base=base, params=params,
                                      inputs={kw: [variants[u][0][1]] for kw, u in inputs.items()}, **common))]
            for _, node in expanded:
                nodes[node.name] = node
                order.append(node.name)
            variants[base] = [(lab, node.name) for lab, node in expanded]
        report = spec.get("report")
        if report is not None and report not in nodes:
            raise GraphError(f"pipeline 'report' names unknown stage {report!r}")
        g = cls(nodes, order, report, str(spec.get("name", "pipeline")))
        g.variants = variants  # type: ignore[attr-defined]
        return g

    def needed(self, targets: list[str]) -> list[str]:
        """Expanded stage names needed for ``targets`` (base or expanded names), in run order."""
        want: set[str] = set()
        todo: list[str] = []
        for t in targets:
            if t in self.nodes:
                todo.append(t)
            elif t in getattr(self, "variants", {}):
                todo.extend(n for _, n in self.variants[t])  # type: ignore[attr-defined]
            else:
                raise GraphError(f"unknown stage {t!r} (stages: {', '.join(sorted(self.variants))})")  # type: ignore[attr-defined]
        while todo:
            n = todo.pop()
            if n in want:
                continue
            want.add(n)
            for ups in self.nodes[n].inputs.values():
                todo.extend(ups)
        return [n for n in self.order if n in want]

    def sinks(self) -> list[str]:
        used = {u for n in self.nodes.values() for ups in n.inputs.values() for u in ups}
        return [n for n in self.order if n not in used]


# -- Graph.from_spec, one concern per function ---------------------------------------------------
Variants = dict[str, list[tuple[dict[str, Any], str]]]   # stage -> [(label, expanded name)]


def _check_spec(spec: Any) -> dict[str, dict[str, Any]]:
    if not isinstance(spec, dict) or not isinstance(spec.get("stages"), dict) or not spec["stages"]:
        raise GraphError("pipeline config must have a non-empty 'stages' mapping")
    return spec["stages"]


def _merge_parts(parts: dict[str, "Graph"] | None) -> tuple[dict[str, Node], list[str], Variants]:
    """A composite's sub-graphs, renamed ``<part>/<stage>``; their report stages form ``parts``."""
    nodes: dict[str, Node] = {}
    order: list[str] = []
    variants: Variants = {}
    if parts:
        variants["parts"] = []
        for pname, g in parts.items():
            if not g.report:
                raise GraphError(f"part {pname!r} has no report stage")
            pn, po = g.prefixed(pname)
            nodes.update(pn)
            order.extend(po)
            variants["parts"].append(({"part": pname}, f"{pname}/{g.report}"))
    return nodes, order, variants


def _check_stages(stages: dict[str, Any], external: Variants) -> None:
    """Each stage is a mapping with known fields and a ``run``, reading only known stages."""
    for name, s in stages.items():
        if not isinstance(s, dict):
            raise GraphError(f"stage {name!r} must be a mapping")
        unknown = set(s) - STAGE_KEYS
        if unknown:
            raise GraphError(f"stage {name!r}: unknown field(s) {sorted(unknown)} (allowed: {sorted(STAGE_KEYS)})")
        if "run" not in s:
            raise GraphError(f"stage {name!r} has no 'run'")
        for up in _inputs_of(s, name).values():
            if up not in stages and up not in external:
                raise GraphError(f"stage {name!r} reads unknown stage {up!r}")


def _stage_parts(base: str, s: dict[str, Any]) -> tuple[dict[str, Any], dict[str, str], dict[str, Any]]:
    """A stage's config kwargs, inputs and the Node fields every variant shares, checked against
    its function's signature (and its shard spec)."""
    sig = {p.name: p for p in signature_of(str(s["run"]), base)}
    params = merge_with(s.get("with"), base)
    inputs = _inputs_of(s, base)
    accepts_any = any(p.kind == "var_keyword" for p in sig.values())
    for kw in list(params) + list(inputs):
        if kw not in sig and not accepts_any:
            raise GraphError(f"stage {base!r}: {s['run']} has no parameter {kw!r} "
                             f"(it takes: {', '.join(sig)})")
    dup = set(params) & set(inputs)
    if dup:
        raise GraphError(f"stage {base!r}: {sorted(dup)} given both as input and in 'with'")
    shard = s.get("shard")
    if shard is not None:
        if not isinstance(shard, dict) or shard.get("input") not in inputs or \
                not isinstance(shard.get("size"), int) or shard["size"] < 1:
            raise GraphError(f"stage {base!r}: shard needs 'input' (one of its inputs: "
                             f"{sorted(inputs)}) and a positive integer 'size'")
        if "rng" in sig:
            raise GraphError(f"stage {base!r}: a sharded stage cannot take rng")
    priority = s.get("priority", 0)
    if isinstance(priority, bool) or not isinstance(priority, (int, float)) or priority != priority:
        raise GraphError(f"stage {base!r}: priority must be a number (among stages ready at the same "
                         f"time a higher one starts first; default 0), got {priority!r}")
    common = dict(run=str(s["run"]), func_path=str(s["run"]), version=int(s.get("version", 1)),
                  priority=float(priority),
                  shard=shard, allow_nonfinite=bool(s.get("allow_nonfinite", False)),
                  uses_rng="rng" in sig, uses_progress="progress" in sig,
                  param_names=frozenset(sig))
    return params, inputs, common


def _expand_gather(base: str, params: dict[str, Any], inputs: dict[str, str], common: dict[str, Any],
                   variants: Variants) -> list[tuple[dict[str, Any], Node]]:
    """One node receiving every variant of its fanned-out inputs as lists (plus their labels)."""
    fanned = {kw for kw, u in inputs.items() if any(lab for lab, _ in variants[u])}
    ins = {kw: [n for _, n in variants[u]] for kw, u in inputs.items()}
    labels = None
    for kw in fanned:
        labels = [lab for lab, _ in variants[inputs[kw]]]
    return [({}, Node(name=base, base=base, params=params, inputs=ins, gathered=fanned, labels=labels,
                      **common))]


def _expand_foreach(base: str, fe: Any, params: dict[str, Any], inputs: dict[str, str],
                    common: dict[str, Any], variants: Variants) -> list[tuple[dict[str, Any], Node]]:
    """One node per value of ``foreach.param`` (or per mapping of overrides with ``merge``)."""
    if not isinstance(fe, dict) or "param" not in fe or not isinstance(fe.get("values"), list) or not fe["values"]:
        raise GraphError(f"stage {base!r}: foreach needs 'param' and a non-empty list 'values'")
    label_key = fe.get("label", fe["param"].split(".")[-1])
    labels = fe.get("labels") or [_fmt(v) for v in fe["values"]]
    if len(labels) != len(fe["values"]):
        raise GraphError(f"stage {base!r}: foreach 'labels' and 'values' differ in length")
    out = []
    for val, lab in zip(fe["values"], labels):
        p = copy.deepcopy(params)
        if fe.get("merge"):   # each value is a mapping of overrides inside `param`
            if not isinstance(val, dict):
                raise GraphError(f"stage {base!r}: foreach with merge needs mapping values")
            for k, v in val.items():
                _set_path(p, f"{fe['param']}.{k}", v, base)
        else:
            _set_path(p, fe["param"], val, base)
        name = f"{base}[{label_key}={lab}]"
        out.append(({label_key: lab}, Node(name=name, base=base, params=p,
                                           inputs={kw: [variants[u][0][1]] for kw, u in inputs.items()},
                                           label={label_key: lab}, **common)))
    return out


def _expand_zip(base: str, fan: list[list[tuple[dict[str, Any], str]]], params: dict[str, Any],
                inputs: dict[str, str], common: dict[str, Any],
                variants: Variants) -> list[tuple[dict[str, Any], Node]]:
    """One node per variant of its fanned-out inputs (which must fan out alike), zipped."""
    n = len(fan[0])
    if any(len(f) != n for f in fan):
        raise GraphError(f"stage {base!r}: inputs fan out over different foreach stages")
    out = []
    for i in range(n):
        lab = fan[0][i][0]
        suffix = ",".join(f"{k}={v}" for k, v in lab.items())
        ins = {kw: [variants[u][i][1] if len(variants[u]) > 1 else variants[u][0][1]]
               for kw, u in inputs.items()}
        out.append((lab, Node(name=f"{base}[{suffix}]", base=base, params=copy.deepcopy(params), inputs=ins,
                              label=dict(lab), **common)))
    return out


def _inputs_of(s: dict[str, Any], name: str) -> dict[str, str]:
    ins = s.get("inputs") or {}
    if isinstance(ins, list):
        ins = {i: i for i in ins}
    if not isinstance(ins, dict) or not all(isinstance(v, str) for v in ins.values()):
        raise GraphError(f"stage {name!r}: 'inputs' must map parameter names to stage names")
    return dict(ins)


def _toposort(deps: dict[str, list[str]]) -> list[str]:
    order: list[str] = []
    state: dict[str, int] = {}

    def visit(n: str, path: list[str]) -> None:
        if state.get(n) == 2:
            return
        if state.get(n) == 1:
            cyc = path[path.index(n):] + [n]
            raise GraphError(f"stage graph has a cycle: {' -> '.join(cyc)}")
        state[n] = 1
        for d in deps[n]:
            visit(d, path + [n])
        state[n] = 2
        order.append(n)

    for n in deps:
        visit(n, [])
    return order
