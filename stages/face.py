"""Chapter-3 stages (mid-face skin): pose range, forward/inverse kriging, boundary cases, local
search, figures. Pure functions under the contract of stages/common.py.

Poses travel flattened: (n, 326) arrays in (x0, y0, x1, y1, …) order, atlas units (face ≈ 1 wide).
Errors are the thesis's relative per-point errors (eqs. 3.8–3.10, plants/face/metrics.py).
"""
from __future__ import annotations

import itertools
import logging
import time
from typing import Literal

import numpy as np
from sklearn.base import clone

from motorlab.plants.face.metrics import activation_error, moving_mask, point_range, pose_errors
from motorlab.stages.common import fig_to_png, null_progress

_log = logging.getLogger("motorlab")


# -- data ---------------------------------------------------------------------------------------
def uniform_activations(*, n_samples: int, rng: np.random.Generator, n_muscles: int = 7) -> np.ndarray:
    """(n_samples, n_muscles) i.i.d. uniform activations in [0, 1] (the thesis's random test sets)."""
    return rng.uniform(0.0, 1.0, size=(int(n_samples), int(n_muscles)))


def _poses(plant, U: np.ndarray, progress, desc: str, chunk: int = 100) -> tuple[np.ndarray, np.ndarray]:
    U = np.asarray(U, dtype=float)
    if U.ndim != 2 or U.shape[1] != len(plant.muscles):
        raise ValueError(f"activations must have shape (n, {len(plant.muscles)}), got {U.shape}")
    out = np.empty((len(U), len(plant.config_names)))
    iters = np.zeros(len(U), dtype=np.int64)
    t0 = time.perf_counter()
    with progress(total=len(U), desc=desc) as bar:
        for i in range(0, len(U), chunk):
            eq = plant.settle_batch(U[i:i + chunk])
            out[i:i + len(eq.q)] = eq.q
            iters[i:i + len(eq.q)] = eq.steps
            done = i + len(eq.q)
            eta = (time.perf_counter() - t0) / done * (len(U) - done)
            if hasattr(bar, "set_description"):
                bar.set_description(f"{desc} (ETA {eta:.0f} s)")
            bar.update(len(eq.q))
    return out, iters


def pose_range(*, plant, n_samples: int, rng: np.random.Generator, threshold: float = 0.05,
               progress=null_progress) -> dict:
    """Per-point range r(p_i) from ``n_samples`` uniform random activations (thesis: 500,000).

    Returns ``range`` (163,) atlas units, ``moving`` (163,) bool (r > threshold), ``n_moving``,
    ``threshold``, ``n_samples``, ``wall_s``.
    """
    t0 = time.perf_counter()
    U = uniform_activations(n_samples=n_samples, rng=rng, n_muscles=len(plant.muscles))
    P, _ = _poses(plant, U, progress, "pose range")
    r = point_range(P)
    mask = moving_mask(r, threshold)
    return {"range": r, "moving": mask, "n_moving": int(mask.sum()), "threshold": float(threshold),
            "n_samples": int(n_samples), "wall_s": time.perf_counter() - t0}


def range_activations(*, n_samples: int, rng: np.random.Generator, n_muscles: int = 7) -> np.ndarray:
    """The random activations (n_samples, n_muscles) of the per-point range, drawn exactly as
    :func:`pose_range` draws them (so a stage of the same name draws the same ones)."""
    return uniform_activations(n_samples=n_samples, rng=rng, n_muscles=n_muscles)


def pose_extremes(*, plant, activations: np.ndarray, progress=null_progress) -> dict:
    """Per-coordinate extremes of the poses of a chunk of activations (n, 7); a shardable
    stage (one row of each array per chunk).

    Returns ``low`` and ``high`` (1, 326) atlas units (min and max over the chunk's poses),
    ``n_samples`` (1,) and ``wall_s`` (1,). Minima and maxima are exact, so the extremes of
    the chunks' extremes are those of all poses, whatever the chunking."""
    t0 = time.perf_counter()
    P, _ = _poses(plant, np.asarray(activations, dtype=float), progress, "pose range")
    return {"low": P.min(axis=0)[None], "high": P.max(axis=0)[None],
            "n_samples": np.array([len(P)], np.int64), "wall_s": np.array([time.perf_counter() - t0])}


def range_from_extremes(*, extremes: dict, threshold: float = 0.05) -> dict:
    """The :func:`pose_range` output from the merged ``pose_extremes`` arrays (one row per
    chunk): ``range`` (163,), ``moving``, ``n_moving``, ``threshold``, ``n_samples``, ``wall_s``
    (the chunks' compute seconds) — bit for bit :func:`pose_range`'s numbers for the same
    activations (``metrics.point_range`` of the per-point bounding boxes)."""
    lo = np.asarray(extremes["low"]).min(axis=0).reshape(-1, 2)
    hi = np.asarray(extremes["high"]).max(axis=0).reshape(-1, 2)
    r = np.linalg.norm(hi - lo, axis=-1)
    mask = moving_mask(r, threshold)
    return {"range": r, "moving": mask, "n_moving": int(mask.sum()), "threshold": float(threshold),
            "n_samples": int(np.sum(extremes["n_samples"])),
            "wall_s": float(np.sum(extremes["wall_s"]))}


def forward_data(*, plant, design: np.ndarray, progress=null_progress) -> dict:
    """Poses of a design (n, 7) in [0, 1]: ``U`` (n, 7), ``poses`` (n, 326), ``newton_iters`` (n,),
    ``wall_s``."""
    t0 = time.perf_counter()
    U = np.clip(np.asarray(design, dtype=float), 0.0, 1.0)
    P, iters = _poses(plant, U, progress, "face poses")
    return {"U": U, "poses": P, "newton_iters": iters, "wall_s": time.perf_counter() - t0}


def boundary_poses(*, plant) -> dict:
    """The 28 boundary cases of §3.2.3: 7 single-muscle and 21 two-muscle full activations.

    Returns ``U`` (28, 7), ``poses`` (28, 326), ``labels`` (list of "m" or "m1+m2").
    """
    m = len(plant.muscles)
    rows, labels = [], []
    for k in (1, 2):
        for combo in itertools.combinations(range(m), k):
            u = np.zeros(m)
            u[list(combo)] = 1.0
            rows.append(u)
            labels.append("+".join(plant.muscles[i] for i in combo))
    U = np.array(rows)
    P, _ = _poses(plant, U, null_progress, "boundary poses")
    return {"U": U, "poses": P, "labels": labels}


# -- forward model ------------------------------------------------------------------------------
def fit_forward(*, train: dict, learner) -> dict:
    """Fit a clone of ``learner`` on U (n, 7) → poses (n, 326).

    Returns ``model``, ``build_time_s``, ``n_train``."""
    est = clone(learner)
    t0 = time.perf_counter()
    est.fit(np.asarray(train["U"]), np.asarray(train["poses"]))
    return {"model": est, "build_time_s": time.perf_counter() - t0, "n_train": int(len(train["U"]))}


def evaluate_forward(*, model, test: dict, pose_range: dict, method: str = "") -> dict:
    """Forward prediction errors on a test set (table 3.1).

    Returns ``table`` (one row: method, avg_pose_error, max_pose_error, predict_time_s, n_test;
    errors are means over the test poses) and ``per_case`` (avg/max error per test pose) and
    ``predicted`` (n_test, 326).
    """
    import pandas as pd

    est = model["model"] if isinstance(model, dict) else model
    t0 = time.perf_counter()
    P_hat = np.asarray(est.predict(np.asarray(test["U"])))
    dt = time.perf_counter() - t0
    a, mx = pose_errors(P_hat, np.asarray(test["poses"]), pose_range["range"], pose_range["moving"])
    table = pd.DataFrame([{"method": method, "avg_pose_error": float(a.mean()),
                           "max_pose_error": float(mx.mean()), "predict_time_s": dt,
                           "n_test": int(len(a))}])
    return {"table": table, "per_case": pd.DataFrame({"avg_pose_error": a, "max_pose_error": mx}),
            "predicted": P_hat}


# -- inverse model ------------------------------------------------------------------------------
def _moving_inputs(poses: np.ndarray, moving: np.ndarray) -> np.ndarray:
    P = np.asarray(poses, dtype=float).reshape(len(poses), -1, 2)
    return P[:, np.asarray(moving, bool)].reshape(len(poses), -1)


def fit_inverse(*, train: dict, learner, pose_range: dict) -> dict:
    """Fit a clone of ``learner`` on the moving points' coordinates (n, 2·n_moving) → U (n, 7).

    The thesis's inverse model (§3.2.3) is a KrigingRegressor with input_scaling="minmax",
    theta_mode="shared", output_params="per_output", clip=(0, 1). Returns ``model``,
    ``build_time_s``, ``n_train``, ``moving`` (the mask used)."""
    moving = np.asarray(pose_range["moving"], bool)
    X = _moving_inputs(train["poses"], moving)
    est = clone(learner)
    t0 = time.perf_counter()
    est.fit(X, np.asarray(train["U"]))
    return {"model": est, "build_time_s": time.perf_counter() - t0, "n_train": int(len(X)),
            "moving": moving}


def predict_inverse(inverse_model: dict, poses: np.ndarray) -> np.ndarray:
    """Activations (n, 7) in [0, 1] for target poses (n, 326) with a fit_inverse output."""
    X = _moving_inputs(poses, inverse_model["moving"])
    return np.clip(np.asarray(inverse_model["model"].predict(X)).reshape(len(X), -1), 0.0, 1.0)


def evaluate_inverse(*, inverse_model: dict, plant, targets: dict, pose_range: dict,
                     method: str = "regression only", progress=null_progress) -> dict:
    """Inverse prediction on targets (``U`` (n,7), ``poses`` (n,326)): predict û, clamp to [0,1],
    re-simulate, compare poses (and activations).

    Returns ``table`` (one row: method, activation_error, avg_pose_error, max_pose_error,
    predict_time_s, n_test — means over targets), ``per_case`` (per target, with u_hat_* columns)
    and ``u_hat`` (n, 7).
    """
    import pandas as pd

    t0 = time.perf_counter()
    u_hat = predict_inverse(inverse_model, targets["poses"])
    dt = time.perf_counter() - t0
    P_hat, _ = _poses(plant, u_hat, progress, "inverse poses")
    a, mx = pose_errors(P_hat, np.asarray(targets["poses"]), pose_range["range"], pose_range["moving"])
    ae = activation_error(u_hat, np.asarray(targets["U"]))
    per = pd.DataFrame({"activation_error": ae, "avg_pose_error": a, "max_pose_error": mx})
    if "labels" in targets:
        per.insert(0, "case", list(targets["labels"]))
    for j, name in enumerate(plant.muscles):
        per[f"u_hat_{name}"] = u_hat[:, j]
    table = pd.DataFrame([{"method": method, "activation_error": float(ae.mean()),
                           "avg_pose_error": float(a.mean()), "max_pose_error": float(mx.mean()),
                           "predict_time_s": dt, "n_test": int(len(a))}])
    return {"table": table, "per_case": per, "u_hat": u_hat}


# -- local search -------------------------------------------------------------------------------
def local_search(*, plant, targets: dict, pose_range: dict, rng: np.random.Generator,
                 starts: Literal["random", "kriging"] = "random", inverse_model: dict | None = None,
                 controller=None, exact_tol: float = 1e-2, max_cases: int | None = None,
                 progress=null_progress) -> dict:
    """Algorithm 1 on each target pose (table 3.2 rows 2 and 3).

    Parameters
    ----------
    targets : dict with ``U`` (n, 7), ``poses`` (n, 326), optional ``labels``.
    starts : "random" (uniform u0 from ``rng``) or "kriging" (u0 = clamped inverse prediction).
    inverse_model : fit_inverse output, required for starts="kriging".
    controller : a stages.face_search.KohlStoneLocalSearch (None → thesis defaults).
    exact_tol : a case "converged exactly" when max_j |û_j − u_j| < exact_tol.
    max_cases : evaluate only the first max_cases targets (quick runs).

    Returns ``table`` (one row per case: case, start, activation_error, avg_pose_error,
    max_pose_error, value, iterations, evaluations, wall_s, exact, stopped_by, u0_*, u_hat_*),
    ``summary`` (one row of means: method, activation_error, avg_pose_error, max_pose_error,
    iterations, evaluations, wall_s, n_exact, n_cases) and ``histories`` (dict of per-case lists:
    value, activation_error per iteration — thesis Fig. 3.6).
    """
    import pandas as pd

    from motorlab.stages.face_search import KohlStoneLocalSearch

    ctrl = controller if controller is not None else KohlStoneLocalSearch()
    U_true = np.asarray(targets["U"], dtype=float)
    P_true = np.asarray(targets["poses"], dtype=float)
    n = len(U_true) if max_cases is None else min(int(max_cases), len(U_true))
    labels = list(targets.get("labels", [str(i) for i in range(len(U_true))]))
    r, moving = pose_range["range"], pose_range["moving"]
    U0 = _start_policies(starts, inverse_model, P_true[:n], U_true.shape[1], rng)
    rows, hv, ha = [], [], []
    with progress(total=n, desc=f"local search ({starts})") as bar:
        for i in range(n):
            target = P_true[i]

            def error_fn(pose, target=target):
                a, m = pose_errors(pose, target, r, moving)
                return float(a), float(m)

            res = ctrl.run(U0[i], pose_fn=plant.pose, error_fn=error_fn, rng=rng,
                           pose_batch_fn=plant.pose_batch)
            rows.append(_search_row(plant.muscles, labels[i], starts, U0[i], res, U_true[i],
                                    error_fn(plant.pose(res.u)), exact_tol))
            hv.append(res.value_history.tolist())
            ha.append(activation_error(res.u_history, U_true[i][None]).tolist())
            bar.update(1)
    table = pd.DataFrame(rows)
    summary = pd.DataFrame([_means_row(table, f"local search ({starts} starts)", n)])
    return {"table": table, "summary": summary,
            "histories": {"value": hv, "activation_error": ha, "case": labels[:n]}}


def _search_row(muscles, label: str, starts: str, u0: np.ndarray, res, u_true: np.ndarray,
                errors: tuple[float, float], exact_tol: float) -> dict:
    """One case's row of :func:`local_search`'s table, from the search result ``res`` and the
    (avg, max) pose ``errors`` of its policy."""
    a, m = errors
    row = {"case": label, "start": starts, "activation_error": float(activation_error(res.u, u_true)),
           "avg_pose_error": a, "max_pose_error": m, "value": res.value,
           "iterations": res.iterations, "evaluations": res.evaluations,
           "wall_s": res.wall_s,
           "exact": bool(np.max(np.abs(res.u - u_true)) < exact_tol),
           "stopped_by": res.stopped_by}
    row.update({f"u0_{name}": float(u0[j]) for j, name in enumerate(muscles)})
    row.update({f"u_hat_{name}": float(res.u[j]) for j, name in enumerate(muscles)})
    return row


def _start_policies(starts: str, inverse_model: dict | None, poses: np.ndarray, d: int,
                    rng: np.random.Generator) -> np.ndarray:
    """u0 (n, d) per target: uniform from ``rng``, or the clamped kriging inverse's prediction."""
    if starts == "kriging":
        if inverse_model is None:
            raise ValueError("starts='kriging' needs inverse_model (a fit_inverse output)")
        return predict_inverse(inverse_model, poses)
    if starts == "random":
        return rng.uniform(0.0, 1.0, size=(len(poses), d))
    raise ValueError(f"starts must be 'random' or 'kriging', got {starts!r}")


def _means_row(table, method: str, n: int) -> dict:
    """One summary row: the per-case means of a local search's table."""
    return {"method": method,
            "activation_error": float(table["activation_error"].mean()),
            "avg_pose_error": float(table["avg_pose_error"].mean()),
            "max_pose_error": float(table["max_pose_error"].mean()),
            "iterations": float(table["iterations"].mean()),
            "evaluations": float(table["evaluations"].mean()),
            "wall_s": float(table["wall_s"].mean()),
            "n_exact": int(table["exact"].sum()), "n_cases": int(n)}


# -- local search, one case per chunk -------------------------------------------------
#: stopped_by codes of local_search_cases (arrays only cross the shard boundary)
STOP_CODES = ("max_fails", "max_iter")
#: start codes of the ``start`` column of ``all_search_cases`` (one sharded stage for both starts)
START_CODES = ("random", "kriging")


def search_cases(*, targets: dict, rng: np.random.Generator,
                 starts: Literal["random", "kriging"] = "random", inverse_model: dict | None = None,
                 max_cases: int | None = None) -> np.ndarray:
    """The local-search cases of table 3.2 as one array (n, 2 + n_muscles): per row the target
    index, the case's own seed (drawn from ``rng``) and its start u0 (uniform from ``rng`` for
    ``starts="random"``, the clamped inverse-kriging prediction for ``"kriging"``).

    Each row is a self-contained task, so ``local_search_cases`` can run the rows in any
    grouping (one chunk per case, sharded over the executor) with identical results."""
    P = np.asarray(targets["poses"], dtype=float)
    U = np.asarray(targets["U"], dtype=float)
    n = len(U) if max_cases is None else min(int(max_cases), len(U))
    if starts == "kriging":
        if inverse_model is None:
            raise ValueError("starts='kriging' needs inverse_model (a fit_inverse output)")
        U0 = predict_inverse(inverse_model, P[:n])
    elif starts == "random":
        U0 = rng.uniform(0.0, 1.0, size=(n, U.shape[1]))
    else:
        raise ValueError(f"starts must be 'random' or 'kriging', got {starts!r}")
    seeds = rng.integers(0, 2 ** 31 - 1, size=n).astype(float)
    return np.column_stack([np.arange(n, dtype=float), seeds, U0])


def all_search_cases(*, random: np.ndarray, kriging: np.ndarray) -> np.ndarray:
    """Both starts' ``search_cases`` arrays as one (n_r + n_k, 3 + n_muscles) array for one
    sharded ``local_search_cases`` stage: per row the start code (``START_CODES``: 0 random,
    1 kriging), then the row of its ``search_cases`` array. Rows alternate between the two starts
    (kriging, random, kriging, …), so a pool of workers gets a mix of long and short searches.

    One stage for both starts costs one worker pool (its start-up: interpreter, imports, the
    plant's anchor lattice per worker) where two stages cost two; every row is still its own
    cached chunk with its own seed, so the results are those of the two separate stages."""
    R = np.atleast_2d(np.asarray(random, dtype=float))
    K = np.atleast_2d(np.asarray(kriging, dtype=float))
    if R.size and K.size and R.shape[1] != K.shape[1]:
        raise ValueError(f"random and kriging cases differ in width: {R.shape} vs {K.shape}")
    rows = []
    for i in range(max(len(R), len(K))):
        for code, A in ((1, K), (0, R)):
            if i < len(A):
                rows.append(np.concatenate([[float(code)], A[i]]))
    width = (R if R.size else K).shape[1] + 1
    return np.array(rows, dtype=float).reshape(-1, width)


def local_search_cases(*, plant, cases: np.ndarray, targets: dict, pose_range: dict,
                       controller=None, exact_tol: float = 1e-2, progress=null_progress) -> dict:
    """Algorithm 1 on each row of ``cases`` (a ``search_cases`` array, or an
    ``all_search_cases`` array whose first column is the start code); a shardable stage.

    Each case resets the plant and seeds its own generator from its row, so a case's result does
    not depend on which other cases ran before it in the same process. Plants with
    ``pose_batch_near`` (the coupled face) evaluate the perturbations and the candidate
    warm-started from the current policy (``KohlStoneLocalSearch.run(pose_near_fn=…)``).

    Returns arrays, one row per case: ``index``, ``start`` (the start code, −1 for a
    ``search_cases`` array without one), ``u0`` (n, d), ``u`` (n, d), ``value``,
    ``avg_pose_error``, ``max_pose_error``, ``activation_error``, ``iterations``,
    ``evaluations``, ``wall_s``, ``exact``, ``stopped_by`` (index into STOP_CODES) and the
    per-iteration histories ``value_history`` (n, max_iter + 1) and ``u_history``
    (n, max_iter + 1, d), NaN-padded after a case's last iteration.
    """
    from motorlab.stages.face_search import KohlStoneLocalSearch

    ctrl = controller if controller is not None else KohlStoneLocalSearch()
    U_true = np.asarray(targets["U"], dtype=float)
    P_true = np.asarray(targets["poses"], dtype=float)
    d = U_true.shape[1]
    start, cases = _split_cases(cases, d)
    labels = list(targets.get("labels", [str(k) for k in range(len(U_true))]))
    n, H = len(cases), int(ctrl.max_iter) + 1
    out = {"index": cases[:, 0].astype(np.int64), "start": start, "u0": cases[:, 2:].copy(), "u": np.empty((n, d)),
           "value": np.empty(n), "avg_pose_error": np.empty(n), "max_pose_error": np.empty(n),
           "activation_error": np.empty(n), "iterations": np.empty(n, np.int64),
           "evaluations": np.empty(n, np.int64), "wall_s": np.empty(n), "exact": np.empty(n, bool),
           "stopped_by": np.empty(n, np.int64), "value_history": np.full((n, H), np.nan),
           "u_history": np.full((n, H, d), np.nan)}
    t_start = time.perf_counter()
    with progress(total=n, desc="local search cases") as bar:
        for c, row in enumerate(cases):
            i = int(row[0])
            res, a, m = _search_case(ctrl, plant, row, P_true[i], pose_range, labels[i])
            out["u"][c] = res.u
            out["value"][c] = res.value
            out["avg_pose_error"][c], out["max_pose_error"][c] = a, m
            out["activation_error"][c] = float(activation_error(res.u, U_true[i]))
            out["iterations"][c], out["evaluations"][c] = res.iterations, res.evaluations
            out["wall_s"][c] = res.wall_s
            out["exact"][c] = bool(np.max(np.abs(res.u - U_true[i])) < exact_tol)
            out["stopped_by"][c] = STOP_CODES.index(res.stopped_by)
            k = len(res.value_history)
            out["value_history"][c, :k] = res.value_history
            out["u_history"][c, :k] = res.u_history
            done = c + 1
            _log.info("local search case %d (%s): %d iterations, avg pose error %.3g, %.1f s; "
                      "%d/%d cases, ETA %.0f s", i, labels[i], res.iterations, a, res.wall_s, done, n,
                      (time.perf_counter() - t_start) / done * (n - done))
            bar.update(1)
    return out


def _split_cases(cases: np.ndarray, d: int) -> tuple[np.ndarray, np.ndarray]:
    """(start codes, rows ``index, seed, u0``) of a ``search_cases`` array (start −1) or an
    ``all_search_cases`` one (start code first)."""
    cases = np.atleast_2d(np.asarray(cases, dtype=float))
    if cases.shape[1] == 3 + d:
        return cases[:, 0].astype(np.int64), cases[:, 1:]
    if cases.shape[1] == 2 + d:
        return np.full(len(cases), -1, np.int64), cases
    raise ValueError(f"cases must have shape (n, {2 + d}) (index, seed, u0) or (n, {3 + d}) "
                     f"(start, index, seed, u0), got {cases.shape}")


def _search_case(ctrl, plant, row: np.ndarray, target: np.ndarray, pose_range: dict, label: str):
    """One case of :func:`local_search_cases`: (the search's result, avg and max pose error)."""
    r, moving = pose_range["range"], pose_range["moving"]
    i = int(row[0])
    near = getattr(plant, "pose_batch_near", None)

    def error_fn(pose):
        a, m = pose_errors(pose, target, r, moving)
        return float(a), float(m)

    plant.reset()
    rng = np.random.default_rng(int(row[1]))
    t_case, last = time.perf_counter(), [time.perf_counter()]

    def tick(k, v):
        now = time.perf_counter()
        if now - last[0] >= 10.0:        # a line every 10 s: iteration, value, ETA
            last[0] = now
            left = (now - t_case) / k * (ctrl.max_iter - k)
            _log.info("local search case %d (%s): iteration %d/%d, V = %.3g, ETA ≤ %.0f s",
                      i, label, k, ctrl.max_iter, v, left)

    res = ctrl.run(row[2:], pose_fn=plant.pose, error_fn=error_fn, rng=rng,
                   pose_batch_fn=plant.pose_batch,
                   pose_near_fn=(lambda W, U: near(W, U)) if near is not None else None,
                   progress=tick)
    # the reported errors: of the pose the search itself got for its final policy (with a
    # warm-started plant that pose carries the solver's tolerance, as the thesis's
    # simulator did; re-solving u from the lattice would hit a lattice-point target bit
    # for bit and report exactly 0)
    a, m = res.extra["errors"] if near is not None else error_fn(plant.pose(res.u))
    return res, a, m


def local_search_summary(*, runs: dict, targets: dict, plant, starts: str = "random") -> dict:
    """The ``local_search`` output (``table``, ``summary``, ``histories``) from the merged
    ``local_search_cases`` arrays (rows in case order). Runs of an ``all_search_cases`` array
    (a ``start`` code per row) are narrowed to the rows of ``starts``."""
    import pandas as pd

    labels = list(targets.get("labels", [str(i) for i in range(len(targets["U"]))]))
    U_true = np.asarray(targets["U"], dtype=float)
    code = np.asarray(runs.get("start", np.full(len(runs["index"]), -1)))
    rows_of = np.flatnonzero(code == START_CODES.index(starts)) if (code >= 0).any() \
        else np.arange(len(code))
    order = rows_of[np.argsort(np.asarray(runs["index"])[rows_of], kind="stable")]
    rows, hv, ha, names = [], [], [], []
    for c in order:
        i = int(runs["index"][c])
        row = {"case": labels[i], "start": starts,
               "activation_error": float(runs["activation_error"][c]),
               "avg_pose_error": float(runs["avg_pose_error"][c]),
               "max_pose_error": float(runs["max_pose_error"][c]), "value": float(runs["value"][c]),
               "iterations": int(runs["iterations"][c]), "evaluations": int(runs["evaluations"][c]),
               "wall_s": float(runs["wall_s"][c]), "exact": bool(runs["exact"][c]),
               "stopped_by": STOP_CODES[int(runs["stopped_by"][c])]}
        for j, name in enumerate(plant.muscles):
            row[f"u0_{name}"] = float(runs["u0"][c, j])
        for j, name in enumerate(plant.muscles):
            row[f"u_hat_{name}"] = float(runs["u"][c, j])
        rows.append(row)
        k = int(runs["iterations"][c]) + 1
        hv.append(np.asarray(runs["value_history"][c, :k]).tolist())
        ha.append(activation_error(np.asarray(runs["u_history"][c, :k]), U_true[i][None]).tolist())
        names.append(labels[i])
    table = pd.DataFrame(rows)
    summary = pd.DataFrame([_means_row(table, f"local search ({starts} starts)", len(table))])
    return {"table": table, "summary": summary,
            "histories": {"value": hv, "activation_error": ha, "case": names}}


# -- figures ------------------------------------------------------------------------------------
_COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2")


def _draw_mesh(ax, plant, pos: np.ndarray, *, colour="k", lw=0.5, regions=False, alpha=0.55):
    from matplotlib.collections import PolyCollection
    from matplotlib.patches import Patch

    mesh = plant.mesh
    tri = pos.reshape(-1, 2)[mesh.tris]
    if regions and hasattr(plant, "fibre_layers"):      # overlapping sheets: one layer each
        ax.add_collection(PolyCollection(tri, facecolors="white", edgecolors="0.3", linewidths=lw))
        for layer in plant.fibre_layers:
            sel = np.flatnonzero(layer >= 0)
            ax.add_collection(PolyCollection(tri[sel], facecolors=[_COLOURS[k] for k in layer[sel]],
                                             edgecolors="none", alpha=alpha * 0.75))
        ax.legend(handles=[Patch(color=_COLOURS[k], label=name, alpha=alpha)
                           for k, name in enumerate(plant.muscles)],
                  loc="upper center", bbox_to_anchor=(0.5, -0.05), ncol=4, fontsize=7, frameon=False)
    elif regions:
        fc = [(_COLOURS[k] if k >= 0 else "white") for k in mesh.tri_muscle]
        ax.add_collection(PolyCollection(tri, facecolors=fc, edgecolors="0.3", linewidths=lw,
                                         alpha=alpha))
        ax.legend(handles=[Patch(color=_COLOURS[k], label=name, alpha=alpha)
                           for k, name in enumerate(plant.muscles)],
                  loc="upper center", bbox_to_anchor=(0.5, -0.05), ncol=4, fontsize=7, frameon=False)
    else:
        ax.add_collection(PolyCollection(tri, facecolors="none", edgecolors=colour, linewidths=lw))
    ax.set_aspect("equal")
    ax.set_xlim(-0.53, 0.53)
    ax.set_ylim(-0.29, 0.39)
    ax.set_xticks([])
    ax.set_yticks([])


def figures(*, plant, pose_range: dict | None = None) -> dict:
    """Fig. 3.1 (mesh with muscle sheets, fixed nodes) and, with a pose range, Fig. 3.3 (moving
    points sized by range). Returns PNG bytes ``fig_face_mesh`` and ``fig_moving_points``."""
    import matplotlib.pyplot as plt

    out = {}
    rest = plant.rest_pose.ravel()
    nodes = plant.mesh.nodes
    fig, ax = plt.subplots(figsize=(7, 4.6))
    _draw_mesh(ax, plant, rest, regions=True)
    ax.plot(*nodes[plant.mesh.fixed].T, "ks", ms=2.5, label="fixed")
    ax.set_title(f"face mesh: {len(nodes)} nodes, {len(plant.mesh.tris)} triangles (■ fixed)")
    out["fig_face_mesh"] = fig_to_png(fig)
    if pose_range is not None:
        r, mv = np.asarray(pose_range["range"]), np.asarray(pose_range["moving"], bool)
        fig, ax = plt.subplots(figsize=(7, 4.6))
        _draw_mesh(ax, plant, rest, regions=True, alpha=0.3)
        ax.scatter(*nodes[mv].T, s=300 * r[mv] / max(r.max(), 1e-12), facecolors="none",
                   edgecolors="k", linewidths=0.8)
        ax.set_title(f"{int(mv.sum())} moving points (r > {pose_range.get('threshold', 0.05)}), "
                     "circle size ∝ range")
        out["fig_moving_points"] = fig_to_png(fig)
    return out


def pose_overlay_figure(*, plant, target: np.ndarray, predicted: np.ndarray, title: str = "") -> dict:
    """Target (black) vs predicted (red) pose overlay (Figs. 3.4, 3.5). Returns ``fig_pose_overlay``."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.6))
    _draw_mesh(ax, plant, np.asarray(target, float), colour="k", lw=0.8)
    _draw_mesh(ax, plant, np.asarray(predicted, float), colour="r", lw=0.6)
    ax.set_title(title or "target (black) vs predicted (red)")
    return {"fig_pose_overlay": fig_to_png(fig)}


def forward_example_figure(*, plant, test: dict, evaluation: dict, index: int | None = None,
                           method: str = "") -> dict:
    """Fig. 3.4: one test pose (default: the median-error case) vs its forward prediction."""
    per = evaluation["per_case"]
    i = int(np.argsort(per["avg_pose_error"].to_numpy())[len(per) // 2]) if index is None else index
    a, m = per["avg_pose_error"].iloc[i], per["max_pose_error"].iloc[i]
    return pose_overlay_figure(plant=plant, target=np.asarray(test["poses"])[i],
                               predicted=np.asarray(evaluation["predicted"])[i],
                               title=f"{method} forward prediction: avg {a:.4f}, max {m:.4f}")


def local_search_history_figure(*, search: dict, case: int = 0) -> dict:
    """Fig. 3.6: activation error and −V per iteration for one case. Returns ``fig_local_search``."""
    import matplotlib.pyplot as plt

    h = search["histories"]
    fig, axs = plt.subplots(1, 2, figsize=(9, 3.2))
    axs[0].plot(h["activation_error"][case])
    axs[0].set_xlabel("iteration")
    axs[0].set_ylabel("relative activation error")
    axs[1].plot(-np.asarray(h["value"][case]))
    axs[1].set_xlabel("iteration")
    axs[1].set_ylabel("½(avg + max) pose error")
    axs[1].set_yscale("log")
    fig.suptitle(f"local search: {h['case'][case]}")
    return {"fig_local_search": fig_to_png(fig)}
