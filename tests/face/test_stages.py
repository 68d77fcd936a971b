"""stages/face.py on small inputs: shapes, keys, and the contract's value types."""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from motorlab.learners.kriging import KrigingRegressor
from motorlab.plants.face import FacePlant
from motorlab.stages import face as S
from motorlab.stages.face_search import KohlStoneLocalSearch

PNG = b"\x89PNG"


@pytest.fixture(scope="module")
def setup():
    plant = FacePlant()
    pr = S.pose_range(plant=plant, n_samples=60, rng=np.random.default_rng(0))
    rng = np.random.default_rng(1)
    train = S.forward_data(plant=plant, design=rng.uniform(size=(40, 7)))
    test = S.forward_data(plant=plant, design=S.uniform_activations(n_samples=5, rng=rng))
    return plant, pr, train, test


def test_pose_range_and_data(setup):
    plant, pr, train, test = setup
    assert pr["range"].shape == (163,) and pr["moving"].dtype == bool
    assert pr["n_moving"] == int(pr["moving"].sum()) > 0
    assert train["U"].shape == (40, 7) and train["poses"].shape == (40, 326)
    np.testing.assert_array_equal(train["poses"][3], plant.pose(train["U"][3]).ravel())


def test_forward_and_inverse(setup):
    plant, pr, train, test = setup
    fit = S.fit_forward(train=train, learner=KrigingRegressor(optimizer="manual", theta=2.0))
    assert fit["n_train"] == 40 and fit["build_time_s"] >= 0
    ev = S.evaluate_forward(model=fit, test=test, pose_range=pr, method="manual")
    assert isinstance(ev["table"], pd.DataFrame)
    assert {"method", "avg_pose_error", "max_pose_error"} <= set(ev["table"].columns)
    assert ev["table"]["avg_pose_error"].iloc[0] <= ev["table"]["max_pose_error"].iloc[0]
    inv_learner = KrigingRegressor(optimizer="manual", theta=1.0, theta_mode="shared",
                                   trend="constant",
                                   output_params="per_output", input_scaling="minmax",
                                   clip=(0.0, 1.0))
    inv = S.fit_inverse(train=train, learner=inv_learner, pose_range=pr)
    ei = S.evaluate_inverse(inverse_model=inv, plant=plant, targets=test, pose_range=pr)
    assert {"activation_error", "avg_pose_error", "max_pose_error"} <= set(ei["table"].columns)
    assert np.all((ei["u_hat"] >= 0) & (ei["u_hat"] <= 1))


def test_boundary_cases_and_local_search(setup):
    plant, pr, train, test = setup
    bnd = S.boundary_poses(plant=plant)
    assert bnd["U"].shape == (28, 7) and len(bnd["labels"]) == 28
    assert set(bnd["U"].sum(axis=1)) == {1.0, 2.0}
    assert bnd["labels"][0] == "frontalis_r" and bnd["labels"][7] == "frontalis_r+frontalis_l"
    inv = S.fit_inverse(train=train, pose_range=pr, learner=KrigingRegressor(
        optimizer="manual", theta=1.0, theta_mode="shared", output_params="per_output",
        trend="constant",
        input_scaling="minmax", clip=(0.0, 1.0)))
    ctrl = KohlStoneLocalSearch(max_iter=3)
    for starts in ("random", "kriging"):
        out = S.local_search(plant=plant, targets=bnd, pose_range=pr, rng=np.random.default_rng(2),
                             starts=starts, inverse_model=inv, controller=ctrl, max_cases=2)
        t = out["table"]
        assert len(t) == 2 and (t["iterations"] <= 3).all()
        for col in ("activation_error", "avg_pose_error", "max_pose_error", "iterations",
                    "evaluations", "wall_s", "exact"):
            assert col in t.columns
        assert out["summary"]["n_cases"].iloc[0] == 2
        assert len(out["histories"]["value"][0]) == t["iterations"].iloc[0] + 1
    with pytest.raises(ValueError):
        S.local_search(plant=plant, targets=bnd, pose_range=pr, rng=np.random.default_rng(2),
                       starts="kriging", max_cases=1)
    figs = S.local_search_history_figure(search=out)
    assert figs["fig_local_search"].startswith(PNG)


def test_figures(setup):
    plant, pr, train, test = setup
    figs = S.figures(plant=plant, pose_range=pr)
    assert figs["fig_face_mesh"].startswith(PNG) and figs["fig_moving_points"].startswith(PNG)
    ov = S.pose_overlay_figure(plant=plant, target=test["poses"][0], predicted=test["poses"][1])
    assert ov["fig_pose_overlay"].startswith(PNG)


def test_sharded_local_search_equals_unsharded():
    """local_search_cases on all cases at once == one case per chunk, concatenated (what the
    engine does with ``shard: {input: cases, size: 1}``), also on the coupled face whose
    perturbations are warm-started from the current policy."""
    from motorlab.plants.face.coupled import CoupledFacePlant

    plant = CoupledFacePlant(anchor_levels=1)     # cold starts: no lattice to fill (fast test)
    pr = S.pose_range(plant=plant, n_samples=40, rng=np.random.default_rng(0))
    bnd = S.boundary_poses(plant=plant)
    ctrl = KohlStoneLocalSearch(max_iter=6)
    cases = S.search_cases(targets=bnd, rng=np.random.default_rng(4), starts="random", max_cases=3)
    assert cases.shape == (3, 9) and np.all((cases[:, 2:] >= 0) & (cases[:, 2:] <= 1))
    whole = S.local_search_cases(plant=plant, cases=cases, targets=bnd, pose_range=pr, controller=ctrl)
    parts = [S.local_search_cases(plant=plant, cases=cases[i:i + 1], targets=bnd, pose_range=pr,
                                  controller=ctrl) for i in (2, 0, 1)]      # any order
    merged = {k: np.concatenate([p[k] for p in parts]) for k in whole}
    a = S.local_search_summary(runs=whole, targets=bnd, plant=plant, starts="random")
    b = S.local_search_summary(runs=merged, targets=bnd, plant=plant, starts="random")
    pd.testing.assert_frame_equal(a["table"].drop(columns="wall_s"), b["table"].drop(columns="wall_s"))
    assert a["histories"]["value"] == b["histories"]["value"]
    assert list(a["table"]["case"]) == bnd["labels"][:3]
    assert (a["table"]["iterations"] <= 6).all()
    assert len(a["histories"]["value"][0]) == a["table"]["iterations"].iloc[0] + 1
    with pytest.raises(ValueError, match="cases must have shape"):
        S.local_search_cases(plant=plant, cases=cases[:, :5], targets=bnd, pose_range=pr)
    with pytest.raises(ValueError, match="inverse_model"):
        S.search_cases(targets=bnd, rng=np.random.default_rng(0), starts="kriging")


def test_both_starts_in_one_sharded_stage_equal_two_stages():
    """all_search_cases + one local_search_cases stage sharded per row (the face_inverse
    pipeline's search_runs) gives each start's summary exactly as its own stage does."""
    from motorlab.plants.face.coupled import CoupledFacePlant

    plant = CoupledFacePlant(anchor_levels=1)
    pr = S.pose_range(plant=plant, n_samples=40, rng=np.random.default_rng(0))
    bnd = S.boundary_poses(plant=plant)
    ctrl = KohlStoneLocalSearch(max_iter=4)
    rnd = S.search_cases(targets=bnd, rng=np.random.default_rng(4), starts="random", max_cases=2)
    # a stand-in for the kriging starts: other rows of other targets (the stage only sees rows)
    krg = S.search_cases(targets=bnd, rng=np.random.default_rng(5), starts="random", max_cases=3)
    both = S.all_search_cases(random=rnd, kriging=krg)
    assert both.shape == (5, 10)
    assert list(both[:, 0]) == [1, 0, 1, 0, 1]                # interleaved, kriging first
    np.testing.assert_array_equal(both[both[:, 0] == 0, 1:], rnd)
    np.testing.assert_array_equal(both[both[:, 0] == 1, 1:], krg)
    parts = [S.local_search_cases(plant=plant, cases=both[i:i + 1], targets=bnd, pose_range=pr,
                                  controller=ctrl) for i in (4, 1, 0, 3, 2)]   # any order
    merged = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    for starts, cases in (("random", rnd), ("kriging", krg)):
        alone = S.local_search_cases(plant=plant, cases=cases, targets=bnd, pose_range=pr,
                                     controller=ctrl)
        assert (alone["start"] == -1).all()
        a = S.local_search_summary(runs=alone, targets=bnd, plant=plant, starts=starts)
        b = S.local_search_summary(runs=merged, targets=bnd, plant=plant, starts=starts)
        assert len(b["table"]) == len(cases)
        pd.testing.assert_frame_equal(a["table"].drop(columns="wall_s"),
                                      b["table"].drop(columns="wall_s"))
        pd.testing.assert_frame_equal(a["summary"].drop(columns="wall_s"),
                                      b["summary"].drop(columns="wall_s"))
        assert a["histories"] == b["histories"]
    with pytest.raises(ValueError, match="differ in width"):
        S.all_search_cases(random=rnd, kriging=krg[:, :-1])


def test_sharded_pose_range_equals_pose_range(setup):
    """range_activations → pose_extremes per chunk → range_from_extremes (the face pipelines'
    pose_range, pose_extremes, point_range) = pose_range's numbers bit for bit, whatever the
    chunking."""
    plant, pr, _, _ = setup                     # pr: pose_range(n_samples=60, rng(0))
    U = S.range_activations(n_samples=60, rng=np.random.default_rng(0), n_muscles=7)
    for cuts in ((0, 60), (0, 7, 31, 60), (0, 59, 60)):
        parts = [S.pose_extremes(plant=plant, activations=U[a:b]) for a, b in zip(cuts, cuts[1:])]
        merged = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
        assert merged["low"].shape == (len(cuts) - 1, 326)
        got = S.range_from_extremes(extremes=merged, threshold=pr["threshold"])
        assert got["range"].tobytes() == pr["range"].tobytes()
        np.testing.assert_array_equal(got["moving"], pr["moving"])
        assert (got["n_moving"], got["n_samples"]) == (pr["n_moving"], 60)


def test_face_solves_run_with_one_blas_thread(monkeypatch):
    """The plain face's Newton solves (small banded Cholesky factorisations) run with one BLAS
    thread: with two, OpenBLAS's threads waited on each other whenever the other core was busy
    (regression: this module's fixture took 28-97 s instead of 5 s under pytest-xdist; results
    are bit-identical either way)."""
    from threadpoolctl import threadpool_info

    def blas_threads() -> int:
        return max((i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"), default=1)

    if blas_threads() == 1:
        pytest.skip("BLAS runs one thread here already")
    seen = []
    real = FacePlant._newton
    monkeypatch.setattr(FacePlant, "_newton", lambda self, *a: seen.append(blas_threads()) or real(self, *a))
    FacePlant().pose(np.full(7, 0.3))
    assert seen and set(seen) == {1}, seen
    assert blas_threads() > 1   # restored after the solve
