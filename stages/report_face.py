"""Chapter 3's report stages (the face): forward-kriging figures and table 3.1, the search
report of table 3.2 (ours beside the thesis's)."""
from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from motorlab.stages.report import _as_list, _safe


def face_forward_figures(*, plant, test: dict, evaluations: list, pose_range: dict,
                         labels: list[dict] | None = None) -> dict:
    """Figs. 3.1 (mesh and muscle regions), 3.3 (moving points by range), 3.4 (test pose vs
    forward prediction, one per method)."""
    from motorlab.stages.face import figures, forward_example_figure

    out = {k: v for k, v in figures(plant=plant, pose_range=pose_range).items()}
    labels = labels or [{"method": str(i)} for i in range(len(evaluations))]
    for lab, ev in zip(labels, _as_list(evaluations)):
        m = str(next(iter(lab.values())))
        out[f"fig_forward_{_safe(m)}"] = forward_example_figure(plant=plant, test=test, evaluation=ev,
                                                                method=m)["fig_pose_overlay"]
    return out


def face_forward_table(*, results: list, labels: list[dict] | None = None, thesis: dict | None = None,
                       figures: dict | None = None) -> dict:
    """Table 3.1: forward kriging, one row per method (manual / MLE correlation parameters)."""
    rows = []
    labels = labels or [{"method": str(i)} for i in range(len(results))]
    for lab, r in zip(labels, _as_list(results)):
        m = str(next(iter(lab.values())))
        row = {"method": m}
        rec = r["table"].iloc[0].to_dict()
        row.update({k: rec[k] for k in ("avg_pose_error", "max_pose_error", "predict_time_s") if k in rec})
        for c, v in ((thesis or {}).get(m) or {}).items():
            row[f"thesis_{c}"] = v
        rows.append(row)
    out: dict[str, Any] = {"table": pd.DataFrame(rows)}
    for k, v in (figures or {}).items():
        if isinstance(v, (bytes, bytearray)):
            out[k[4:] if k.startswith("fig_") else k] = bytes(v)
    return out


def face_search_report(*, plant, targets: dict, regression: dict, random_search: dict,
                       kriging_search: dict, random_inverse: dict | None = None,
                       inverse_model: dict | None = None, thesis: dict | None = None,
                       thesis_extra: dict | None = None) -> dict:
    """Table 3.2 (28 boundary poses: regression only, local search from random starts,
    regression + local search) and the §3.2.3 / §3.3.2 figures and numbers."""
    thesis = thesis or {}
    reg = regression["table"].iloc[0].to_dict()
    rows = [{"method": "regression only", "activation_error": reg["activation_error"],
             "avg_pose_error": reg["avg_pose_error"], "max_pose_error": reg["max_pose_error"],
             "iterations": 0.0, "evaluations": 1.0, "wall_s": reg.get("predict_time_s", 0.0),
             "n_exact": float("nan")}]
    for name, s in (("local search (random starts)", random_search),
                    ("regression + local search", kriging_search)):
        m = s["summary"].iloc[0].to_dict()
        rows.append({"method": name, **{k: m[k] for k in ("activation_error", "avg_pose_error", "max_pose_error",
                                                           "iterations", "evaluations", "wall_s")},
                     "n_exact": m.get("n_exact")})
    for r in rows:
        for c, v in (thesis.get(r["method"]) or {}).items():
            r[f"thesis_{c}"] = v
    out: dict[str, Any] = {"table": pd.DataFrame(rows)}
    ks = kriging_search["summary"].iloc[0].to_dict()
    rs = random_search["summary"].iloc[0].to_dict()
    out["table_search_details"] = _search_details(reg, ks, rs, random_inverse, inverse_model,
                                                  thesis_extra or {})
    out.update(_boundary_figures(plant, targets, regression, kriging_search))
    out["notes"] = [f"Local search: {int(ks['n_exact'])} of {int(ks['n_cases'])} boundary cases converge exactly "
                    f"from kriging starts, {int(rs['n_exact'])} from random starts (thesis: 20 of 28)."]
    return out


def _search_details(reg: dict, ks: dict, rs: dict, random_inverse: dict | None,
                    inverse_model: dict | None, thesis_extra: dict) -> pd.DataFrame:
    """Table 3.2's companion numbers (quantity, ours, thesis): inverse kriging's errors on random
    and boundary poses, exact convergences, iterations and wall time per case of both searches."""
    extra = []
    if random_inverse is not None:
        ri = random_inverse["table"].iloc[0].to_dict()
        extra.append({"quantity": "inverse kriging on random test poses: activation error",
                      "ours": ri["activation_error"], "thesis": thesis_extra.get("random_activation_error")})
        extra.append({"quantity": "inverse kriging on random test poses: avg pose error",
                      "ours": ri["avg_pose_error"], "thesis": thesis_extra.get("random_avg_pose_error")})
        extra.append({"quantity": "inverse kriging on random test poses: max pose error",
                      "ours": ri["max_pose_error"], "thesis": thesis_extra.get("random_max_pose_error")})
    extra.append({"quantity": "inverse kriging on the 28 boundary poses: activation error",
                  "ours": reg["activation_error"], "thesis": thesis_extra.get("boundary_activation_error")})
    extra.append({"quantity": f"exact convergences of regression + local search (of {int(ks['n_cases'])})",
                  "ours": float(ks["n_exact"]), "thesis": thesis_extra.get("n_exact")})
    extra.append({"quantity": "local-search iterations per case, random starts", "ours": rs["iterations"],
                  "thesis": thesis_extra.get("iterations_random")})
    extra.append({"quantity": "local-search iterations per case, kriging starts", "ours": ks["iterations"],
                  "thesis": thesis_extra.get("iterations_kriging")})
    extra.append({"quantity": "wall time per case (s), random starts", "ours": rs["wall_s"],
                  "thesis": thesis_extra.get("wall_s_random")})
    extra.append({"quantity": "wall time per case (s), kriging starts", "ours": ks["wall_s"],
                  "thesis": thesis_extra.get("wall_s_kriging")})
    if inverse_model is not None and "build_time_s" in inverse_model:
        extra.append({"quantity": "inverse kriging build time (s)", "ours": float(inverse_model["build_time_s"]),
                      "thesis": None})
    df = pd.DataFrame(extra)
    df["thesis"] = pd.to_numeric(df["thesis"], errors="coerce")
    return df


def _boundary_figures(plant, targets: dict, regression: dict, kriging_search: dict) -> dict[str, bytes]:
    """The worst boundary case (by regression's average pose error): regression only vs
    regression + local search (Fig. 3.5), and the local search's history (Fig. 3.6)."""
    from motorlab.stages.face import local_search_history_figure, pose_overlay_figure

    out: dict[str, bytes] = {}
    P = np.asarray(targets["poses"])
    n_searched = len(kriging_search["table"])
    per = regression.get("per_case")
    worst = int(np.argmax(np.asarray(per["avg_pose_error"])[:n_searched])) if isinstance(per, pd.DataFrame) \
        and "avg_pose_error" in per else 0
    u_hat = np.asarray(regression["u_hat"])[worst]
    out["boundary_regression"] = pose_overlay_figure(plant=plant, target=P[worst], predicted=plant.pose(u_hat),
                                                     title=f"case {worst}: regression only")["fig_pose_overlay"]
    tab = kriging_search["table"]
    cols = [c for c in tab.columns if str(c).startswith("u_hat_")]
    if cols:
        u_ls = tab.iloc[worst][cols].to_numpy(dtype=float)
        out["boundary_regression_local_search"] = pose_overlay_figure(
            plant=plant, target=P[worst], predicted=plant.pose(u_ls),
            title=f"case {worst}: regression + local search")["fig_pose_overlay"]
    try:
        out["local_search_history"] = local_search_history_figure(search=kriging_search, case=worst)["fig_local_search"]
    except Exception:
        pass
    return out
