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
    from motorlab.plants.finger import Finger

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
    from motorlab.plants.finger import Finger
    from motorlab.stages.design import sample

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

    from motorlab.learners.lsh import LSHKNeighborsRegressor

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


#: table sizes of the tracking benchmark: "bench" (quick) and "thesis" (the thesis's 154 AVM
#: locations and 500 + 100 gains-table activations, ≈2,700 gains entries)
_TRACKING_SCALES = {"bench": dict(n_locations=30, n_lhs=40, n_extra=10),
                    "thesis": dict(n_locations=154, n_lhs=500, n_extra=100)}


def _finger_tracking_setup(seed: int = 0, scale: str = "bench", muscle_model: str = "mujoco"):
    """Finger + the tables of the tracking benchmark: AVMs at 30 locations and a 40 + 10 gains
    table (≈230 entries) for ``scale="bench"``, or the thesis's sizes for ``"thesis"`` (154
    locations, 500 + 100 → ≈2,700 entries); equilibria of 2,000 uniform activations (dict u,
    q, converged) — the passive term's 1-NN is cached per target (``prepare``), so the
    equilibrium table's size does not enter the per-step cost."""
    from motorlab.plants.finger import Finger
    from motorlab.stages.identify import avm_table, gains_table

    sizes = _TRACKING_SCALES[scale]
    plant = Finger(muscle_model=muscle_model)
    rng = np.random.default_rng(seed)
    avm = avm_table(plant=plant, n_locations=sizes["n_locations"], rng=rng)
    gains = gains_table(plant=plant, avm=avm, n_lhs=sizes["n_lhs"], n_extra=sizes["n_extra"],
                        rng=rng)
    U = rng.uniform(0.0, 1.0, size=(2000, len(plant.muscles)))
    E = plant.settle_batch(U)
    return plant, avm, gains, {"u": U, "q": E.q, "converged": E.converged}


def _mj_step_ceiling(plant, n: int, dt: float) -> float:
    """Seconds per control step of the raw MuJoCo steps alone (dt / timestep × mj_step, constant
    ctrl 0.3 from the reset state, n control steps); the plant is reset afterwards."""
    import mujoco

    n_sub = max(1, int(round(dt / plant.timestep)))
    m, d = plant.mj_model, plant.mj_data
    plant.reset()
    d.ctrl[:] = 0.3
    t1 = time.perf_counter()
    for _ in range(n):
        for _ in range(n_sub):
            mujoco.mj_step(m, d)
    out = (time.perf_counter() - t1) / n
    plant.reset()
    return out


@bench()
def tracking_rtf() -> dict[str, Any]:
    """Closed-loop real-time factor of the passive controller on the finger (3-D circle, q1q3;
    Δt = 3 ms) with the benchmark's tables and with thesis-size ones (≈2,700 gains entries),
    best of 10 runs each, vs the ceiling of the MuJoCo steps alone (3 × mj_step), all measured
    interleaved in this process."""

    from motorlab.pipeline.config.presets import controller as controller_preset  # issue 12: presets are the YAML files
    from motorlab.stages.tracking import track
    from motorlab.tasks import CircleTask

    setups, setup_s = {}, {}
    for scale in _TRACKING_SCALES:
        t0 = time.perf_counter()
        setups[scale] = _finger_tracking_setup(scale=scale)
        setup_s[scale] = time.perf_counter() - t0
    task = CircleTask(plane="q1q3")
    dt = task.dt
    runs: dict[str, list] = {scale: [] for scale in setups}
    outs = {}
    mj = float("inf")
    for _ in range(10):  # shared machines are noisy: interleave, keep the best of each
        for scale, (plant, avm, gains, eq) in setups.items():
            out = track(plant=plant, controller=controller_preset("passive"),
                        task=task, avm=avm, gains=gains, equilibria=eq, mcap=False,
                        figures=False, rng=np.random.default_rng(0))
            n, t = len(out["t"]), out["timing"]
            runs[scale].append((t["controller_s"] / n, t["plant_s"] / n, t["real_time_factor"]))
            outs[scale] = out
        # ceiling: the same number of raw mj_step calls per control step, nothing else
        mj = min(mj, _mj_step_ceiling(setups["bench"][0], n, dt))
    res: dict[str, Any] = {"control_steps": n, "mujoco_alone_us_per_step": mj * 1e6,
                           "mujoco_ceiling_rtf": dt / mj}
    for scale in setups:
        ctrl, plant_step, loop_rtf = min(runs[scale], key=lambda r: r[0] + r[1])
        total = ctrl + plant_step
        pre = "" if scale == "bench" else f"{scale}_"
        res.update({
            f"{pre}setup_s": setup_s[scale],
            f"{pre}avm_locations": int(len(setups[scale][1]["q"])),
            f"{pre}gains_entries": int(len(setups[scale][2]["q"])),
            f"{pre}controller_us_per_step": ctrl * 1e6,
            f"{pre}plant_step_us_per_step": plant_step * 1e6,
            f"{pre}plant_step_over_mujoco_us": (plant_step - mj) * 1e6,
            f"{pre}total_us_per_step": total * 1e6,
            f"{pre}real_time_factor": dt / total,
            f"{pre}loop_real_time_factor": loop_rtf,
            f"{pre}fraction_of_ceiling": mj / total,
            f"{pre}avg_error_cm": outs[scale]["metrics"]["avg_error_cm"]})
    rtf, rtf_thesis = res["real_time_factor"], res["thesis_real_time_factor"]
    return {**res, "target": "real_time_factor >= 25 (controller + plant.step <= 120 us per 3 ms "
            "step), benchmark tables; thesis-size tables reported (thesis_ok: >= 25 there too)",
            "thesis_ok": rtf_thesis >= 25, "ok": rtf >= 25}


@bench()
def tracking_rtf_muscles() -> dict[str, Any]:
    """Closed-loop real-time factor of the passive controller (3-D circle, q1q3, Δt = 3 ms, the
    benchmark's tables) on both finger muscle models — ``mujoco`` and ``thesis`` (issue 19) —
    in one run, interleaved, best of 10 each; each one's ratio to the ceiling of its raw MuJoCo
    steps (3 × mj_step, measured beside it) with the compiled control step (``fraction_of_ceiling``,
    issue 28's goal ≥ 0.5) and with the Python ``compute`` at every step (``MOTORLAB_COMPILED=0``:
    the same values, ``python_fraction_of_ceiling``), and the thesis/mujoco ratio of the
    per-step cost. ``benchmarks/run.py --reference-rev REV`` runs it from another commit too."""
    import os

    import mujoco

    from motorlab.controllers.rollout import initial_state
    from motorlab.pipeline.config.presets import controller as controller_preset  # issue 12: presets are the YAML files
    from motorlab.stages.tracking import track
    from motorlab.tasks import CircleTask

    models = ("mujoco", "thesis")
    paths = ("compiled", "python")
    setups = {mm: _finger_tracking_setup(scale="bench", muscle_model=mm) for mm in models}
    task = CircleTask(plane="q1q3")
    dt = task.dt
    best = {(mm, p): (float("inf"), 0.0, 0.0) for mm in models for p in paths}
    ceiling = {mm: float("inf") for mm in models}
    err: dict[tuple[str, str], float] = {}
    compiled_steps: dict[str, int] = {}
    acts: dict[str, np.ndarray] = {}
    replay = {mm: float("inf") for mm in models}
    trajs = {mm: task.trajectory(setups[mm][3]) for mm in models}
    load_before = os.getloadavg()
    before = os.environ.get("MOTORLAB_COMPILED")
    try:
        for _ in range(10):  # shared machines are noisy: interleave, keep the best of each
            for mm, (plant, avm, gains, eq) in setups.items():
                for p in paths:
                    os.environ["MOTORLAB_COMPILED"] = "1" if p == "compiled" else "0"
                    out = track(plant=plant, controller=controller_preset("passive"),
                                task=task, avm=avm, gains=gains, equilibria=eq, mcap=False,
                                figures=False, rng=np.random.default_rng(0))
                    n, t = len(out["t"]), out["timing"]
                    ctrl, ps = t["controller_s"] / n, t["plant_s"] / n
                    if ctrl + ps < best[mm, p][0]:
                        best[mm, p] = (ctrl + ps, ctrl, ps)
                    err[mm, p] = out["metrics"]["avg_error_cm"]
                    if p == "compiled":
                        compiled_steps[mm] = int(t.get("compiled_steps", 0))
                        acts[mm] = np.asarray(out["activation"])
                ceiling[mm] = min(ceiling[mm], _mj_step_ceiling(plant, n, dt))
                # the same states as the loop's: from the loop's start state, the recorded
                # activations applied with raw mj_step calls (what the loop's plant.step does,
                # without its checks and kinematics)
                initial_state(plant, trajs[mm], equilibria=eq)
                ids = plant._act_ids
                n_sub = max(1, int(round(dt / plant.timestep)))
                m, d = plant.mj_model, plant.mj_data
                ctrl = d.ctrl
                t1 = time.perf_counter()
                for u in acts[mm]:
                    ctrl[ids] = u
                    for _ in range(n_sub):
                        mujoco.mj_step(m, d)
                replay[mm] = min(replay[mm], (time.perf_counter() - t1) / len(acts[mm]))
                plant.reset()
    finally:
        if before is None:
            os.environ.pop("MOTORLAB_COMPILED", None)
        else:
            os.environ["MOTORLAB_COMPILED"] = before
    res: dict[str, Any] = {"control_steps": n,
                           "load_before": " / ".join(f"{x:.2f}" for x in load_before)}
    for mm in models:
        for p in paths:
            total, ctrl, ps = best[mm, p]
            pre = f"{mm}_" if p == "compiled" else f"{mm}_python_"
            res.update({f"{pre}controller_us_per_step": ctrl * 1e6,
                        f"{pre}plant_step_us_per_step": ps * 1e6,
                        f"{pre}real_time_factor": dt / total,
                        f"{pre}fraction_of_ceiling": ceiling[mm] / total})
        res[f"{mm}_mujoco_us_per_step"] = ceiling[mm] * 1e6
        res[f"{mm}_mujoco_ceiling_rtf"] = dt / ceiling[mm]
        # the ceiling on the loop's own states (replayed activations): MuJoCo's cost along the
        # circle, where muscles and limits work harder than at the reset pose's constant 0.3
        res[f"{mm}_replay_mujoco_us_per_step"] = replay[mm] * 1e6
        res[f"{mm}_fraction_of_replay_ceiling"] = replay[mm] / best[mm, "compiled"][0]
        res[f"{mm}_compiled_steps"] = compiled_steps.get(mm, 0)
        res[f"{mm}_speedup_over_python"] = best[mm, "python"][0] / best[mm, "compiled"][0]
        res[f"{mm}_avg_error_cm"] = err[mm, "compiled"]
        res[f"{mm}_same_error_as_python"] = err[mm, "compiled"] == err[mm, "python"]
    res["thesis_over_mujoco_cost"] = best["thesis", "compiled"][0] / best["mujoco", "compiled"][0]
    res["load_after"] = " / ".join(f"{x:.2f}" for x in os.getloadavg())
    ok = all(res[f"{mm}_fraction_of_ceiling"] >= 0.5 for mm in models)
    return {**res, "target": "fraction_of_ceiling >= 0.5 on each muscle model (issue 28: the "
            "control loop at half of MuJoCo's ceiling; controller + plant.step <= 2 x mj_step)",
            "ok": ok}


def _qp_loop_problems(n: int = 600, seed: int = 0):
    # closed-loop-like sequence: slowly rotating command, R drifting (tests/controllers)
    rng = np.random.default_rng(seed)
    R0 = rng.normal(size=(3, 6)) * 0.2
    return [(R0 + 0.02 * np.sin(k / 40) * np.eye(3, 6),
             0.15 * np.array([np.cos(k / 30), np.sin(k / 30), 0.5 * np.sin(k / 17)]))
            for k in range(n)]


@bench()
def qp_vs_cvxpy() -> dict[str, Any]:
    """Eq. 5.4 per solve: the loop QP (BoxQP, and the solve_qp wrapper) vs the reference cvxpy
    formulation (Clarabel, compiled once), on a closed-loop-like sequence, for the unsmoothed
    (1, 0, 0) and the thesis's smoothed (.984, .014, .002) weights; with agreement."""
    from motorlab.controllers.qp import BoxQP, CvxpyQP, qp_objective, solve_qp

    probs = _qp_loop_problems()
    res: dict[str, Any] = {}
    ok = True
    for tag, (a, b, g) in (("unsmoothed", (1.0, 0.0, 0.0)), ("smoothed", (0.984, 0.014, 0.002))):
        qp = BoxQP(6, alpha=a, beta=b, gamma=g)

        def loop(solve):
            up, us = np.zeros(6), []
            t0 = time.perf_counter()
            for R, v in probs:
                up = solve(R, v, up)
                us.append(up)
            return (time.perf_counter() - t0) / len(probs), us

        fast, us = min((loop(qp.solve) for _ in range(5)), key=lambda r: r[0])
        wrap = min(loop(lambda R, v, up: solve_qp(R, v, alpha=a, beta=b, gamma=g, u_prev=up))[0]
                   for _ in range(3))
        ref = CvxpyQP(3, 6)
        k = 200
        t0 = time.perf_counter()
        uc = [ref.solve(R, v, alpha=a, beta=b, gamma=g, u_prev=up, polish=True)
              for (R, v), up in zip(probs[:k], [np.zeros(6)] + us[:k - 1])]
        slow = (time.perf_counter() - t0) / k
        # same problems (u_prev = the fast solver's previous answer): objectives agree
        gap = max(qp_objective(R, v, u1, a, b, g, up) - qp_objective(R, v, u2, a, b, g, up)
                  for (R, v), u1, u2, up in zip(probs[:k], us[:k], uc, [np.zeros(6)] + us[:k - 1]))
        res.update({f"{tag}_boxqp_us": fast * 1e6, f"{tag}_solve_qp_us": wrap * 1e6,
                    f"{tag}_cvxpy_us": slow * 1e6, f"{tag}_speedup": slow / fast,
                    f"{tag}_solve_qp_speedup": slow / wrap,
                    f"{tag}_objective_excess_vs_cvxpy": gap})
        ok = ok and slow / wrap >= 10 and gap <= 1e-8
    return {**res, "target": "solve_qp >= 10x faster than cvxpy per solve (both weightings), "
            "objective never above cvxpy's by > 1e-8", "ok": ok}


@bench()
def shard_scaling() -> dict[str, Any]:
    """Sharded simulate of finger equilibria: 2 local worker processes vs 1 (plant single-threaded),
    and the Ray executor's overhead per chunk when Ray is installed."""
    import importlib.util

    from motorlab.pipeline.engine.executors import LocalExecutor, RayExecutor, run_chunk

    U = np.random.default_rng(0).random((6000, 6))
    params = {"plant": {"_target_": "motorlab.plants.finger.Finger", "n_threads": 1}}
    jobs = [(i, ("motorlab.stages.simulate.equilibria", params, {}, "design", U[i * 500:(i + 1) * 500])) for i in range(12)]

    def timed(ex):
        t0 = time.perf_counter()
        out = {i: value for i, (value, _warnings) in ex.map(run_chunk, jobs)}
        return time.perf_counter() - t0, out

    t1, a = timed(LocalExecutor(workers=1))
    t2, b = timed(LocalExecutor(workers=2))
    same = all(np.array_equal(a[i]["q"], b[i]["q"]) for i in a)
    res = {"samples": len(U), "chunks": len(jobs), "one_worker_s": t1, "two_workers_s": t2,
           "speedup": t1 / t2, "bit_identical": same, "target": "speedup >= 1.7", "ok": t1 / t2 >= 1.7 and same}
    if importlib.util.find_spec("ray"):
        import os

        os.environ.setdefault("RAY_AUTH_MODE", "disabled")
        ex = RayExecutor(num_cpus=2)
        timed(ex)  # start-up and worker import
        tr, c = timed(ex)
        res.update(ray_s=tr, ray_overhead_per_chunk_s=(tr - t2) / len(jobs),
                   ray_bit_identical=all(np.array_equal(a[i]["q"], c[i]["q"]) for i in a))
    return res


@bench(slow=True)
def thesis_cold() -> dict[str, Any]:
    """`motorlab run experiment=thesis` (thesis scale) from a cold store, then the cached rerun;
    per-stage breakdown from the report's provenance. Target: <= 20 min cold, <= 10 s cached."""
    import json
    import os
    import subprocess
    import sys
    import tempfile
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        env = dict(os.environ, MOTORLAB_STORE=str(d / "store"), MOTORLAB_PROGRESS="0",
                   PYTHONPATH=str(root) + os.pathsep + os.environ.get("PYTHONPATH", ""))
        cmd = [sys.executable, "-m", "motorlab.pipeline", "run", "experiment=thesis"]
        t0 = time.perf_counter()
        subprocess.run(cmd, env=env, cwd=d, check=True, capture_output=True)
        cold = time.perf_counter() - t0
        t0 = time.perf_counter()
        subprocess.run(cmd, env=env, cwd=d, check=True, capture_output=True)
        cached = time.perf_counter() - t0
        provs = sorted(d.glob("outputs/*/*/report/provenance.json"))
        prov = json.loads(provs[0].read_text())
    per_part: dict[str, float] = {}
    for stage, t in prov["timings"].items():
        part = stage.split("/")[0] if "/" in stage else "thesis"
        per_part[part] = per_part.get(part, 0.0) + float(t.get("compute_s", 0.0))
    slowest = sorted(((float(t.get("compute_s", 0.0)), s) for s, t in prov["timings"].items()), reverse=True)[:8]
    return {"cold_s": cold, "cached_rerun_s": cached, "per_part_compute_s": per_part,
            "slowest_stages": [{"stage": s, "compute_s": t} for t, s in slowest],
            "target": "cold <= 1200 s, cached <= 10 s", "ok": cold <= 1200 and cached <= 10}


CH45 = "[table_4_1,table_4_2,table_4_3,table_4_4,table_5_1,table_5_2]"


@bench(slow=True)
def thesis_muscles_cold() -> dict[str, Any]:
    """Issue 19: every chapter-4/5 table at thesis scale with ``muscles=thesis`` from a cold store
    (``motorlab run experiment=thesis muscles=thesis params.parts=[4.1 … 5.2]``), with the load
    average beside it (the target, <= 12 min, is for a 2-core machine to itself)."""
    import json
    import os
    import subprocess
    import sys
    import tempfile
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        env = dict(os.environ, MOTORLAB_STORE=str(d / "store"), MOTORLAB_PROGRESS="0",
                   PYTHONPATH=str(root) + os.pathsep + os.environ.get("PYTHONPATH", ""))
        cmd = [sys.executable, "-m", "motorlab.pipeline", "run", "experiment=thesis", "muscles=thesis",
               f"params.parts={CH45}"]
        load0 = os.getloadavg()[0]
        t0 = time.perf_counter()
        subprocess.run(cmd, env=env, cwd=d, check=True, capture_output=True)
        cold = time.perf_counter() - t0
        load1 = os.getloadavg()
        prov = json.loads(sorted(d.glob("outputs/*/*/report/provenance.json"))[0].read_text())
    per_part: dict[str, float] = {}
    for stage, t in prov["timings"].items():
        part = stage.split("/")[0] if "/" in stage else "report"
        per_part[part] = per_part.get(part, 0.0) + float(t.get("compute_s", 0.0))
    return {"cold_s": cold, "per_part_compute_s": per_part, "load_avg_start": load0,
            "load_avg_end_1_5_15": list(load1), "cpus": os.cpu_count(),
            "target": "cold <= 720 s on a 2-core machine", "ok": cold <= 720}


@bench()
def tracking_rtf_ch5() -> dict[str, Any]:
    """Issue 23: the closed-loop real-time factor of the passive controller (3-D circle, q1q3,
    Δt = 3 ms, the benchmark's tables, MuJoCo muscles) in the default chapter-5 configuration
    (equilibrium-anchored QP, relative weights; and with the carry-over model) against the
    thesis-literal one (β‖u‖², SI — today's controller code path), interleaved, best of 10."""
    from motorlab.pipeline.config.presets import controller as controller_preset
    from motorlab.stages.identify import avm_table
    from motorlab.stages.tracking import track
    from motorlab.tasks import CircleTask

    plant, avm, gains, eq = _finger_tracking_setup(scale="bench")
    avm = {**avm, **{k: v for k, v in avm_table(plant=plant, n_locations=len(avm["q"]),
                                                rng=np.random.default_rng(0),
                                                carry_over=True).items() if k in ("A", "A_init")}}
    task = CircleTask(plane="q1q3")
    # "selected": what the default chapter-5 selection chose for 3-D passive at thesis scale
    # (ueq_k 30, kd floor 0.5): the lookup averages 30 equilibria instead of one
    variants = {"thesis": dict(regulariser="norm", qp_units="si", model="one_step"),
                "default": {}, "carry_over": dict(model="carry_over"),
                "selected": dict(ueq_k=30, kd_eff_min=0.5)}
    best = {k: float("inf") for k in variants}
    for _ in range(10):
        for k, over in variants.items():
            out = track(plant=plant, controller=controller_preset("passive", **over), task=task,
                        avm=avm, gains=gains, equilibria=eq, mcap=False, figures=False,
                        rng=np.random.default_rng(0))
            n, t = len(out["t"]), out["timing"]
            best[k] = min(best[k], (t["controller_s"] + t["plant_s"]) / n)
    dt = task.dt
    res = {f"{k}_real_time_factor": dt / v for k, v in best.items()}
    ratio = best["thesis"] / best["default"]
    return {**res, "default_over_thesis_rtf": ratio,
            "carry_over_over_thesis_rtf": best["thesis"] / best["carry_over"],
            "selected_over_thesis_rtf": best["thesis"] / best["selected"],
            "target": "default's real-time factor not below the thesis-literal one's (ratio >= 0.95, noise)",
            "ok": ratio >= 0.95}
