"""kNN with inverse-distance weights (thesis §4.3): the exact-hit rule, and LSH vs exact search."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import skops.io as sio
from hydra.utils import instantiate
from omegaconf import OmegaConf
from scipy.spatial import cKDTree
from sklearn.utils._param_validation import InvalidParameterError
from sklearn.utils.estimator_checks import parametrize_with_checks

from motorlab.learners.lsh import LSHKNeighborsRegressor

LEARNER_DIR = Path(__file__).resolve().parents[2] / "conf" / "learner"


def _cloud(n: int = 4000, seed: int = 0):
    """Fingertip-like cloud: n points in a curved slab a few cm across (m), 6 targets."""
    rng = np.random.default_rng(seed)
    u = rng.random((n, 6))
    a = 1.2 * u[:, 0] + 0.4 * u[:, 1]
    r = 0.025 + 0.01 * u[:, 2]
    X = np.stack([r * np.cos(a), r * np.sin(a), 0.01 * u[:, 3] + 0.002 * u[:, 4]], axis=1)
    return X, u


def _knn(k: int):
    cfg = OmegaConf.load(LEARNER_DIR / "knn.yaml")
    cfg.n_neighbors = k
    return instantiate(cfg)


def _lsh(k: int, **kw):
    return LSHKNeighborsRegressor(n_neighbors=k, random_state=0, **kw)


def _lsh_wide(k: int):
    """Segments wider than the cloud: every point is a candidate, so the search is exact and
    only the weighting is under test."""
    return _lsh(k, segment_width=1.0)


def _idw_reference(X, Y, Q, k):
    d, i = cKDTree(X).query(Q, k=k)
    d, i = d.reshape(len(Q), k), i.reshape(len(Q), k)
    out = np.empty((len(Q), Y.shape[1]))
    for r in range(len(Q)):
        if d[r, 0] == 0.0:
            out[r] = Y[i[r][d[r] == 0.0]].mean(axis=0)
        else:
            w = 1.0 / d[r]
            out[r] = (w[:, None] * Y[i[r]]).sum(0) / w.sum()
    return out


@pytest.mark.parametrize("make", [_knn, _lsh_wide], ids=["knn", "lsh"])
def test_idw_weights_and_exact_hit(make) -> None:
    X, Y = _cloud(500)
    Q = np.vstack([X[:5], X[10:20] + 1e-4])  # 5 exact hits, 10 near misses
    est = make(4).fit(X, Y)
    P = est.predict(Q)
    np.testing.assert_array_equal(P[:5], Y[:5])  # exact hit -> that neighbour's activation
    np.testing.assert_allclose(P, _idw_reference(X, Y, Q, 4), rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("make", [_knn, _lsh_wide], ids=["knn", "lsh"])
def test_exact_hit_on_duplicated_point_averages_the_duplicates(make) -> None:
    X, Y = _cloud(200)
    X = np.vstack([X, X[:1]])
    Y = np.vstack([Y, np.full((1, 6), 0.5)])
    P = make(3).fit(X, Y).predict(X[:1])
    np.testing.assert_allclose(P[0], (Y[0] + 0.5) / 2)


def test_lsh_agrees_with_exact_knn_on_most_queries() -> None:
    """Thesis m = 20, L = 30 and the default 1 cm segments, at a density like the thesis's
    (6,000 points in ~3 x 3 x 1 cm; neighbours ~1 mm apart)."""
    X, Y = _cloud(6000)
    Xq = _cloud(300, seed=1)[0]
    for k in (1, 4):
        lsh = _lsh(k).fit(X, Y)
        _, i_lsh = lsh.kneighbors(Xq)
        _, i_ex = cKDTree(X).query(Xq, k=k)
        same = (np.sort(i_lsh, 1) == np.sort(i_ex.reshape(len(Xq), k), 1)).all(axis=1)
        assert same.mean() >= 0.95, f"k={k}: LSH found the exact neighbours for {same.mean():.1%}"
    assert np.median(lsh.candidate_counts(Xq)) < len(X) / 10  # and it does prune


def test_lsh_fallback_is_exact() -> None:
    """Segments far narrower than the spacing leave queries without candidates: exact search."""
    X, Y = _cloud(1000)
    Xq = _cloud(50, seed=2)[0]
    lsh = _lsh(5, segment_width=1e-7).fit(X, Y)
    assert (lsh.candidate_counts(Xq) < 5).all()
    d, i = lsh.kneighbors(Xq)
    d_ex, i_ex = cKDTree(X).query(Xq, k=5)
    np.testing.assert_array_equal(i, i_ex)
    np.testing.assert_allclose(d, d_ex, rtol=1e-12)
    np.testing.assert_allclose(lsh.predict(Xq), _knn(5).fit(X, Y).predict(Xq), rtol=1e-12)


def test_lsh_seeded_and_single_output() -> None:
    X, Y = _cloud(800)
    Xq = _cloud(30, seed=3)[0]
    a = _lsh(3).fit(X, Y)
    np.testing.assert_array_equal(a.projections_, _lsh(3).fit(X, Y).projections_)
    assert not np.array_equal(a.projections_,
                              LSHKNeighborsRegressor(random_state=1).fit(X, Y).projections_)
    assert _lsh(3).fit(X, Y[:, 0]).predict(Xq).shape == (30,)


def test_lsh_skops_round_trip_trusts_only_the_class() -> None:
    X, Y = _cloud(500)
    est = _lsh(2).fit(X, Y)
    blob = sio.dumps(est)
    assert sio.get_untrusted_types(data=blob) == ["motorlab.learners.lsh.LSHKNeighborsRegressor"]
    back = sio.loads(blob, trusted=["motorlab.learners.lsh.LSHKNeighborsRegressor"])
    np.testing.assert_array_equal(back.predict(X[:20] + 1e-5), est.predict(X[:20] + 1e-5))


@pytest.mark.parametrize("bad", [dict(n_neighbors=0), dict(segment_width=0.0),
                                 dict(n_tables=0), dict(n_projections=1.5)])
def test_lsh_rejects_bad_parameters(bad) -> None:
    X, Y = _cloud(50)
    with pytest.raises(InvalidParameterError, match=next(iter(bad))):
        LSHKNeighborsRegressor(**bad).fit(X, Y)


def test_lsh_more_neighbours_than_points() -> None:
    X, Y = _cloud(5)
    with pytest.raises(ValueError, match="n_neighbors"):
        _lsh(6).fit(X, Y).predict(X)


@parametrize_with_checks([LSHKNeighborsRegressor(segment_width=1.0, random_state=0)])
def test_lsh_passes_sklearn_estimator_checks(estimator, check) -> None:
    check(estimator)
