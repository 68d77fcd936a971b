"""Issue 23: holding a still target, the equilibrium-anchored QP, the carry-over one-step model,
grid-edge selection, and the thesis-literal options."""
import numpy as np
import pytest

from motorlab.controllers.hierarchical import HierarchicalController
from motorlab.controllers.identify import identify_avm, identify_carry_over, pulse_response
from motorlab.controllers.qp import BoxQP, kkt_residual, solve_qp, solve_qp_cvxpy
from motorlab.controllers.rollout import rollout
from motorlab.controllers.selection import extend_grid, grid_edges
from motorlab.plants.toy import ToyPlant
from motorlab.tasks import CircleTask, HoldTask

DT = 0.003


def _toy_R(plant):
    return plant.true_avm(DT)


# -- the anchored QP ------------------------------------------------------------------------
@pytest.mark.parametrize("gamma", [0.0, 0.3])
def test_anchored_qp_returns_u_eq_when_v_is_R_u_eq(gamma):
    plant = ToyPlant()
    R = _toy_R(plant)
    rng = np.random.default_rng(0)
    for _ in range(20):
        u_eq = rng.uniform(0.05, 0.95, plant.n_muscles)
        v = R @ u_eq
        up = u_eq if gamma else rng.uniform(0, 1, plant.n_muscles)
        u = solve_qp(R, v, alpha=0.5, beta=0.5 - gamma, gamma=gamma, u_prev=up, anchor=u_eq)
        np.testing.assert_allclose(u, u_eq, atol=1e-12)
        # the thesis's beta*||u||^2 does not: it shrinks u along R's null space
        u_norm = solve_qp(R, v, alpha=0.5, beta=0.5 - gamma, gamma=gamma, u_prev=up)
        assert np.abs(u_norm - u_eq).max() > 1e-3


def test_anchored_qp_matches_the_reference_solver_and_kkt():
    plant = ToyPlant()
    R = _toy_R(plant)
    rng = np.random.default_rng(1)
    qp = BoxQP(plant.n_muscles, alpha=0.6, beta=0.3, gamma=0.1)
    for _ in range(10):
        a = rng.uniform(0, 1, plant.n_muscles)
        up = rng.uniform(0, 1, plant.n_muscles)
        v = R @ rng.uniform(-0.5, 1.5, plant.n_muscles)   # often outside the box: bounds active
        u = qp.solve(R, v, up, anchor=a)
        assert kkt_residual(R, v, u, 0.6, 0.3, 0.1, up, 0.0, 1.0, anchor=a) < 1e-10
        ref = solve_qp_cvxpy(R, v, alpha=0.6, beta=0.3, gamma=0.1, u_prev=up, anchor=a,
                             polish=True)
        np.testing.assert_allclose(u, ref, atol=1e-6)


# -- the hold task ----------------------------------------------------------------------------
def _toy_eq(plant, n=400, seed=3):
    U = np.random.default_rng(seed).uniform(0.0, 1.0, size=(n, plant.n_muscles))
    return {"u": U, "q": plant.equilibrium(U), "converged": np.ones(n, bool)}


def test_hold_task_trajectory():
    plant = ToyPlant()
    eq = _toy_eq(plant)
    task = HoldTask(n_points=3, settle=0.3, duration=0.6, plane="q1q3")
    tr = task.trajectory(eq)
    P = task.targets(eq)
    assert P.shape == (3, 3) and tr.scored.sum() == 3 * 200 and len(tr) == 3 * 300
    # every target is an equilibrium of the data, held still while scored
    assert all(np.min(np.linalg.norm(eq["q"] - p, axis=1)) == 0 for p in P)
    np.testing.assert_array_equal(tr.qd[tr.scored], 0)
    for k, p in enumerate(P):
        np.testing.assert_array_equal(tr.q[k * 300 + 100:(k + 1) * 300], np.tile(p, (200, 1)))
    np.testing.assert_array_equal(task.targets(eq), HoldTask(n_points=3).targets(eq))  # fixed
    with pytest.raises(ValueError, match="points"):
        HoldTask(points=[[np.nan, 0, 0]]).check_params()
    with pytest.raises(ValueError, match="dimension"):
        HoldTask(points=[[0.0, 0.0]]).trajectory(eq)


def _anchored_passive(regulariser, **kw):
    p = dict(avm="fixed", gains="fixed", passive=True, kp=20.0, kd=200.0, alpha=0.5,
             beta=0.5, gamma=0.0, regulariser=regulariser, qp_units="relative")
    p.update(kw)
    return HierarchicalController(**p)


def test_hold_task_holds_a_still_target_of_the_toy_to_solver_precision():
    plant = ToyPlant()
    eq = _toy_eq(plant)
    R = _toy_R(plant)
    tabs = dict(avm_table={"R_init": R}, equilibria=eq, bounds=plant.activation_bounds())
    task = HoldTask(n_points=2, settle=0.6, duration=0.3)
    tr = task.trajectory(eq)
    rec = rollout(plant, _anchored_passive("equilibrium").attach(**tabs), tr, equilibria=eq)
    e = rec["error"][rec["scored"]]
    assert e.max() < 1e-9, e.max()                     # metres: solver precision, not a floor
    assert rec["metrics"]["smoothness"] < 1e-9 and rec["metrics"]["activation_std"] < 1e-9
    # the thesis's beta*||u||^2 settles off the target (the null-space drift of issue 23)
    rec_n = rollout(plant, _anchored_passive("norm").attach(**tabs), tr, equilibria=eq)
    assert rec_n["error"][rec_n["scored"]].mean() > 1e-5


def test_anchor_needs_equilibria_and_bad_options_are_named():
    with pytest.raises(ValueError, match="equilibria"):
        _anchored_passive("equilibrium", passive=False).attach(avm_table={"R_init": np.eye(3, 6)})
    for kw, word in ((dict(regulariser="l1"), "regulariser"), (dict(qp_units="mm"), "qp_units"),
                     (dict(model="two_step"), "model")):
        with pytest.raises(ValueError, match=word):
            HierarchicalController(**kw).check_params()


# -- the carry-over one-step model -------------------------------------------------------------
def test_carry_over_model_recovers_known_A_and_R_on_the_toy():
    plant = ToyPlant()
    u = np.random.default_rng(2).uniform(0, 1, plant.n_muscles)
    state = np.r_[plant.equilibrium(u), np.zeros(plant.dim)]
    R, A = identify_carry_over(plant, state, DT)
    np.testing.assert_array_equal(R, identify_avm(plant, state, DT))   # Algorithm 2's, unchanged
    Ad, Bd = plant._discrete(DT)
    d = plant.dim
    np.testing.assert_allclose(R, Bd[d:], rtol=1e-9, atol=1e-12)
    # ΔV₂ = Ad_vq Δq₁ + Ad_vv ΔV₁ with Δq₁ = c ΔV₁ on the isotropic toy: A = c Ad_vq + Ad_vv
    c = Bd[:d, 0][np.argmax(np.abs(Bd[:d, 0]))] / Bd[d:, 0][np.argmax(np.abs(Bd[:d, 0]))]
    A_true = c * Ad[d:, :d] + Ad[d:, d:]
    np.testing.assert_allclose(A, A_true, rtol=1e-8, atol=1e-10)
    assert not np.allclose(A, np.eye(d), atol=1e-3)       # the thesis's A = I is not the plant
    # the pulse response's second step is A R e_i
    P = pulse_response(plant, state, 0, DT, n_steps=3)
    np.testing.assert_allclose(P[0], R[:, 0], rtol=1e-9)
    np.testing.assert_allclose(P[1], A @ R[:, 0], rtol=1e-6, atol=1e-12)


def test_carry_over_controller_asks_for_what_the_plant_will_not_do():
    plant = ToyPlant()
    R = _toy_R(plant)
    A = 0.5 * np.eye(plant.dim)
    c = HierarchicalController(avm="fixed", model="carry_over", kp=0.0, kd=0.0).attach(
        avm_table={"R_init": R, "A_init": A})
    qd = np.array([0.01, -0.02, 0.005])
    step = c.compute(np.zeros(3), qd, np.zeros(3), np.zeros(3))
    # v = 0, so R u ≈ −(A − I) q̇ = 0.5 q̇ (least squares, inside the box where reachable)
    ref = solve_qp(R, -(A @ qd - qd))
    np.testing.assert_allclose(step.u, ref, atol=1e-12)
    with pytest.raises(ValueError, match="A_init"):
        HierarchicalController(avm="fixed", model="carry_over").attach(avm_table={"R_init": R})


# -- grid edges ----------------------------------------------------------------------------------
def test_grid_edge_detection_and_extension():
    cands = [{"kp": a, "kd": b} for a in (1.0, 10.0, 100.0) for b in (2.0, 4.0, 8.0)]
    assert grid_edges(cands, {"kp": 100.0, "kd": 4.0}) == {"kp": "high"}
    assert grid_edges(cands, {"kp": 10.0, "kd": 2.0}) == {"kd": "low"}
    assert grid_edges(cands, {"kp": 10.0, "kd": 4.0}) == {}
    assert extend_grid([1.0, 10.0, 100.0], "high") == [1000.0]
    assert extend_grid([2.0, 4.0, 8.0], "low") == [1.0]
    assert extend_grid([0.0, 1.0, 2.0], "low") == []          # never below the floor


def test_grid_edge_selection_is_extended_and_reported():
    """The trial's best lies beyond the grid: the selection extends the axis until the chosen
    value is inside, and reports what it added; with no extension it reports the edge."""
    import pandas as pd

    from motorlab.stages.tracking import _extend_edges

    def score(c):  # a bowl with its minimum at kp = 400, kd = 4
        return (np.log(c["kp"] / 400.0)) ** 2 + (np.log(c["kd"] / 4.0)) ** 2

    def run(cands):
        df = pd.DataFrame([{**c, "avg_error_cm": score(c), "diverged": False} for c in cands])
        return dict(cands[int(np.argmin(df["avg_error_cm"]))]), df

    axes = {"kp": [1.0, 10.0, 100.0], "kd": [2.0, 4.0, 8.0]}
    build = lambda ax: [{"kp": a, "kd": b} for a in ax["kp"] for b in ax["kd"]]
    best, df = run(build(axes))
    assert best == {"kp": 100.0, "kd": 4.0}
    out = _extend_edges(run, axes, build, best, df, max_extend=3)
    assert out["best"] == {"kp": 1000.0, "kd": 4.0} or out["best"]["kp"] == 1000.0
    assert out["extended"] == {"kp": [1000.0, 10000.0]}        # 1000 is interior once 1e4 is in
    assert out["edges"] == {} and out["table"]["selected"].sum() == 1
    assert len(out["table"]) == 9 + 3 + 3                       # only the new candidates ran
    none = _extend_edges(run, axes, build, best, df, max_extend=0)
    assert none["edges"] == {"kp": "high"} and none["extended"] == {}


# -- claims as the thesis's tables state them ---------------------------------------------------
def test_transition_claim_follows_the_thesis_own_directions():
    import pandas as pd

    from motorlab.stages.report import check_claim, transitions

    chain = ["baseline", "variable_avm", "smoothed", "gain_scheduled", "passive"]
    thesis_avg = [0.133, 0.0420, 0.0221, 0.0282, 0.0218]      # table 5.1: rises at gain scheduling
    df = pd.DataFrame({"controller": chain, "avg_error_cm": [0.2, 0.1, 0.05, 0.06, 0.01],
                       "thesis_avg_error_cm": thesis_avg})
    claim = {"text": "t", "part": "p", "columns": ["avg_error_cm"], "transitions": chain}
    strict = {"text": "s", "part": "p", "column": "avg_error_cm", "chain": chain[::-1]}
    assert check_claim(claim, {"p": df})["holds"] is True      # same pattern as the thesis
    assert check_claim(strict, {"p": df})["holds"] is False    # the strict chain is stricter
    tr = transitions(df, chain, ["avg_error_cm"])
    assert [t["thesis"] for t in tr] == ["improves", "improves", "worsens", "improves"]
    df.loc[3, "avg_error_cm"] = 0.04                           # ours improves where it worsened
    res = check_claim(claim, {"p": df})
    assert res["holds"] is False and "thesis worsens" in res["detail"]


def test_kd_cap_from_the_identified_carry_over():
    plant = ToyPlant()
    R = _toy_R(plant)
    A = 2.0 * np.eye(plant.dim)
    c = HierarchicalController(avm="fixed", kp=0.0, kd=1e4, kd_eff_max="auto").attach(
        avm_table={"R_init": R, "A_init": A})
    step = c.compute(np.zeros(3), np.zeros(3), np.zeros(3), np.array([0.01, 0.0, 0.0]))
    assert step.kd * c.dt / 2 == pytest.approx(0.5)           # min(1, 1/2)
    np.testing.assert_allclose(step.v_b, [0.5 * 0.01, 0, 0])
    free = HierarchicalController(avm="fixed", kp=0.0, kd=1e4).attach(avm_table={"R_init": R})
    assert free.compute(np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3)).kd == 1e4
    with pytest.raises(ValueError, match="carry-over"):
        HierarchicalController(avm="fixed", kd_eff_max="auto").attach(avm_table={"R_init": R})


# -- the equilibrium lookup's neighbours (ueq_k) ----------------------------------------------
def _redundant_eq(n=200):
    """Equilibria along a line whose activations alternate between two redundant patterns
    (neighbouring postures held by very different activations, as on the finger)."""
    q = np.zeros((n, 3))
    q[:, 0] = np.linspace(0.0, 0.01, n)
    ua, ub = np.full(6, 0.2), np.full(6, 0.2)
    ua[:3], ub[3:] = 0.8, 0.8
    u = np.where((np.arange(n) % 2 == 0)[:, None], ua, ub)
    return {"u": u, "q": q, "converged": np.ones(n, bool)}


def test_ueq_k_one_is_the_thesis_nearest_neighbour_and_more_vary_smoothly():
    eq = _redundant_eq()
    tabs = dict(avm_table={"R_init": _toy_R(ToyPlant())}, equilibria=eq)
    c1 = _anchored_passive("equilibrium").attach(**tabs)
    assert HierarchicalController().ueq_k == 1                       # the thesis's 1-NN
    path = np.zeros((400, 3))
    path[:, 0] = np.linspace(0.0, 0.01, 400)
    path[:, 1] = 5e-5                    # beside the line (about one spacing), as a reference is
    U1 = np.array([c1.eq_interp_.predict_one(q) for q in path])
    near = np.argmin(np.linalg.norm(eq["q"][None, :, :] - path[:, None, :], axis=2), axis=1)
    np.testing.assert_array_equal(U1, eq["u"][near])                 # ueq_k=1: the nearest pair's u
    d1 = np.abs(np.diff(U1, axis=0)).mean()
    for k, most in ((4, 0.5), (16, 0.2)):
        ck = _anchored_passive("equilibrium", ueq_k=k).attach(**tabs)
        Uk = np.array([ck.eq_interp_.predict_one(q) for q in path])
        assert np.abs(np.diff(Uk, axis=0)).mean() < most * d1, k     # the jumps average out
        np.testing.assert_allclose(Uk.sum(axis=1), 6 * 0.2 + 3 * 0.6, rtol=1e-12)  # convex mix
        # an exact hit still returns that equilibrium's own activation
        np.testing.assert_array_equal(ck.eq_interp_.predict_one(eq["q"][7]), eq["u"][7])
    with pytest.raises(ValueError, match="ueq_k"):
        HierarchicalController(ueq_k=0).check_params()


def test_passive_with_averaged_lookup_chatters_less_on_the_toy(toy_tables):
    """On the toy (6 muscles, 3 DOF: redundant), the 1-NN lookup along a moving reference jumps
    between equilibria of random activations; the IDW mean of 30 does not, and the loop's
    activation change per step falls with it."""
    from motorlab.tasks import CircleTask

    plant = ToyPlant()
    eq = toy_tables["equilibria"]
    tabs = dict(avm_table=toy_tables["avm"], gains_table=toy_tables["gains"], equilibria=eq,
                bounds=plant.activation_bounds())
    traj = CircleTask(plane="q1q3", radius_fraction=0.1, period=1.0, hold=0.1,
                      laps=0.5).trajectory(eq)
    chat = {}
    for k in (1, 30):
        c = _anchored_passive("equilibrium", avm="variable", ueq_k=k).attach(**tabs)
        chat[k] = rollout(plant, c, traj, equilibria=eq)["metrics"]["smoothness"]
    assert chat[30] < 0.6 * chat[1], chat              # measured: 0.0104 -> 0.0046


def test_schedule_selection_picks_ueq_k_on_the_trial_and_track_applies_it(toy, toy_tables):
    from motorlab.pipeline.config.presets import controller as controller_preset
    from motorlab.stages.tracking import select_schedule, track
    from motorlab.tasks import CircleTask

    kw = dict(plant=toy, avm=toy_tables["avm"], gains=toy_tables["gains"],
              equilibria=toy_tables["equilibria"])
    task = CircleTask(plane="q1q3", radius_fraction=0.1, period=1.0, hold=0.1)
    pa = controller_preset("passive")
    common = dict(controllers={"passive": pa}, task=task, gains_scale=[0.25, 1.0],
                  kd_scale=[1.0], trial_laps=0.5, rng=np.random.default_rng(0), **kw)
    plain = select_schedule(**common)
    assert "ueq_k" not in plain["choices"]["passive"] and "step" not in plain["table"]
    sel = select_schedule(**common, ueq_k=[1, 10, 30])
    tab = sel["table"]
    grid, step = tab[tab["step"] == "grid"], tab[tab["step"] == "ueq_k"]
    assert len(grid) == 2 and len(step) == 3 and tab["selected"].sum() == 1
    assert (grid["ueq_k"] == pa.ueq_k).all()
    win = step.loc[step["avg_error_cm"].idxmin()]
    ch = sel["choices"]["passive"]
    assert ch["ueq_k"] == win["ueq_k"] and bool(win["selected"])
    # the grid's choice is kept in the ueq_k step (a coordinate step)
    g = plain["choices"]["passive"]
    assert (ch["gains_scale"], ch["kd_scale"]) == (g["gains_scale"], g["kd_scale"])
    out = track(controller=pa, task=task, selected_schedule=sel, mcap=False, figures=False, **kw)
    assert out["params"]["ueq_k"] == ch["ueq_k"]


def test_ch5_configs_select_ueq_k_by_default_and_not_in_the_thesis():
    import yaml

    from motorlab.pipeline.core.paths import conf_dir

    conf = conf_dir() / "ch5"
    default = yaml.safe_load((conf / "default.yaml").read_text())
    thesis = yaml.safe_load((conf / "thesis.yaml").read_text())
    assert thesis["ueq_k"] is None and thesis["kd_eff_min"] is None
    # the lead of the lookup: selected by default (on the full-lap trial), not in the thesis
    assert thesis["ueq_lead"] is None and 0.0 in default["ueq_lead"]
    assert isinstance(default["trial"], list) and thesis["trial"] == 0.5
    assert 1 in default["ueq_k"] and max(default["ueq_k"]) > 1
    assert 0.0 in default["kd_eff_min"] and max(default["kd_eff_min"]) > 0


def test_kd_floor_damps_where_the_schedule_gives_no_kd_and_stays_under_the_cap():
    plant = ToyPlant()
    R = _toy_R(plant)
    z, vr = np.zeros(3), np.array([0.01, 0.0, 0.0])
    gt = {"q": np.zeros((2, 3)), "qd": np.array([[0.0, 0, 0], [1.0, 0, 0]]),
          "kp": np.array([5.0, 5.0]), "kd": np.zeros(2)}              # Algorithm 3's kd = 0 corner
    base = dict(avm="fixed", gains="scheduled", kd_scale=32.0)
    tabs = dict(avm_table={"R_init": R}, gains_table=gt)
    off = HierarchicalController(**base).attach(**tabs).compute(z, z, z, vr)
    assert off.kd == 0.0                                    # kd_scale cannot lift 0
    for floor in (None, 0.0):
        c = HierarchicalController(**base, kd_eff_min=floor).attach(**tabs)
        np.testing.assert_array_equal(c.compute(z, z, z, vr).v_b, off.v_b)
    c = HierarchicalController(**base, kd_eff_min=0.25).attach(**tabs)
    step = c.compute(z, z, z, vr)
    assert step.kd * c.dt / 2 == pytest.approx(0.25)
    np.testing.assert_allclose(step.v_b, [0.25 * 0.01, 0, 0])
    capped = HierarchicalController(**base, kd_eff_min=0.9, kd_eff_max=0.5).attach(**tabs)
    assert capped.compute(z, z, z, vr).kd * capped.dt / 2 == pytest.approx(0.5)
    with pytest.raises(ValueError, match="kd_eff_min"):
        HierarchicalController(kd_eff_min=-0.1).check_params()


def test_schedule_selection_kd_floor_step_follows_the_ueq_k_step(toy, toy_tables):
    from motorlab.pipeline.config.presets import controller as controller_preset
    from motorlab.stages.tracking import select_schedule, track
    from motorlab.tasks import CircleTask

    kw = dict(plant=toy, avm=toy_tables["avm"], gains=toy_tables["gains"],
              equilibria=toy_tables["equilibria"])
    task = CircleTask(plane="q1q3", radius_fraction=0.1, period=1.0, hold=0.1)
    pa = controller_preset("passive")
    sel = select_schedule(controllers={"passive": pa}, task=task, gains_scale=[0.25, 1.0],
                          kd_scale=[1.0], trial_laps=0.5, ueq_k=[1, 10],
                          kd_eff_min=[0.0, 0.25], rng=np.random.default_rng(0), **kw)
    tab = sel["table"]
    assert list(tab["step"].unique()) == ["grid", "ueq_k", "kd_eff_min"]
    assert (tab.loc[tab["step"] != "kd_eff_min", "kd_eff_min"] == 0.0).all()
    fl = tab[tab["step"] == "kd_eff_min"]
    ch = sel["choices"]["passive"]
    assert (fl["ueq_k"] == ch["ueq_k"]).all()                  # the ueq_k choice is kept
    assert ch["kd_eff_min"] == fl.loc[fl["avg_error_cm"].idxmin(), "kd_eff_min"]
    assert tab["selected"].sum() == 1 and bool(fl.loc[fl["selected"]].shape[0] == 1)
    out = track(controller=pa, task=task, selected_schedule=sel, mcap=False, figures=False, **kw)
    assert out["params"]["kd_eff_min"] == ch["kd_eff_min"]


def test_schedule_selection_kd_cap_step_is_last_and_resolves_auto(toy, toy_tables):
    """The cap on kd·Δt/2 is a coordinate step after the floor, chosen on the trial: its rows
    keep the earlier choices, the earlier rows carry the cap they ran with ("auto" resolved),
    and track applies the choice."""
    from motorlab.pipeline.config.presets import controller as controller_preset
    from motorlab.stages.tracking import select_schedule, track
    from motorlab.tasks import CircleTask

    kw = dict(plant=toy, avm=toy_tables["avm"], gains=toy_tables["gains"],
              equilibria=toy_tables["equilibria"])
    task = CircleTask(plane="q1q3", radius_fraction=0.1, period=1.0, hold=0.1)
    pa = controller_preset("passive", kd_eff_max=0.8)
    sel = select_schedule(controllers={"passive": pa}, task=task, gains_scale=[0.25, 1.0],
                          kd_scale=[1.0], trial_laps=0.5, kd_eff_min=[0.0, 0.25],
                          kd_eff_max=[0.9, 0.3, 0.05], rng=np.random.default_rng(0),
                          extend_edges=1, **kw)
    tab = sel["table"]
    assert list(tab["step"].unique()) == ["grid", "kd_eff_min", "kd_eff_max"]
    assert (tab.loc[tab["step"] != "kd_eff_max", "kd_eff_max"] == 0.8).all()
    cap = tab[tab["step"] == "kd_eff_max"]
    ch = sel["choices"]["passive"]
    assert sorted(cap["kd_eff_max"]) == [0.05, 0.3, 0.8]        # 0.9 is above the own cap
    fl = tab[tab["step"] == "kd_eff_min"]
    floor = fl.loc[fl["avg_error_cm"].idxmin(), "kd_eff_min"]  # the floor step's choice
    # the floor's choice is kept, lowered to the cap where a cap below it is tried
    np.testing.assert_array_equal(cap["kd_eff_min"], np.minimum(floor, cap["kd_eff_max"]))
    assert (tab["kd_eff_min"] <= tab["kd_eff_max"]).all()       # never a floor above the cap
    assert ch["kd_eff_min"] <= ch["kd_eff_max"]
    assert ch["kd_eff_max"] == cap.loc[cap["avg_error_cm"].idxmin(), "kd_eff_max"]
    # the 0.8 row of the cap step reruns the floor step's choice: the same trial numbers
    same = cap[cap["kd_eff_max"] == 0.8]["avg_error_cm"].iloc[0]
    assert same == fl.loc[fl["kd_eff_min"] == floor, "avg_error_cm"].iloc[0]
    assert tab["kd_eff_max"].max() <= 0.8          # never extended above the own cap
    out = track(controller=pa, task=task, selected_schedule=sel, mcap=False, figures=False, **kw)
    assert out["params"]["kd_eff_max"] == ch["kd_eff_max"]
    kdh = np.asarray(out["kd"]) * pa.dt / 2
    assert kdh.max() <= ch["kd_eff_max"] + 1e-12                # the cap is what was applied


def test_ueq_lead_looks_the_equilibrium_up_ahead_of_a_moving_reference_only():
    """ueq_lead: u_eq (the passive term and the anchor) at q_r + lead·q̇_r; at a still
    target, or with lead 0, what it was; prepare()'s cache gives what compute() finds."""
    plant = ToyPlant()
    eq = _toy_eq(plant)
    R = _toy_R(plant)
    base = dict(avm="fixed", gains="fixed", passive=True, kp=20.0, kd=200.0, alpha=0.5,
                beta=0.5, regulariser="equilibrium", ueq_k=5)
    tabs = dict(avm_table={"R_init": R}, equilibria=eq)
    off = HierarchicalController(**base).attach(**tabs)
    lead = HierarchicalController(**base, ueq_lead=0.1).attach(**tabs)
    q = np.median(eq["q"], axis=0)
    qd = np.array([0.02, -0.01, 0.005])
    z = np.zeros(3)
    still_a, still_b = off.compute(q, z, q, z), lead.compute(q, z, q, z)
    np.testing.assert_array_equal(still_a.u, still_b.u)          # q̇_r = 0: no change
    ahead = lead.compute(q, z, q, qd)
    np.testing.assert_allclose(ahead.v_p, R @ off.eq_interp_.predict_one(q + 0.1 * qd),
                               rtol=1e-12)
    assert np.abs(ahead.v_p - off.compute(q, z, q, qd).v_p).max() > 0
    # prepare(q_refs, qd_refs): the cache holds the lead points' lookups (the batched query:
    # equal to the one-at-a-time one up to the last bit of the IDW mean)
    Q, QD = q + np.outer(np.linspace(0, 1, 7), qd), np.tile(qd, (7, 1))
    lead.prepare(Q, QD)
    assert len(lead._ueq_cache) == 7
    fresh = HierarchicalController(**base, ueq_lead=0.1).attach(**tabs)
    for x, xd in zip(Q, QD):
        assert (x + 0.1 * xd).tobytes() in lead._ueq_cache
        np.testing.assert_allclose(lead.compute(q, z, x, xd).u, fresh.compute(q, z, x, xd).u,
                                   rtol=0, atol=1e-14)
    with pytest.raises(ValueError, match="ueq_lead"):
        HierarchicalController(ueq_lead=-0.1).check_params()


def test_schedule_selection_ueq_lead_step_follows_the_ueq_k_step(toy, toy_tables):
    from motorlab.pipeline.config.presets import controller as controller_preset
    from motorlab.stages.tracking import select_schedule, track
    from motorlab.tasks import CircleTask

    kw = dict(plant=toy, avm=toy_tables["avm"], gains=toy_tables["gains"],
              equilibria=toy_tables["equilibria"])
    task = CircleTask(plane="q1q3", radius_fraction=0.1, period=1.0, hold=0.1)
    pa = controller_preset("passive")
    sel = select_schedule(controllers={"passive": pa}, task=task, gains_scale=[0.25, 1.0],
                          kd_scale=[1.0], trial_laps=0.5, ueq_k=[1, 10],
                          ueq_lead=[0.0, 0.05], rng=np.random.default_rng(0), **kw)
    tab = sel["table"]
    assert list(tab["step"].unique()) == ["grid", "ueq_k", "ueq_lead"]
    assert (tab.loc[tab["step"] != "ueq_lead", "ueq_lead"] == 0.0).all()
    st = tab[tab["step"] == "ueq_lead"]
    ch = sel["choices"]["passive"]
    assert sorted(st["ueq_lead"]) == [0.0, 0.05] and (st["ueq_k"] == ch["ueq_k"]).all()
    assert ch["ueq_lead"] == st.loc[st["avg_error_cm"].idxmin(), "ueq_lead"]
    out = track(controller=pa, task=task, selected_schedule=sel, mcap=False, figures=False, **kw)
    assert out["params"]["ueq_lead"] == ch["ueq_lead"]


def test_schedule_selection_never_records_a_floor_above_the_cap(toy, toy_tables):
    """Floor candidates above the controller's cap (and the floor grid's extension beyond them)
    run and are recorded with the floor at the cap."""
    from motorlab.pipeline.config.presets import controller as controller_preset
    from motorlab.stages.tracking import select_schedule

    kw = dict(plant=toy, avm=toy_tables["avm"], gains=toy_tables["gains"],
              equilibria=toy_tables["equilibria"])
    task = CircleTask(plane="q1q3", radius_fraction=0.1, period=1.0, hold=0.1)
    pa = controller_preset("passive", kd_eff_max=0.4)
    sel = select_schedule(controllers={"passive": pa}, task=task, gains_scale=[1.0],
                          kd_scale=[1.0], trial_laps=0.5, kd_eff_min=[0.0, 0.2, 1.0, 2.0],
                          kd_eff_max=[0.3], rng=np.random.default_rng(0), extend_edges=2, **kw)
    tab = sel["table"]
    assert (tab["kd_eff_min"] <= tab["kd_eff_max"] + 1e-15).all()
    fl = tab[tab["step"] == "kd_eff_min"]
    assert sorted(set(fl["kd_eff_min"])) == [0.0, 0.2, 0.4]     # 1 and 2 ran at the cap
    ch = sel["choices"]["passive"]
    assert ch["kd_eff_min"] <= ch["kd_eff_max"]


def test_a_floor_lowered_to_the_cap_runs_the_same_loop():
    """What the cap step records for a cap below the floor (floor := cap) is what the
    controller applied anyway (min(floor, cap)): the same commands."""
    from motorlab.stages.tracking import _floor_under_cap

    assert _floor_under_cap({"kd_eff_min": 0.5, "kd_eff_max": 0.35}) == {
        "kd_eff_min": 0.35, "kd_eff_max": 0.35}
    for c in ({"kd_eff_min": 0.25, "kd_eff_max": 0.5}, {"kd_eff_min": 0.5, "kd_eff_max": None},
              {"kd_eff_min": None, "kd_eff_max": 0.1}, {"gains_scale": 1.0}):
        assert _floor_under_cap(c) == c
    plant = ToyPlant()
    R = _toy_R(plant)
    gt = {"q": np.zeros((2, 3)), "qd": np.array([[0.0, 0, 0], [1.0, 0, 0]]),
          "kp": np.array([5.0, 5.0]), "kd": np.array([0.0, 900.0])}
    tabs = dict(avm_table={"R_init": R}, gains_table=gt)
    base = dict(avm="fixed", gains="scheduled")
    a = HierarchicalController(**base, kd_eff_min=0.5, kd_eff_max=0.35).attach(**tabs)
    b = HierarchicalController(**base, **_floor_under_cap(
        {"kd_eff_min": 0.5, "kd_eff_max": 0.35})).attach(**tabs)
    z = np.zeros(3)
    for qd in ([0.0, 0, 0], [0.5, 0, 0], [1.0, 0, 0]):
        sa, sb = (c.compute(z, np.array(qd), z, np.array([0.01, 0, 0])) for c in (a, b))
        np.testing.assert_array_equal(sa.v_b, sb.v_b)
        assert sa.kd == sb.kd


def test_kd_cap_auto_resolves_to_a_number_the_selection_can_record():
    from motorlab.stages.tracking import _own_value

    plant = ToyPlant()
    R = _toy_R(plant)
    A = np.stack([2.0 * np.eye(3), 2.0 * np.eye(3)])
    at = {"q": np.zeros((2, 3)) + [[0, 0, 0], [0.01, 0, 0]], "R": np.stack([R, R]), "A": A,
          "R_init": R, "A_init": A[0]}
    tabs = dict(avm_table=at)
    c = HierarchicalController(avm="fixed", kd_eff_max="auto")
    assert c.attach(**tabs).kd_eff_cap_ == pytest.approx(0.5)          # min(1, 1/ā), ā = 2
    assert _own_value(HierarchicalController(avm="fixed", kd_eff_max="auto"), "kd_eff_max",
                      tabs) == pytest.approx(0.5)
    assert _own_value(HierarchicalController(avm="fixed"), "kd_eff_max", tabs) is None
    assert _own_value(HierarchicalController(avm="fixed", kd_eff_max=0.3), "kd_eff_max",
                      tabs) == 0.3
    assert _own_value(HierarchicalController(avm="fixed"), "kd_eff_min", tabs) == 0.0


def test_ch5_configs_select_the_kd_cap_by_default_and_not_in_the_thesis():
    import yaml

    from motorlab.pipeline.core.paths import conf_dir

    conf = conf_dir() / "ch5"
    default = yaml.safe_load((conf / "default.yaml").read_text())
    thesis = yaml.safe_load((conf / "thesis.yaml").read_text())
    assert thesis["kd_eff_max_candidates"] is None and thesis["kd_eff_max"] is None
    cands = default["kd_eff_max_candidates"]
    assert default["kd_eff_max"] == "auto" and min(cands) < 0.5 < max(cands)
    for pipe in ("tracking", "tracking_single", "tracking_disturbance"):
        text = (conf_dir() / "pipeline" / f"{pipe}.yaml").read_text()
        assert "kd_eff_max: \"${oc.select:params.ch5.kd_eff_max_candidates,null}\"" in text, pipe
