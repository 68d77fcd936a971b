"""The finger's thesis muscle model (issue 19; plants/finger/muscles_thesis.xml): no activation
state, tension zero up to slack then linear, shifted by activation by the documented amount; same
skeleton as the MuJoCo-muscle finger; workspace within 20 % of it; the `muscles` config group."""
from __future__ import annotations

import re
from pathlib import Path

import mujoco
import numpy as np
import pytest

from motorlab.plants.finger import MODEL_FILES, MUSCLES, THESIS_MUSCLES, Finger
from motorlab.plants.mjcf import resolve_model_path
from tests.plants import test_mjcf as conformance

README = Path(__file__).resolve().parents[2] / "plants" / "finger" / "README.md"


def _model(variant: str, muscles: str) -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(resolve_model_path(MODEL_FILES[variant, muscles])))


def _expected_force(L, V, u, name):
    """MuJoCo actuator force (negative = pull) of the documented thesis model."""
    p = THESIS_MUSCLES[name]
    tension = p["k"] * (L - p["slack"] + p["shift"] * u) + p["damping"] * V
    return -np.clip(tension, 0.0, p["cap"])


def _random_poses(m: mujoco.MjModel, n: int, rng) -> np.ndarray:
    """Joint positions uniform within every finger joint's range (puck joints at 0)."""
    q = np.zeros((n, m.nq))
    for j in range(m.njnt):
        if m.jnt_limited[j]:
            lo, hi = m.jnt_range[j]
            q[:, m.jnt_qposadr[j]] = rng.uniform(lo, hi, n)
    return q


@pytest.mark.parametrize("variant", ["free", "tablet"])
def test_no_activation_state(variant):
    m = _model(variant, "thesis")
    assert m.na == 0
    assert Finger(variant=variant, muscle_model="thesis").mj_model.na == 0
    assert _model(variant, "mujoco").na == 6          # the MuJoCo muscles do have one
    for i in range(m.nu):
        assert int(m.actuator_dyntype[i]) == int(mujoco.mjtDyn.mjDYN_NONE)
        assert int(m.actuator_gaintype[i]) == int(mujoco.mjtGain.mjGAIN_AFFINE)
        assert int(m.actuator_biastype[i]) == int(mujoco.mjtBias.mjBIAS_AFFINE)
        assert m.actuator_forcelimited[i] and m.actuator_forcerange[i, 1] == 0.0  # tension only
        assert tuple(m.actuator_ctrlrange[i]) == (0.0, 1.0)


def test_mjcf_parameters_are_the_documented_ones():
    m = _model("free", "thesis")
    readme = README.read_text()
    for i, name in enumerate(MUSCLES):
        p = THESIS_MUSCLES[name]
        k = -m.actuator_biasprm[i, 1]
        assert m.actuator(i).name == name and m.tendon(m.actuator_trnid[i, 0]).name == name
        assert k == pytest.approx(p["k"], rel=1e-9)
        assert m.actuator_biasprm[i, 0] / k == pytest.approx(p["slack"], rel=1e-7)   # slack
        assert -m.actuator_gainprm[i, 0] / k == pytest.approx(p["shift"], rel=1e-6)  # shift
        assert -m.actuator_biasprm[i, 2] == pytest.approx(p["damping"], rel=1e-9)
        assert -m.actuator_forcerange[i, 0] == pytest.approx(p["cap"])
        assert np.all(m.actuator_gainprm[i, 1:] == 0)                          # gain: constant
        # the README's table row gives the same numbers (mm for lengths)
        row = re.search(rf"^\| `{name}` \|(.*)$", readme, re.M)
        assert row, f"README has no row for {name}"
        cells = row.group(1)
        for v in (f"{p['k']:g}", f"{p['slack'] * 1000:.2f}", f"{p['shift'] * 1000:.2f}",
                  f"{p['damping']:g}", f"{p['cap']:g}"):
            assert v in cells, (name, v, cells)


@pytest.mark.parametrize("variant", ["free", "tablet"])
def test_force_is_zero_below_slack_and_linear_above_at_any_activation(variant):
    """MuJoCo's actuator_force at sampled poses, activations and velocities vs the formula."""
    m = _model(variant, "thesis")
    d = mujoco.MjData(m)
    rng = np.random.default_rng(3)
    Q = _random_poses(m, 400, rng)
    slack = taut = 0
    for row, q in enumerate(Q):
        u = rng.random(m.nu)
        u[rng.random(m.nu) < 0.2] = 0.0                  # some rows: the passive curve (u = 0)
        d.qpos[:] = q
        d.qvel[:] = 0.0 if row % 2 == 0 else rng.normal(0, 0.5, m.nv)
        d.ctrl[:] = u
        mujoco.mj_forward(m, d)
        for i, name in enumerate(MUSCLES):
            L, V, f = d.actuator_length[i], d.actuator_velocity[i], d.actuator_force[i]
            assert f == pytest.approx(_expected_force(L, V, u[i], name), abs=1e-9)
            p = THESIS_MUSCLES[name]
            onset = p["slack"] - p["shift"] * u[i]        # where the curve leaves zero
            if d.qvel.any():
                continue
            if L < onset:
                assert f == 0.0
                slack += 1
            elif f > -p["cap"]:
                assert -f == pytest.approx(p["k"] * (L - onset), rel=1e-9)  # linear, slope k
                taut += 1
    assert slack > 50 and taut > 50, (slack, taut)       # both pieces were sampled


def test_activation_shifts_the_curve_by_the_documented_amount():
    """f(L, u) = f(L + shift·u, 0): the whole curve moves left by shift·u, at every length."""
    m = _model("free", "thesis")
    d = mujoco.MjData(m)
    rng = np.random.default_rng(4)
    for q in _random_poses(m, 60, rng):
        d.qpos[:] = q
        d.qvel[:] = 0.0
        d.ctrl[:] = 0.0
        mujoco.mj_forward(m, d)
        L = d.actuator_length.copy()
        for u in (0.25, 0.5, 1.0):
            d.ctrl[:] = u
            mujoco.mj_forward(m, d)
            for i, name in enumerate(MUSCLES):
                shifted = _expected_force(L[i] + THESIS_MUSCLES[name]["shift"] * u, 0.0, 0.0, name)
                assert d.actuator_force[i] == pytest.approx(shifted, abs=1e-9)
    # the onset (slack length) at full activation is slack − shift: measured by bisection on the
    # tendon length along the DI's abduction (the DI is the only muscle on mcp_abd alone)
    i = MUSCLES.index("DI")
    p = THESIS_MUSCLES["DI"]
    for u in (0.0, 0.1):
        d.ctrl[:] = 0.0
        d.ctrl[i] = u
        lo, hi = -np.deg2rad(15), np.deg2rad(15)
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            d.qpos[:] = 0.0
            d.qpos[0] = mid
            mujoco.mj_forward(m, d)
            # abduction shortens the DI: pulling means the tendon is longer than the onset
            lo, hi = (mid, hi) if d.actuator_force[i] < 0 else (lo, mid)
        d.qpos[0] = 0.5 * (lo + hi)
        mujoco.mj_forward(m, d)
        assert d.actuator_length[i] == pytest.approx(p["slack"] - p["shift"] * u, abs=1e-8)


def test_same_bones_joints_tendons_and_site_only_actuators_differ():
    for variant in ("free", "tablet"):
        a, b = _model(variant, "mujoco"), _model(variant, "thesis")
        assert (a.nbody, a.njnt, a.ntendon, a.nsite, a.nu, a.nkey) == \
               (b.nbody, b.njnt, b.ntendon, b.nsite, b.nu, b.nkey)
        for name in dir(a):
            if name.startswith(("actuator_", "_", "name", "nna", "na", "text", "tex")):
                continue
            x = getattr(a, name, None)
            if isinstance(x, np.ndarray) and not name.startswith("key_act"):
                assert np.array_equal(x, getattr(b, name), equal_nan=True), name
        assert [b.actuator(i).name for i in range(b.nu)] == list(MUSCLES)
        assert b.site("fingertip").id == a.site("fingertip").id


def test_workspace_covers_the_mujoco_fingers_within_20_percent():
    U = np.random.default_rng(1).random((300, 6))
    ext = {}
    for mm in ("mujoco", "thesis"):
        eq, states = Finger(muscle_model=mm).settle_states(U)
        assert eq.converged.all()
        ext[mm] = np.percentile(eq.q, 95, axis=0) - np.percentile(eq.q, 5, axis=0)
    ratio = ext["thesis"] / ext["mujoco"]
    assert np.all(np.abs(ratio - 1) < 0.2), ratio


def test_thesis_muscles_settle_fast_without_activation_lag():
    U = np.random.default_rng(2).random((100, 6))
    mj = Finger().settle_batch(U)
    th = Finger(muscle_model="thesis").settle_batch(U)
    assert th.converged.all()
    assert np.median(th.steps) < np.median(mj.steps)   # no 10 / 40 ms activation to wait for


# -- the conformance suite of the generic MuJoCo plant, on both thesis-muscle files -------------
@pytest.fixture(scope="module", params=["free", "tablet"])
def plant(request):
    return conformance.MjcfPlant(model=MODEL_FILES[request.param, "thesis"], site="fingertip",
                                 keyframe="home")


test_protocol = conformance.test_protocol
test_steps_without_warnings = conformance.test_steps_without_warnings
test_state_roundtrip_is_exact = conformance.test_state_roundtrip_is_exact
test_settled_state_is_an_equilibrium = conformance.test_settled_state_is_an_equilibrium
test_settle_does_not_touch_current_state = conformance.test_settle_does_not_touch_current_state


# -- the `muscles` config group -------------------------------------------------------------------
def _compose(overrides):
    from motorlab.pipeline.cli.app import compose, to_plain

    return to_plain(compose(overrides))


@pytest.mark.parametrize("experiment,variant", [("table_5_2", "free"), ("table_5_1", "tablet"),
                                                ("table_4_1", "free")])
def test_muscles_group_switches_the_finger(experiment, variant, tmp_path, monkeypatch):
    from motorlab.pipeline.cli.app import build, instantiate

    monkeypatch.setenv("MOTORLAB_STORE", str(tmp_path))
    base = _compose([f"experiment={experiment}"])
    assert "muscle_model" not in base["plant"]       # default: the Finger's default (mujoco)
    cfg = _compose([f"experiment={experiment}", "muscles=thesis"])
    assert cfg["plant"]["muscle_model"] == "thesis" and cfg["plant"]["variant"] == variant
    assert _compose([f"experiment={experiment}", "muscles=mujoco"]) == base
    p = instantiate(cfg["plant"])
    assert p.muscle_model == "thesis" and p.mj_model.na == 0
    assert p.model_path_.name == Path(MODEL_FILES[variant, "thesis"]).name
    g0, e0, t0 = build(base, [f"experiment={experiment}"])
    g1, e1, t1 = build(cfg, [f"experiment={experiment}", "muscles=thesis"])
    sims = [n for n in g0.needed(t0) if n.endswith("train_data") or n.startswith("track")]
    assert sims and all(e0.key(n) != e1.key(n) for n in sims)   # cache keys differ


def test_muscles_override_on_an_experiment_without_a_finger_is_refused(tmp_path, monkeypatch,
                                                                        capsys):
    from motorlab.pipeline.cli.main import main

    monkeypatch.setenv("MOTORLAB_STORE", str(tmp_path / "store"))
    monkeypatch.chdir(tmp_path)
    for exp in ("table_3_1", "toy"):
        assert main(["run", f"experiment={exp}", "muscles=thesis"]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1, err
        assert "muscles: the config group 'muscles' is not read by any stage" in err[0], err[0]
        assert "table_5_2" in err[0], err[0]   # names the experiments that read it
    assert not (tmp_path / "store").exists() or not any((tmp_path / "store").rglob("*.npy"))
    with pytest.raises(ValueError, match=r"muscle_model.*must be a str among.*'mujoco'.*Got 'hill'"):
        from motorlab.pipeline.cli.app import build

        build(_compose(["experiment=table_5_2", "+plant.muscle_model=hill"]), [])


def test_thesis_composite_switches_finger_parts_only(tmp_path, monkeypatch):
    """`experiment=thesis muscles=thesis`: every finger part switches, the face parts' keys stay."""
    from motorlab.pipeline.cli.app import build

    monkeypatch.setenv("MOTORLAB_STORE", str(tmp_path))
    ov0 = ["experiment=thesis", "scale=quick"]
    ov1 = ov0 + ["muscles=thesis"]
    g0, e0, t0 = build(_compose(ov0), ov0)
    g1, e1, t1 = build(_compose(ov1), ov1)
    names = g0.needed(t0)
    assert names == g1.needed(t1)
    face = [n for n in names if n.startswith("table_3_")]
    finger = [n for n in names if n.startswith(("table_4_", "table_5_")) and n.endswith("/train_data")]
    assert face and finger
    assert all(e0.key(n) == e1.key(n) for n in face)
    assert all(e0.key(n) != e1.key(n) for n in finger)
