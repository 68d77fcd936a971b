"""The compiled control step (controllers/_compiled.py) against the Python path it replaces.

Tolerance: none. The kernel performs the same floating-point operations as
``HierarchicalController.compute`` (the same BLAS / LAPACK calls with the same operands, the
same elementwise operations and reduction orders), and hands a step back to ``compute`` where
the two could choose differently (ties in a lookup, the QP's general path). So whole closed-loop
rollouts — toy plant and MuJoCo finger, every chapter-5 preset, default and thesis-literal
chapter-5 options — must agree bit for bit: trajectories, activations, commands and gains.
A looser tolerance would hide exactly what matters here: a closed loop amplifies one ulp into
visible differences (an early version that let numba pick a different BLAS call for a one-row
product differed by 7e-3 in activation after 500 steps).
"""
import numpy as np
import pytest

pytest.importorskip("numba")

from motorlab.controllers import _compiled as K  # noqa: E402
from motorlab.controllers.interp import IDWInterpolator  # noqa: E402
from motorlab.controllers.qp import BoxQP  # noqa: E402
from motorlab.controllers.rollout import rollout  # noqa: E402
from motorlab.pipeline.config.presets import controller as controller_preset  # noqa: E402
from motorlab.plants.toy import ToyPlant  # noqa: E402
from motorlab.stages.identify import avm_table, gains_table  # noqa: E402
from motorlab.tasks import CircleTask, HoldTask, _reachable_centre  # noqa: E402

PRESETS = ("baseline", "variable_avm", "smoothed", "gain_scheduled", "passive")
#: conf/ch5/thesis.yaml's controller options (the defaults outside a pipeline are ch5=default's)
THESIS = dict(regulariser="norm", qp_units="si", model="one_step", kd_eff_max=None)
RECORD = ("fingertip", "velocity", "observed", "activation", "command", "velocity_command",
          "passive_command", "kp", "kd", "error")
STRICTLY_CONVEX = ("smoothed", "gain_scheduled", "passive")  # β + γ > 0: the kernel's QP


def _both(plant, tables, eq, traj, name, seed=0, **over):
    out = []
    for compiled in (False, True):
        c = controller_preset(name, **over).attach(**tables)
        out.append(rollout(plant, c, traj, rng=np.random.default_rng(seed), equilibria=eq,
                           compiled=compiled))
    return out


def _assert_same(a, b, name):
    assert len(a["t"]) == len(b["t"])
    for k in RECORD:
        np.testing.assert_array_equal(a[k], b[k], err_msg=f"{name}: {k}")
    for k in ("avg_error_cm", "max_error_cm", "smoothness", "activation_std", "mean_activation"):
        assert a["metrics"][k] == b["metrics"][k], (name, k)
    assert a["diverged"] == b["diverged"]


def _toy_setup(n_lhs: int, seed: int = 1234):
    plant = ToyPlant()
    rng = np.random.default_rng(seed)
    avm = avm_table(plant=plant, n_locations=30, dt=0.003, rng=rng)
    gains = gains_table(plant=plant, avm=avm, n_lhs=n_lhs, n_extra=0, dt=0.003, rng=rng)
    U = rng.uniform(0.0, 1.0, size=(2000, plant.n_muscles))
    eq = {"u": U, "q": plant.equilibrium(U), "converged": np.ones(len(U), bool)}
    tables = dict(avm_table=avm, gains_table=gains, equilibria=eq,
                  bounds=plant.activation_bounds())
    return plant, tables, eq


@pytest.fixture(scope="module", params=[20, 120], ids=["gains-brute", "gains-tree"])
def toy_setup(request):
    """Gains tables of ≤ 256 entries (the brute-force lookup) and of > 512 (the k-d tree's)."""
    plant, tables, eq = _toy_setup(request.param)
    n = len(tables["gains_table"]["q"])
    assert (n <= 256) if request.param == 20 else (n > 512), n
    return plant, tables, eq


@pytest.mark.parametrize("over", [{}, THESIS], ids=["ch5-default", "ch5-thesis"])
@pytest.mark.parametrize("name", PRESETS)
def test_toy_rollouts_identical(toy_setup, name, over):
    plant, tables, eq = toy_setup
    traj = CircleTask(plane="q1q2", period=1.0).trajectory(eq)
    a, b = _both(plant, tables, eq, traj, name, **over)
    _assert_same(a, b, name)
    if name in STRICTLY_CONVEX:  # the kernel ran (nearly) every step
        assert b["timing"]["compiled_steps"] >= 0.9 * len(b["t"]), b["timing"]
        assert a["timing"]["compiled_steps"] == 0
    else:  # β = γ = 0: the QP's general path, Python throughout
        assert b["timing"]["compiled_steps"] == 0


@pytest.mark.parametrize("over", [dict(model="carry_over"), dict(ueq_k=30, kd_eff_min=0.5),
                                  dict(avm="fixed", qp_units="cm"), dict(kd_eff_max=0.4),
                                  dict(avm="fixed", regulariser="norm", kd_eff_min=0.3),
                                  dict(ueq_k=10, ueq_lead=0.05)],
                         ids=["carry_over", "ueq30-floor", "fixed-cm", "cap", "fixed-floor",
                              "ueq-lead"])
def test_toy_options_identical(toy_setup, over):
    plant, tables, eq = toy_setup
    av = tables["avm_table"]
    if over.get("model") == "carry_over":  # the carry-over matrices, as identify gives them
        d = len(av["q"][0])
        rng = np.random.default_rng(5)
        A = np.eye(d) + 0.05 * rng.standard_normal((len(av["q"]), d, d))
        tables = {**tables, "avm_table": {**av, "A": A, "A_init": A[0]}}
    traj = CircleTask(plane="q1q2", period=1.0).trajectory(eq)
    a, b = _both(plant, tables, eq, traj, "passive", **over)
    _assert_same(a, b, str(over))
    assert b["timing"]["compiled_steps"] >= 0.9 * len(b["t"])


def test_toy_disturbances_and_hold_identical(toy_setup):
    plant, tables, eq = toy_setup
    traj = CircleTask(plane="q1q2", period=1.0, sensory_noise_cm=0.05, sensory_delay_ms=9,
                      motor_noise=0.02).trajectory(eq)
    _assert_same(*_both(plant, tables, eq, traj, "passive", seed=3), "disturbed")
    hold = HoldTask(n_points=2, seed=0, settle=0.1, duration=0.2, plane="q1q2").trajectory(eq)
    _assert_same(*_both(plant, tables, eq, hold, "gain_scheduled"), "hold")


def test_compiled_can_be_switched_off_and_on(toy_setup, monkeypatch):
    from motorlab.controllers.compiled_loop import CompiledLoop

    plant, tables, eq = toy_setup
    traj = CircleTask(plane="q1q2", period=0.3).trajectory(eq)
    c = controller_preset("passive").attach(**tables)
    monkeypatch.setenv("MOTORLAB_COMPILED", "0")
    assert rollout(plant, c, traj, equilibria=eq)["timing"]["compiled_steps"] == 0
    monkeypatch.setenv("MOTORLAB_COMPILED", "1")
    assert rollout(plant, c, traj, equilibria=eq)["timing"]["compiled_steps"] > 0
    # automatic: Python until the process has run AUTO_AFTER_STEPS Python steps, then compiled
    monkeypatch.delenv("MOTORLAB_COMPILED")
    monkeypatch.setattr(CompiledLoop, "_python_steps", 0)
    monkeypatch.setattr(CompiledLoop, "AUTO_AFTER_STEPS", len(traj) + 1)
    runs = [rollout(plant, c, traj, equilibria=eq) for _ in range(3)]
    assert [r["timing"]["compiled_steps"] > 0 for r in runs] == [False, False, True]
    for r in runs[1:]:
        _assert_same(runs[0], r, "auto")


# -- the MuJoCo finger -----------------------------------------------------------------------
@pytest.fixture(scope="module", params=["mujoco", "thesis", "tablet"])
def finger_setup(request):
    finger = pytest.importorskip("motorlab.plants.finger")
    kw = {"variant": "tablet"} if request.param == "tablet" else {"muscle_model": request.param}
    plant = finger.Finger(**kw)
    rng = np.random.default_rng(0)
    avm = avm_table(plant=plant, n_locations=20, rng=rng)
    gains = gains_table(plant=plant, avm=avm, n_lhs=20, n_extra=5, rng=rng)
    U = rng.uniform(0.0, 1.0, size=(600, len(plant.muscles)))
    E = plant.settle_batch(U)
    eq = {"u": U, "q": E.q, "converged": E.converged}
    tables = dict(avm_table=avm, gains_table=gains, equilibria=eq,
                  bounds=plant.activation_bounds())
    plane = "q1q2" if request.param == "tablet" else "q1q3"
    return plant, tables, eq, CircleTask(plane=plane, period=1.0).trajectory(eq)


@pytest.mark.parametrize("over", [{}, THESIS], ids=["ch5-default", "ch5-thesis"])
@pytest.mark.parametrize("name", PRESETS)
def test_finger_rollouts_identical(finger_setup, name, over):
    plant, tables, eq, traj = finger_setup
    a, b = _both(plant, tables, eq, traj, name, **over)
    _assert_same(a, b, name)
    if name in STRICTLY_CONVEX:
        assert b["timing"]["compiled_steps"] >= 0.9 * len(b["t"]), b["timing"]


# -- the kernel's parts against numpy / scipy / the Python classes -----------------------------
def test_add_reduce_is_numpys_sum():
    rng = np.random.default_rng(0)
    for n in (1, 2, 7, 8, 9, 15, 16, 17, 30, 64, 127, 128):
        for _ in range(200):
            w = rng.random(n) ** 3 * 10.0 ** rng.uniform(-3, 3)
            assert K.add_reduce(w) == np.add.reduce(w), n


@pytest.mark.parametrize("p", [2, 3, 4, 6])
def test_squared_distances_are_numpys_and_the_trees(p):
    from scipy.spatial import cKDTree

    rng = np.random.default_rng(p)
    X = rng.normal(size=(700, p)) * 0.03
    tree = cKDTree(X)
    out = np.empty(len(X))
    for _ in range(50):
        x = rng.normal(size=p) * 0.03
        diff = X - x
        K.sq_dists(X, x, K.MODE_BRUTE, out)
        np.testing.assert_array_equal(out, np.einsum("ij,ij->i", diff, diff))
        K.sq_dists(X, x, K.MODE_TREE, out)
        d, i = tree.query(x, 10)
        np.testing.assert_array_equal(np.sqrt(out[i]), d)


@pytest.mark.parametrize("n, k", [(40, 1), (40, 3), (200, 30), (256, 8), (5, 5), (900, 1),
                                  (900, 3), (900, 30)])
def test_idw_one_is_predict_one(n, k):
    rng = np.random.default_rng(n + k)
    X = rng.random((n, 3))
    Y = rng.normal(size=(n, 18))
    it = IDWInterpolator(k=k).fit(X, Y)
    mode = K.MODE_TREE if it._use_tree else K.MODE_BRUTE
    out = np.empty(18)
    handed_over = 0
    for x in np.concatenate([rng.random((150, 3)), X[:5]]):  # and exact hits
        if K.idw_one(it.X_, it._Yflat, x, it.k_, mode, it.exact_tol, out):
            np.testing.assert_array_equal(out, it.predict_one(x))
        else:
            handed_over += 1
    assert handed_over <= 3


def test_idw_one_hands_over_on_ties():
    X = np.array([[0.0, 0, 0], [1.0, 0, 0], [-1.0, 0, 0], [0, 2.0, 0]])
    Y = np.arange(8.0).reshape(4, 2)
    it = IDWInterpolator(k=2).fit(X, Y)
    out = np.empty(2)
    # the 2nd and 3rd nearest of x = (0.1, 0, 0)... are not tied; at x = 0 the 1st is exact,
    # at x = (0, 0, 0.5) samples 1 and 2 tie
    assert not K.idw_one(it.X_, it._Yflat, np.array([0.0, 0.0, 3.0]), 2, K.MODE_BRUTE,
                         it.exact_tol, out)
    assert K.idw_one(it.X_, it._Yflat, np.array([0.1, 0.0, 0.0]), 2, K.MODE_BRUTE,
                     it.exact_tol, out)
    np.testing.assert_array_equal(out, it.predict_one(np.array([0.1, 0.0, 0.0])))


def test_dot_mv_is_numpys_dot():
    rng = np.random.default_rng(1)
    for r, c in [(1, 1), (1, 5), (4, 1), (3, 2), (5, 5)]:
        for _ in range(300):
            A = rng.normal(size=(r, c))
            x = rng.normal(size=c)
            np.testing.assert_array_equal(K._dot_mv(A, x), np.dot(A, x))


def test_bpp_is_boxqp():
    rng = np.random.default_rng(2)
    qp = BoxQP(6, alpha=0.984, beta=0.014, gamma=0.002)
    n = 0
    for _ in range(400):
        R = rng.normal(size=(3, 6)) * 10.0 ** rng.uniform(-2, 1)
        v = rng.normal(size=3) * rng.uniform(0, 3)
        up = np.clip(rng.normal(0.5, 0.6, size=6), 0, 1)
        ref = qp.solve(R, v, up)
        H = np.dot(R.T, R) * qp.alpha
        H.flat[::7] += qp._c
        gneg = np.array([a * qp.alpha + qp.gamma * b for a, b in zip(np.dot(R.T, v), up)])
        scale = max(float(np.abs(H).max()), 1e-300)
        W = np.array([-1 if x <= 0 else (1 if x >= 1 else 0) for x in up], dtype=np.int64)
        u = np.empty(6)
        if K.bpp_pd(H, gneg, qp.lo, qp.hi, W, 1e-12 * scale * qp._span, qp._tol_u, u):
            np.testing.assert_array_equal(u, ref)
            n += 1
    assert n >= 390


def test_reachable_centre_is_the_exhaustive_search():
    from scipy.spatial import cKDTree

    def exhaustive(q, near, radius, axes, n_candidates=2000, n_ring=120):
        tree = cKDTree(q)
        _, idx = tree.query(near, k=min(n_candidates, len(q)))
        cand = q[np.atleast_1d(idx)]
        th = np.linspace(0.0, 2.0 * np.pi, n_ring, endpoint=False)
        ring = np.zeros((n_ring, q.shape[1]))
        ring[:, axes[0]] = radius * np.cos(th)
        ring[:, axes[1]] = radius * np.sin(th)
        d, _ = tree.query((cand[:, None, :] + ring[None]).reshape(-1, q.shape[1]))
        return cand[int(np.argmin(d.reshape(len(cand), n_ring).max(axis=1)))]

    rng = np.random.default_rng(0)
    for t in range(12):
        q = rng.normal(size=(int(rng.integers(50, 3000)), 3)) * [0.05, 0.014, 0.03]
        if t % 3 == 0:
            q = np.round(q, 3)  # ties between candidates
        near = np.median(q, axis=0)
        r = 0.0075 * rng.uniform(0.5, 2.0)
        axes = [(0, 1), (0, 2), (1, 2)][t % 3]
        np.testing.assert_array_equal(_reachable_centre(q, near, r, axes, 2000, 120),
                                      exhaustive(q, near, r, axes))
