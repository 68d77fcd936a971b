"""Chapter 5's β = γ = 0 selection rollouts, compiled against Python (the semidefinite QP in the
numba kernel, controllers/_compiled_semidefinite.py ``qp_semidefinite``).

    python benchmarks/semidefinite_qp.py            # select_gains + a β = γ = 0 schedule grid
    python benchmarks/semidefinite_qp.py --only gains

The quick-scale 2-D setup of ``experiment=table_5_1 scale=quick`` built directly (the tablet
finger, 2000 random equilibria, a 30-location AVM table with carry-over, a 40 + 10 gains table;
ch5=default's trial — one lap each of the 0.9 and 1.1 × radius circles — and trial hold), then

* ``select_gains`` on the baseline controller over table_5_1's kp × kd grid (7 × 7, every
  candidate α, β, γ = 1, 0, 0), and
* ``select_schedule`` on the gain-scheduled controller with weights (1, 0, 0) only (the β = γ = 0
  rows of a schedule grid, 5 × 6; ch5=thesis selects those among others),

each run twice in this process: ``MOTORLAB_COMPILED=0`` (every control step in Python: what every
β = γ = 0 rollout ran before the kernel solved that QP) and ``MOTORLAB_COMPILED=1``. Prints the
wall seconds of both, their ratio, the machine's load average, the share of control steps the
kernel ran, and whether the two selection tables are identical (every column; they must be).
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

KP = [1.9, 30, 60, 100, 200, 300, 600]  # conf/experiment/table_5_1.yaml params.select
KD = [7.6, 30, 100, 300, 600, 1000, 1500]
GAINS_SCALE = [0.0625, 0.125, 0.25, 0.5, 1.0]
KD_SCALE = [1.0, 2.0, 4.0, 8.0, 16.0, 32.0]
TRIAL = [{"laps": 1.0, "radius_scale": 0.9}, {"laps": 1.0, "radius_scale": 1.1}]  # ch5=default


def setup():
    from motorlab.plants.finger import Finger
    from motorlab.stages.identify import avm_table, gains_table
    from motorlab.tasks import CircleTask, HoldTask

    plant = Finger(variant="tablet")
    rng = np.random.default_rng(0)
    U = rng.uniform(0.0, 1.0, size=(2000, len(plant.muscles)))
    E = plant.settle_batch(U)
    eq = {"u": U, "q": E.q, "converged": E.converged}
    avm = avm_table(plant=plant, n_locations=30, dt=0.003, rng=rng, carry_over=True)
    gains = gains_table(plant=plant, avm=avm, n_lhs=40, n_extra=10, dt=0.003, rng=rng)
    task = CircleTask(plane="q1q2", radius_fraction=0.15, placement="reachable", period=2.0,
                      laps=1.0, hold=0.3, dt=0.003)
    hold = HoldTask(n_points=3, seed=1, settle=0.2, duration=0.2, dt=0.003)
    return plant, avm, gains, eq, task, hold


def _count_steps():
    """Wrap rollout to count control steps and compiled ones (restored by the caller)."""
    import motorlab.controllers.selection as sel

    counts = {"steps": 0, "compiled": 0}
    inner = sel.rollout

    def counted(*a, **k):
        rec = inner(*a, **k)
        counts["steps"] += len(rec["t"])
        counts["compiled"] += rec["timing"]["compiled_steps"]
        return rec

    sel.rollout = counted
    return counts, lambda: setattr(sel, "rollout", inner)


def timed(label: str, run) -> dict:
    out = {}
    for mode in ("0", "1"):
        os.environ["MOTORLAB_COMPILED"] = mode
        counts, restore = _count_steps()
        load = os.getloadavg()[0]
        t0 = time.perf_counter()
        try:
            res = run()
        finally:
            restore()
        out[mode] = (time.perf_counter() - t0, res, dict(counts), load)
    (t_py, r_py, c_py, l_py), (t_nb, r_nb, c_nb, l_nb) = out["0"], out["1"]
    assert c_py["compiled"] == 0, c_py  # MOTORLAB_COMPILED=0: Python throughout
    same = r_py.equals(r_nb)
    print(f"{label}: Python {t_py:6.1f} s (load {l_py:.2f}), compiled {t_nb:6.1f} s "
          f"(load {l_nb:.2f}) -> {t_py / t_nb:.2f}x; {c_nb['steps']} control steps, "
          f"{c_nb['compiled'] / max(c_nb['steps'], 1):.1%} compiled; tables identical: {same}",
          flush=True)
    if not same:
        raise SystemExit(f"{label}: the compiled run's table differs from the Python run's")
    return {"python_s": t_py, "compiled_s": t_nb, "steps": c_nb["steps"],
            "compiled_steps": c_nb["compiled"], "identical": same}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", choices=["gains", "schedule"], default=None)
    a = ap.parse_args(argv)
    from motorlab.controllers.compiled_loop import CompiledLoop
    from motorlab.controllers.rollout import rollout
    from motorlab.pipeline.config.presets import controller as preset
    from motorlab.stages.tracking import select_gains, select_schedule
    from motorlab.tasks import CircleTask

    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}", flush=True)
    t0 = time.perf_counter()
    plant, avm, gains, eq, task, hold = setup()
    print(f"setup (tables): {time.perf_counter() - t0:.1f} s", flush=True)
    # load the kernel (and its once-per-process checks) outside the timed runs
    warm = preset("baseline").attach(avm_table=avm, gains_table=gains, equilibria=eq,
                                     bounds=plant.activation_bounds())
    rollout(plant, warm, CircleTask(plane="q1q2", period=0.3).trajectory(eq), equilibria=eq,
            compiled=True)
    assert CompiledLoop.mode(True) == "on"
    kw = dict(plant=plant, task=task, avm=avm, gains=gains, equilibria=eq, trial_laps=TRIAL,
              trial_hold=hold)
    if a.only in (None, "gains"):
        timed("select_gains (baseline, 7 x 7 kp x kd, beta = gamma = 0)",
              lambda: select_gains(controller=preset("baseline"), kp=KP, kd=KD, **kw)["table"])
    if a.only in (None, "schedule"):
        timed("select_schedule (gain_scheduled, 5 x 6, weights (1, 0, 0))",
              lambda: select_schedule(controllers={"gain_scheduled": preset("gain_scheduled")},
                                      gains_scale=GAINS_SCALE, kd_scale=KD_SCALE,
                                      weights=[[1.0, 0.0, 0.0]], **kw)["table"])
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
