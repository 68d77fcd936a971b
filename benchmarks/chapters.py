"""Chapter benchmarks (thesis scale where stated); each a ratio against a reference in the same run.

Loaded by benchmarks/run.py. Slow ones are marked and only run when named.
"""
from __future__ import annotations

import time
from typing import Any, Callable

import numpy as np

BENCHES: dict[str, Callable[[], dict[str, Any]]] = {}


def bench(slow: bool = False):
    def deco(fn):
        fn.slow = slow
        BENCHES[fn.__name__] = fn
        return fn
    return deco


def _python_loop_settle(plant, U: np.ndarray) -> np.ndarray:
    """Reference: a plain single-thread Python loop of mj_step with the plant's own criterion."""
    import mujoco

    m, d = plant.mj_model, mujoco.MjData(plant.mj_model)
    dt = m.opt.timestep
    hold = max(1, int(round(plant.hold_time / dt)))
    kmin = int(round(plant.min_time / dt))
    kmax = int(round(plant.max_time / dt))
    sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, plant.site)
    act_ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, a) for a in plant.muscles]
    key = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, plant.keyframe) if plant.keyframe else -1
    vel = np.zeros(6)
    out = np.zeros((len(U), 3))
    for i, u in enumerate(U):
        if key >= 0:
            mujoco.mj_resetDataKeyframe(m, d, key)
        else:
            mujoco.mj_resetData(m, d)
        d.ctrl[act_ids] = u
        run = 0
        for k in range(1, kmax + 1):
            mujoco.mj_step(m, d)
            mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_SITE, sid, vel, 0)
            quiet = np.linalg.norm(vel[3:]) < plant.speed_tol and \
                (m.na == 0 or np.all(np.abs(d.act - d.ctrl[m.actuator_actadr >= 0][: m.na]) < plant.act_tol))
            run = run + 1 if quiet else 0
            if run >= hold and k >= kmin:
                break
        out[i] = d.site_xpos[sid]
    return out


@bench()
def simulate_batched() -> dict[str, Any]:
    """Finger equilibria: batched settle_batch (2 threads) vs a plain single-thread Python loop."""
    from plants.finger import Finger

    U = np.random.default_rng(0).random((600, 6))
    plant = Finger(n_threads=2)
    t0 = time.perf_counter()
    _python_loop_settle(plant, U)
    loop = time.perf_counter() - t0
    t0 = time.perf_counter()
    plant.settle_batch(U)
    batched = time.perf_counter() - t0
    one = Finger(n_threads=1)
    t0 = time.perf_counter()
    one.settle_batch(U)
    single = time.perf_counter() - t0
    r = loop / batched
    return {"samples": len(U), "python_loop_s": loop, "batched_2threads_s": batched,
            "batched_1thread_s": single, "speedup": r, "thread_scaling": single / batched,
            "projected_39000_s": batched / len(U) * 39000, "target": "speedup >= 1.8",
            "ok": r >= 1.8}


@bench(slow=True)
def simulate_thesis_scale() -> dict[str, Any]:
    """The 39,000-sample grid simulate stage at thesis scale (batched), with a 1,000-sample loop reference."""
    from plants.finger import Finger
    from stages.design import sample

    U = sample(kind="grid", n=39000, dim=6, rng=np.random.default_rng(0), levels=None, subset="even")
    plant = Finger(n_threads=2)
    t0 = time.perf_counter()
    eq = plant.settle_batch(U)
    full = time.perf_counter() - t0
    t0 = time.perf_counter()
    _python_loop_settle(plant, U[::39])
    loop = (time.perf_counter() - t0) * 39
    return {"samples": len(U), "converged": int(eq.converged.sum()), "batched_s": full,
            "python_loop_projected_s": loop, "speedup": loop / full,
            "target": "speedup >= 1.8 and batched <= 150 s", "ok": loop / full >= 1.8 and full <= 150}


@bench()
def knn_query() -> dict[str, Any]:
    """1-NN query latency (500 targets over 39,000 × 3-D, 6 outputs) vs the thesis's 5.8 ms."""
    from sklearn.neighbors import KNeighborsRegressor

    from learners.lsh import LSHKNeighborsRegressor

    rng = np.random.default_rng(0)
    X, y, T = rng.random((39000, 3)) * 0.08, rng.random((39000, 6)), rng.random((500, 3)) * 0.08
    res = {}
    for name, est in [("kdtree", KNeighborsRegressor(n_neighbors=1, weights="distance", algorithm="kd_tree")),
                      ("lsh", LSHKNeighborsRegressor(n_neighbors=1, n_projections=20, n_tables=30,
                                                     segment_width=0.01, random_state=0))]:
        est.fit(X, y)
        best = min(_timed(lambda: est.predict(T)) for _ in range(5))
        res[f"{name}_per_query_s"] = best / len(T)
    thesis = 0.0058
    ratio = thesis / res["kdtree_per_query_s"]
    return {**res, "thesis_per_query_s": thesis, "speedup_vs_thesis": ratio,
            "lsh_speedup_vs_thesis": thesis / res["lsh_per_query_s"],
            "target": "<= 25 us per query, >= 200x", "ok": res["kdtree_per_query_s"] <= 25e-6 and ratio >= 200}


def _timed(f) -> float:
    t0 = time.perf_counter()
    f()
    return time.perf_counter() - t0


@bench()
def rf_build() -> dict[str, Any]:
    """Random forest, 100 trees, min leaf 5, 39,000 × 3 -> 6, 2 jobs, vs the thesis's 36.87 s."""
    from sklearn.ensemble import RandomForestRegressor

    rng = np.random.default_rng(0)
    X, y = rng.random((39000, 3)), rng.random((39000, 6))
    t = _timed(lambda: RandomForestRegressor(n_estimators=100, min_samples_leaf=5, n_jobs=2, random_state=0).fit(X, y))
    return {"build_s": t, "thesis_build_s": 36.87, "speedup_vs_thesis": 36.87 / t, "ok": True}
