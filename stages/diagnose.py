"""Workspace diagnostics: is the training design any good on this plant?

The ``diagnose`` stage (cached, in the reaching / tracking pipelines after the simulate stage)
summarises the simulate stage's per-sample flags over the design:

* **fraction settled** (``converged``) and, for the unsettled, why (``reason``: still moving
  at the cap, oscillating);
* **fraction at a joint limit**, of the settled samples (``at_limit``; plants that cannot tell
  have none);
* **workspace extent and thickness**: the 5–95 % width of the settled site positions along
  their principal axes (largest = extent, smallest = thickness), and the range per axis;
* **per-actuator site excursion**: each actuator's activation is split into ``EXCURSION_BINS``
  quantile bins and an additive model of the settled site positions is fitted (one offset per
  bin per actuator, least squares); the excursion is the largest distance between an
  actuator's offsets (how far the site moves as that actuator alone sweeps its range, the
  others' effects removed); an actuator whose excursion is below ``max(NO_EFFECT_ABS, NO_EFFECT_REL × extent)``
  has **no effect**.

The design is **degenerate** when more than ``max_at_limit`` (0.5) of the settled samples rest
on a joint limit or fewer than ``min_settled`` (0.9) of all samples settle. The stage's output
carries ``warning``, one line naming what is wrong and the fix to try; the runner prints it
(also when the stage was cached) and, with ``diagnostics.strict: true``, fails the run with it.
(The per-actuator excursion is computed here, not by the simulate stage: the engine concatenates
a sharded simulate stage's outputs row-wise, so they can only be per-sample.)
"""
from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from motorlab.pipeline.core.errors import DegenerateDesign  # noqa: F401 (the runner raises it)
from motorlab.plants.base import SETTLE_REASONS

EXCURSION_BINS = 5
NO_EFFECT_ABS = 1e-4    # m
NO_EFFECT_REL = 0.02    # of the workspace extent

__all__ = ["workspace", "DegenerateDesign", "EXCURSION_BINS"]


def _widths(q: np.ndarray) -> np.ndarray:
    """5–95 % widths (m) of ``q`` (n, d) along its principal axes, largest first."""
    if len(q) < 2:
        return np.zeros(q.shape[1])
    c = q - q.mean(axis=0)
    _, _, vt = np.linalg.svd(c, full_matrices=False)
    proj = c @ vt.T
    w = np.percentile(proj, 95, axis=0) - np.percentile(proj, 5, axis=0)
    out = np.zeros(q.shape[1])
    out[:w.size] = np.sort(w)[::-1]
    return out


def excursions(u: np.ndarray, q: np.ndarray, bins: int = EXCURSION_BINS) -> np.ndarray:
    """(m,) site excursion (m) per actuator (module docstring): each actuator's activation is
    split into ``bins`` quantile bins, and an additive model ``q ≈ c + Σ_j f_j(bin of u_j)`` is
    fitted by least squares (so the other actuators' effects do not leak into one actuator's,
    whatever the design); the excursion is the largest distance between two of ``f_j``'s values."""
    u = np.asarray(u, dtype=float)
    q = np.asarray(q, dtype=float)
    n, m = u.shape
    out = np.zeros(m)
    if n < 2:
        return out
    cols, owner = [np.ones(n)], [-1]
    for j in range(m):
        edges = np.unique(np.quantile(u[:, j], np.linspace(0, 1, bins + 1)))
        if edges.size < 2:
            continue
        idx = np.clip(np.searchsorted(edges, u[:, j], side="right") - 1, 0, edges.size - 2)
        for b in np.unique(idx)[1:]:   # the first bin is the reference (0)
            cols.append((idx == b).astype(float))
            owner.append(j)
    X = np.stack(cols, axis=1)
    coef, *_ = np.linalg.lstsq(X, q, rcond=None)
    owner = np.asarray(owner)
    for j in range(m):
        f = np.vstack([np.zeros((1, q.shape[1])), coef[owner == j]])
        if len(f) > 1:
            out[j] = float(np.linalg.norm(f[:, None, :] - f[None, :, :], axis=2).max())
    return out


def _fmt_list(v: np.ndarray) -> str:
    return "[" + ",".join(f"{x:.3g}" for x in np.asarray(v, dtype=float)) + "]"


def _degeneracy_warning(u: np.ndarray, ok: np.ndarray, lim: np.ndarray | None, counts: dict,
                        bounds: dict | None, max_at_limit: float, min_settled: float) -> str:
    """The one-line warning for a degenerate design ("" when it is not): too many settled
    samples on a joint limit (``lim``: None when the plant reports none), or too few settled,
    each with the fix to try."""
    n, n_ok = len(ok), int(ok.sum())
    settled = n_ok / n if n else 0.0
    problems, fixes = [], []
    if lim is not None and n_ok:
        at_limit = float(lim[ok].mean())
        if at_limit > max_at_limit:
            problems.append(f"{100 * at_limit:.0f} % of the {n_ok} settled samples rest on a joint limit "
                            f"(> {100 * max_at_limit:.0f} %)")
            fixes.append(_at_limit_fix(u, ok & ~lim, bounds))
    if n and settled < min_settled:
        why = ", ".join(f"{counts[r]} {r}" for r in ("moving", "oscillating") if counts[r])
        problems.append(f"only {100 * settled:.0f} % of {n} samples settle (< {100 * min_settled:.0f} %; "
                        f"unsettled: {why or 'none'})")
        fixes.append(_unsettled_fix(counts))
    return ("degenerate design: " + "; ".join(problems) + "; try " + " and ".join(fixes)
            if problems else "")


def workspace(*, data: dict, bounds: dict | None = None, max_at_limit: float = 0.5,
              min_settled: float = 0.9) -> dict:
    """Summarise a simulate stage's output ``data`` (see the module docstring).

    Parameters
    ----------
    data : the simulate stage's output (``u``, ``q``, ``converged``; ``reason``, ``at_limit``
        where present).
    bounds : the ``design_range`` stage's output (the box the design was drawn in), shown in the
        table and used to suggest a smaller ``design.high``.
    max_at_limit, min_settled : the degeneracy thresholds.

    Returns
    -------
    dict — ``summary`` (JSON: the numbers below), ``table`` (DataFrame ``quantity``, ``value``
    (text), for the report), ``excursion_cm`` (m,), ``degenerate`` (bool), ``warning`` (str, ""
    when not degenerate), ``notes`` (list of str).
    """
    u = np.asarray(data["u"], dtype=float)
    q = np.asarray(data["q"], dtype=float)
    ok = np.asarray(data["converged"], dtype=bool)
    n = len(ok)
    reason = np.asarray(data.get("reason", np.where(ok, 0, 1)), dtype=int)
    has_limit = "at_limit" in data
    lim = np.asarray(data["at_limit"], dtype=bool) if has_limit else np.zeros(n, dtype=bool)
    n_ok = int(ok.sum())
    settled = n_ok / n if n else 0.0
    at_limit = float(lim[ok].mean()) if (has_limit and n_ok) else 0.0
    counts = {r: int(np.sum(reason == i)) for i, r in enumerate(SETTLE_REASONS)}
    qs, us = q[ok], u[ok]
    widths = _widths(qs) if n_ok else np.zeros(q.shape[1])
    span = np.ptp(qs, axis=0) if n_ok else np.zeros(q.shape[1])
    exc = excursions(us, qs) if n_ok else np.zeros(u.shape[1])
    extent = float(widths[0]) if widths.size else 0.0
    names = list((bounds or {}).get("info", {}).get("actuators") or [f"u{j}" for j in range(u.shape[1])])
    dead = [names[j] for j in range(len(exc)) if exc[j] < max(NO_EFFECT_ABS, NO_EFFECT_REL * extent)]

    warning = _degeneracy_warning(u, ok, lim if has_limit else None, counts, bounds,
                                  max_at_limit, min_settled)
    degenerate = bool(warning)

    summary, rows = _summary_rows(n, n_ok, settled, at_limit if has_limit else None, counts, widths,
                                  span, extent, names, exc, dead, degenerate)
    if bounds is not None:
        rows += _range_rows(bounds, summary)
    rows.append(("degenerate", "yes" if degenerate else "no"))
    table = pd.DataFrame(rows, columns=["quantity", "value"])
    notes = _notes(settled, at_limit if has_limit else None, extent, summary["thickness_cm"], dead,
                   bounds, warning)
    return {"summary": summary, "table": table, "excursion_cm": 100 * exc,
            "degenerate": degenerate, "warning": warning, "notes": notes}


def _summary_rows(n: int, n_ok: int, settled: float, at_limit: float | None, counts: dict[str, int],
                  widths: np.ndarray, span: np.ndarray, extent: float, names: list[str],
                  exc: np.ndarray, dead: list[str], degenerate: bool
                  ) -> tuple[dict[str, Any], list[tuple[str, str]]]:
    """The summary (JSON) and the report table's rows, before the design range's."""
    summary: dict[str, Any] = {
        "samples": n, "settled": n_ok, "fraction_settled": settled,
        "fraction_at_limit": at_limit,
        "unsettled": {r: counts[r] for r in SETTLE_REASONS[1:]},
        "extent_cm": 100 * extent, "thickness_cm": 100 * float(widths[-1]) if widths.size else 0.0,
        "principal_widths_cm": (100 * widths).tolist(), "range_cm": (100 * span).tolist(),
        "excursion_cm": dict(zip(names, (100 * exc).tolist())), "no_effect": dead,
        "degenerate": degenerate,
    }
    rows = [("samples", f"{n}"), ("fraction settled", f"{settled:.4g}"),
            ("unsettled: still moving at the cap", f"{counts['moving']}"),
            ("unsettled: oscillating at the cap", f"{counts['oscillating']}"),
            ("fraction of settled at a joint limit",
             f"{at_limit:.4g}" if at_limit is not None else "n/a (plant does not tell)"),
            ("workspace extent (cm, 5-95 % along the main axis)", f"{100 * extent:.4g}"),
            ("workspace thickness (cm, 5-95 % along the thinnest axis)", f"{summary['thickness_cm']:.4g}"),
            ("range per axis (cm)", _fmt_list(100 * span))]
    rows += [(f"site excursion over {nm} (cm)", f"{100 * e:.4g}") for nm, e in zip(names, exc)]
    rows.append(("actuators with no effect", ", ".join(dead) or "none"))
    return summary, rows


def _notes(settled: float, at_limit: float | None, extent: float, thickness_cm: float,
           dead: list[str], bounds: dict | None, warning: str) -> list[str]:
    """The report's notes: one line of numbers, and the warning when the design is degenerate."""
    notes = [f"Workspace diagnostics: {100 * settled:.1f} % settled"
             + (f", {100 * at_limit:.1f} % of them at a joint limit" if at_limit is not None else "")
             + f"; extent {100 * extent:.3g} cm, thickness {thickness_cm:.3g} cm"
             + (f"; no effect: {', '.join(dead)}" if dead else "")
             + (f"; design range high {_fmt_list(bounds['high'])}"
                + (" (auto)" if bounds.get('info', {}).get('auto') else "") if bounds is not None else "")
             + "."]
    if warning:
        notes.append("Warning: " + warning + ".")
    return notes


def _at_limit_fix(u: np.ndarray, free: np.ndarray, bounds: dict | None) -> str:
    """What to try when too many settled samples rest on a joint limit (``free``: settled and
    not at a limit): a smaller box, or what ``design.high=auto`` could not do."""
    hi = np.asarray((bounds or {}).get("high", u.max(axis=0)), dtype=float)
    lo = np.asarray((bounds or {}).get("low", u.min(axis=0)), dtype=float)
    # a smaller box to try: per actuator, the largest activation among the free settled
    # samples (half the range where none is free)
    sugg = np.where(free.any(), u[free].max(axis=0) if free.any() else hi, lo + 0.5 * (hi - lo))
    sugg = np.where(sugg > lo, sugg, lo + 0.5 * (hi - lo))
    info = (bounds or {}).get("info", {})
    if info.get("auto") and not info.get("reached", True):
        # auto already ran and no upper bound reached its target: a smaller box will not help
        return ("raising design.low (co-contraction) or a model whose joints do not rest on "
                "their limits (joint stiffness, wider ranges) — no upper bound keeps the pilot "
                f"under design.auto_target={info.get('target')} on this model (auto stopped at "
                f"{_fmt_list(hi)}, pilot {100 * float(info.get('at_limit', 1.0)):.0f} % at a limit)")
    if info.get("auto"):
        # the pilot passed but the full design does not: a stricter target or a larger pilot
        return (f"a lower design.auto_target (now {info.get('target')}) or a larger "
                f"design.auto_pilot (now {info.get('pilot')}), or design.high={_fmt_list(sugg)}")
    return f"design.high=auto or design.high={_fmt_list(sugg)}"


def _unsettled_fix(counts: dict[str, int]) -> str:
    """What to try when too few samples settle: by whether they were moving or swinging."""
    if counts["moving"] >= counts["oscillating"]:
        return "a longer settling cap (plant.max_time=...)"
    # a lightly damped limb swings for seconds before it settles (MyoElbow: 4-6 s)
    return ("a longer settling cap (plant.max_time=...) if the swing decays, else more "
            "damping in the model or a looser plant.speed_tol")


def _range_rows(bounds: dict, summary: dict[str, Any]) -> list[tuple[str, str]]:
    """The design range's table rows (and its entries in ``summary``, added in place)."""
    info = bounds.get("info", {})
    rows = [("design range low", _fmt_list(bounds["low"])),
            ("design range high" + (" (auto)" if info.get("auto") else ""), _fmt_list(bounds["high"]))]
    if info.get("auto"):
        rows.append(("auto: pilot at-limit fraction / target",
                     f"{info.get('at_limit', float('nan')):.3g} / {info.get('target')}"
                     + ("" if info.get("reached", True) else " (target not reached)")))
        rows.append(("auto: pilot settles (samples each)", f"{info.get('evaluations')} ({info.get('pilot')})"))
    summary["design_low"] = np.asarray(bounds["low"], dtype=float).tolist()
    summary["design_high"] = np.asarray(bounds["high"], dtype=float).tolist()
    summary["design_auto"] = {k: v for k, v in info.items() if k != "actuators"} if info.get("auto") else None
    return rows
