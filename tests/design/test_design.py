"""Sample designs and the thesis's test targets (stages/design.py)."""
from __future__ import annotations

import itertools
import time
from pathlib import Path

import numpy as np
import pytest
from omegaconf import OmegaConf
from scipy.spatial.distance import pdist

from motorlab.pipeline.engine.graph import merge_with
from motorlab.stages import design

DESIGN_FILES = sorted((Path(__file__).resolve().parents[2] / "conf" / "design").glob("*.yaml"))


def rng(seed: int = 0) -> np.random.Generator:
    return np.random.default_rng(seed)


def is_latin(X: np.ndarray, lower=0.0, upper=1.0) -> bool:
    """Every column has exactly one point in each of the n equal strata of its axis."""
    n = X.shape[0]
    cells = np.floor((X - lower) / (np.asarray(upper) - lower) * n).astype(int)
    return all(np.array_equal(np.sort(c), np.arange(n)) for c in cells.T)


@pytest.mark.parametrize("path", DESIGN_FILES, ids=lambda p: p.stem)
def test_every_design_option(path: Path) -> None:
    """Each conf/design option, passed as keyword arguments the way the engine does (a stage's
    ``with: ["${design}", …]``: the option's parameters, not its ``_target_``)."""
    node = OmegaConf.to_container(OmegaConf.load(path), resolve=True)
    assert node["_target_"] == "motorlab.stages.design.Design"
    opts = merge_with([node], "train_design")
    assert "_target_" not in opts and opts["kind"] in design.KINDS
    lo, hi = np.array([0.0, 0.1, 0.2, 0.0]), np.array([1.0, 0.5, 0.9, 2.0])
    X = design.sample(**opts, n=81, dim=4, rng=rng(), lower=lo, upper=hi)
    assert X.shape == (81, 4) and X.dtype == np.float64
    assert np.all(X >= lo) and np.all(X <= hi)
    np.testing.assert_array_equal(X, design.sample(**opts, n=81, dim=4, rng=rng(), lower=lo,
                                                   upper=hi))
    if opts["kind"] != "grid":
        assert not np.array_equal(X, design.sample(**opts, n=81, dim=4, rng=rng(1), lower=lo,
                                                   upper=hi))


@pytest.mark.parametrize("kind", design.KINDS)
@pytest.mark.parametrize("n,dim", [(1, 1), (2, 3), (7, 2), (50, 6)])
def test_shapes_and_bounds(kind: str, n: int, dim: int) -> None:
    X = design.sample(kind=kind, n=n, dim=dim, rng=rng())
    assert X.shape == (n, dim) and np.all((X >= 0) & (X <= 1))


def test_grid_is_product_order() -> None:
    X = design.sample(kind="grid", n=24, dim=3, rng=rng(), levels=[3, 2, 4])
    axes = [np.linspace(0, 1, 3), np.linspace(0, 1, 2), np.linspace(0, 1, 4)]
    np.testing.assert_allclose(X, np.array(list(itertools.product(*axes))))
    # default levels: ceil(n^(1/dim)); a perfect power is the full grid
    corners = design.sample(kind="grid", n=8, dim=3, rng=rng())
    np.testing.assert_array_equal(corners, np.array(list(itertools.product([0.0, 1.0], repeat=3))))


def test_grid_subsets_of_a_larger_grid() -> None:
    full = np.array(list(itertools.product(np.linspace(0, 1, 4), repeat=3)))  # ceil(40^(1/3)) = 4
    first = design.sample(kind="grid", n=40, dim=3, rng=rng(), subset="first")
    np.testing.assert_allclose(first, full[:40])
    even = design.sample(kind="grid", n=40, dim=3, rng=rng(), subset="even")
    pos = [int(np.flatnonzero((np.abs(full - row) < 1e-12).all(1))[0]) for row in even]
    assert pos[0] == 0 and pos[-1] == len(full) - 1 and np.all(np.diff(pos) >= 1)


def test_grid_at_thesis_size() -> None:
    X = design.sample(kind="grid", n=39_000, dim=6, rng=rng())
    assert X.shape == (39_000, 6)
    np.testing.assert_allclose(np.unique(X), np.linspace(0, 1, 6))
    assert len(np.unique(X, axis=0)) == 39_000
    step = np.abs(np.diff(X, axis=0)).max(axis=1)  # consecutive rows stay close
    assert np.median(step) <= 0.2 + 1e-12


def test_stratified_has_one_point_per_cell() -> None:
    X = design.sample(kind="stratified", n=64, dim=3, rng=rng())
    cells = np.floor(X * 4).astype(int)
    assert len({tuple(c) for c in cells}) == 64
    Y = design.sample(kind="stratified", n=50, dim=3, rng=rng())  # 50 of the 64 cells
    assert len({tuple(c) for c in np.floor(Y * 4).astype(int)}) == 50


@pytest.mark.parametrize("centered", [False, True])
def test_lhs_kinds_are_latin(centered: bool) -> None:
    for kind in ("lhs", "maximin_lhs"):
        X = design.sample(kind=kind, n=60, dim=5, rng=rng(), centered=centered,
                          lower=-1.0, upper=2.0)
        assert is_latin(X, -1.0, 2.0)


def test_maximin_lhs_spreads_points_more_than_random_lhs() -> None:
    plain = max(pdist(design.sample(kind="lhs", n=120, dim=5, rng=rng(s))).min() for s in range(5))
    best = pdist(design.sample(kind="maximin_lhs", n=120, dim=5, rng=rng())).min()
    assert best > 1.5 * plain


@pytest.mark.parametrize("n,dim", [(350, 7), (500, 6)])
def test_maximin_lhs_at_thesis_sizes_is_fast_and_latin(n: int, dim: int) -> None:
    t0 = time.perf_counter()
    X = design.sample(kind="maximin_lhs", n=n, dim=dim, rng=rng())
    elapsed = time.perf_counter() - t0
    assert is_latin(X)
    assert pdist(X).min() > 2 * pdist(design.sample(kind="lhs", n=n, dim=dim, rng=rng())).min()
    assert elapsed < 15.0  # ~0.5 s on one idle core; generous for loaded CI machines


@pytest.mark.parametrize("kwargs,exc,words", [
    (dict(kind="sobol"), ValueError, ["sobol", "maximin_lhs", "grid"]),
    (dict(n=0), ValueError, ["n", ">= 1"]),
    (dict(n=-3), ValueError, ["n"]),
    (dict(n=2.5), TypeError, ["n", "integer"]),
    (dict(n=True), TypeError, ["n"]),
    (dict(dim=0), ValueError, ["dim"]),
    (dict(rng=0), TypeError, ["Generator"]),
    (dict(lower=1.0, upper=1.0), ValueError, ["upper", "lower"]),
    (dict(lower=[0, 0]), ValueError, ["dim"]),
    (dict(kind="uniform", levels=3), ValueError, ["uniform", "levels"]),
    (dict(kind="grid", levels=[2, 2, 2]), ValueError, ["levels", "8", "n=10"]),
    (dict(kind="grid", levels=[2, 2]), ValueError, ["levels"]),
    (dict(kind="grid", subset="last"), ValueError, ["subset", "even"]),
    (dict(kind="maximin_lhs", n_iter=-1), ValueError, ["n_iter"]),
])
def test_sample_rejects_bad_arguments(kwargs, exc, words) -> None:
    args = dict(kind="grid", n=10, dim=3, rng=rng()) | kwargs
    with pytest.raises(exc) as info:
        design.sample(**args)
    for w in words:
        assert w in str(info.value)


def test_test_targets_match_the_definition() -> None:
    q = rng(5).normal(size=(1000, 3))
    out = design.test_targets(q=q, n=500, rng=rng())
    t, start = out["q"], out["start"]
    assert t.shape == (500, 3) and start.shape == (500,) and start.dtype == np.int64
    assert start.min() >= 0 and start.max() + 3 < len(q)
    assert len(np.unique(start)) == 500  # distinct starts by default
    for target, i in zip(t, start):
        np.testing.assert_allclose(target, (q[i] + q[i + 1] + q[i + 2] + q[i + 3]) / 4)
    again = design.test_targets(q=q, n=500, rng=rng())
    np.testing.assert_array_equal(again["start"], start)


def test_test_targets_edges() -> None:
    q = np.arange(12.0).reshape(6, 2)
    out = design.test_targets(q=q, n=3, rng=rng())  # starts 0, 1, 2: all of them
    assert sorted(out["start"].tolist()) == [0, 1, 2]
    with pytest.raises(ValueError, match="distinct"):
        design.test_targets(q=q, n=4, rng=rng())
    assert design.test_targets(q=q, n=10, rng=rng(), replace=True)["q"].shape == (10, 2)
    with pytest.raises(ValueError, match="NaN"):
        design.test_targets(q=np.full((6, 2), np.nan), n=1, rng=rng())
    with pytest.raises(ValueError, match="2-D"):
        design.test_targets(q=np.zeros(6), n=1, rng=rng())
