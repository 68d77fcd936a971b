"""k nearest neighbours over locality-sensitive hashing (thesis §4.3), as a scikit-learn regressor.

Hash family (Datar et al. 2004, "p-stable" LSH; the thesis's "random 1-D line partitioned into
uniform segments"): ``h(x) = floor((a · x + b) / w)`` with ``a ~ N(0, I_d)``, ``b ~ U[0, w)``.
A table key concatenates ``m`` such functions, ``g_j(x) = (h_1j(x), …, h_mj(x))``; ``L`` tables.
A query's candidates are the union of the training points in its ``L`` buckets; exact Euclidean
distances among the candidates give its ``k`` nearest, and the prediction is their
inverse-distance-weighted mean of the targets. Exact hit: if a query coincides with training
points (distance 0), the prediction is the mean of those points' targets only (for one such
point, the thesis's rule "û = u_nn^(1)"; the same rule as scikit-learn's
``KNeighborsRegressor(weights="distance")``).

Fallback: a query with fewer than ``k`` distinct candidates is answered by exact brute-force
search over the whole training set, so ``predict`` always uses ``k`` neighbours (never an empty
answer); :meth:`LSHKNeighborsRegressor.candidate_counts` tells how often that happens.

Choosing ``segment_width`` (w, same units as X -- metres for a fingertip): a pair at distance
``r`` shares one function's segment with probability ``p(r/w)`` ≈ ``1 - 0.8 r / w`` for
``r << w``, and a bucket with probability ``p^m``. With ``m = 20``, ``L = 30``, ``w = 1 cm``
finds a neighbour 1 mm away in at least one table with probability ≈ 0.998, one 3 mm away with
probability ≈ 0.1. Measured on 39,000 synthetic fingertip positions spanning ~10 cm (neighbours
~0.5 mm apart): ~100 distinct candidates per query, the exact neighbours for >98% of queries at
k <= 4 but ~57% at k = 34; ``w = 2 cm`` gives >96% at k = 34 with ~570 candidates.

Fitted state is plain arrays (``projections_``, ``offsets_``, ``salts_``, ``keys_``, ``order_``,
``X_fit_``, ``y_fit_``), so skops stores it without pickling custom objects.
"""
from __future__ import annotations

from numbers import Integral, Real

import numpy as np
from sklearn.base import BaseEstimator, RegressorMixin, _fit_context
from sklearn.utils import check_random_state
from sklearn.utils.validation import check_is_fitted, validate_data

from motorlab._sklearn import Interval

#: Candidate pairs handled at once in a query (bounds the temporary memory to ~100 MB).
_PAIR_BUDGET = 2_000_000


def _idw_mean(dist: np.ndarray, ind: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Inverse-distance-weighted mean of ``y[ind]`` per row; rows with a zero distance use only
    the zero-distance neighbours (equally weighted). dist, ind: (nq, k); y: (N, n_out)."""
    with np.errstate(divide="ignore"):
        w = 1.0 / dist
    hit = np.isinf(w)
    rows = hit.any(axis=1)
    w[rows] = hit[rows]
    return np.einsum("qk,qko->qo", w, y[ind]) / w.sum(axis=1, keepdims=True)


class LSHKNeighborsRegressor(RegressorMixin, BaseEstimator):
    """k-NN regression with inverse-distance weights, neighbours found by LSH (module docstring).

    Parameters
    ----------
    n_neighbors : int >= 1 -- k (thesis: 1, 4, …, 34).
    n_projections : int >= 1 -- m, hash functions concatenated per table (thesis: 20).
    n_tables : int >= 1 -- L, hash tables (thesis: 30).
    segment_width : float > 0 -- w, segment length on each projection line, in the units of X.
    random_state : int, RandomState or None -- draws the projections and offsets.

    Attributes
    ----------
    projections_ : (L, m, d) float -- the lines ``a``.
    offsets_ : (L, m) float -- the offsets ``b`` in [0, w).
    salts_ : (L, m) uint64 -- odd multipliers folding a table's m segment indices into one key.
    keys_ : (L, N) uint64 -- each table's bucket keys of the training points, sorted.
    order_ : (L, N) int64 -- training-point index of each entry of ``keys_``.
    X_fit_ : (N, d) float, y_fit_ : (N,) or (N, n_out) float -- the training data.
    n_features_in_ : int
    """

    _parameter_constraints: dict = {
        "n_neighbors": [Interval(Integral, 1, None, closed="left")],
        "n_projections": [Interval(Integral, 1, None, closed="left")],
        "n_tables": [Interval(Integral, 1, None, closed="left")],
        "segment_width": [Interval(Real, 0, None, closed="neither")],
        "random_state": ["random_state"],
    }

    def __init__(self, *, n_neighbors: int = 1, n_projections: int = 20, n_tables: int = 30,
                 segment_width: float = 0.01, random_state=None):
        self.n_neighbors = n_neighbors
        self.n_projections = n_projections
        self.n_tables = n_tables
        self.segment_width = segment_width
        self.random_state = random_state

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.target_tags.multi_output = True
        return tags

    # -- hashing -----------------------------------------------------------------------------------
    def _keys(self, X: np.ndarray, table: int) -> np.ndarray:
        """Bucket keys (n,) uint64 of the rows of X in one table."""
        seg = np.floor((X @ self.projections_[table].T + self.offsets_[table])
                       / self.segment_width).astype(np.int64)
        # a random linear form mod 2^64: distinct segment tuples collide with prob ~2^-63, and a
        # collision only adds candidates (distances are exact), never loses one
        return (seg.view(np.uint64) * self.salts_[table]).sum(axis=1, dtype=np.uint64)

    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, X, y):
        """Build the L hash tables over X (N, d) with targets y (N,) or (N, n_out). Returns self."""
        X, y = validate_data(self, X, y, multi_output=True, y_numeric=True, dtype=np.float64)
        rng = check_random_state(self.random_state)
        L, m, d = self.n_tables, self.n_projections, X.shape[1]
        self.projections_ = rng.standard_normal((L, m, d))
        self.offsets_ = rng.uniform(0.0, self.segment_width, size=(L, m))
        self.salts_ = (rng.randint(0, 2**63 - 1, size=(L, m), dtype=np.int64).view(np.uint64)
                       * np.uint64(2) + np.uint64(1))
        keys = np.empty((L, X.shape[0]), dtype=np.uint64)
        order = np.empty((L, X.shape[0]), dtype=np.int64)
        for j in range(L):
            k = self._keys(X, j)
            order[j] = np.argsort(k, kind="stable")
            keys[j] = k[order[j]]
        self.keys_, self.order_ = keys, order
        self.X_fit_ = X
        self.y_fit_ = np.asarray(y, dtype=np.float64)
        return self

    # -- queries -----------------------------------------------------------------------------------
    def _buckets(self, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Start and end positions (nq, L) of each query's bucket in each sorted table."""
        L, m, d = self.projections_.shape
        lo = np.empty((Q.shape[0], L), dtype=np.int64)
        hi = np.empty_like(lo)
        # all tables' keys at once (same arithmetic as _keys, one matmul for the batch)
        seg = np.floor((Q @ self.projections_.reshape(L * m, d).T + self.offsets_.ravel())
                       / self.segment_width).astype(np.int64).reshape(-1, L, m)
        keys = (seg.view(np.uint64) * self.salts_).sum(axis=2, dtype=np.uint64)
        for j in range(L):
            lo[:, j] = np.searchsorted(self.keys_[j], keys[:, j], side="left")
            hi[:, j] = np.searchsorted(self.keys_[j], keys[:, j], side="right")
        return lo, hi

    def _candidates(self, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Distinct (query row, training index) pairs of the union of each query's buckets,
        sorted by query then training index."""
        nq, L = lo.shape
        counts = (hi - lo).ravel()
        total = int(counts.sum())
        seg = np.repeat(np.arange(nq * L), counts)
        within = np.arange(total) - np.repeat(np.cumsum(counts) - counts, counts)
        pos = lo.ravel()[seg] + within
        cand = self.order_[seg % L, pos]
        n_fit = self.X_fit_.shape[0]
        pair = np.sort((seg // L) * n_fit + cand)
        if pair.size:
            pair = pair[np.concatenate([[True], pair[1:] != pair[:-1]])]
        return pair // n_fit, pair % n_fit

    def _brute(self, Q: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
        """Exact k nearest (distances, indices) of the rows of Q, by brute force."""
        X = self.X_fit_
        x2 = (X**2).sum(axis=1)
        dist = np.empty((Q.shape[0], k))
        ind = np.empty((Q.shape[0], k), dtype=np.int64)
        step = max(1, _PAIR_BUDGET // max(1, X.shape[0]))
        for s in range(0, Q.shape[0], step):
            q = Q[s:s + step]
            d2 = np.maximum(x2[None, :] - 2.0 * q @ X.T + (q**2).sum(axis=1)[:, None], 0.0)
            part = np.argpartition(d2, k - 1, axis=1)[:, :k] if k < X.shape[0] else \
                np.broadcast_to(np.arange(X.shape[0]), d2.shape)
            # exact distances of the chosen few (the expansion above loses digits near 0)
            dd = np.sqrt(((X[part] - q[:, None, :]) ** 2).sum(axis=2))
            o = np.argsort(dd, axis=1, kind="stable")
            dist[s:s + step] = np.take_along_axis(dd, o, axis=1)
            ind[s:s + step] = np.take_along_axis(part, o, axis=1)
        return dist, ind

    def _query(self, Q: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        nq = Q.shape[0]
        lo, hi = self._buckets(Q)
        dist = np.empty((nq, k))
        ind = np.empty((nq, k), dtype=np.int64)
        n_cand = np.zeros(nq, dtype=np.int64)
        # split the queries so that no chunk gathers more than _PAIR_BUDGET bucket entries
        per_q = (hi - lo).sum(axis=1)
        cuts = np.searchsorted(np.cumsum(per_q), np.arange(1, 1 + per_q.sum() // _PAIR_BUDGET)
                               * _PAIR_BUDGET)
        bounds = np.unique(np.concatenate([[0], cuts, [nq]]))
        for a, b in zip(bounds[:-1], bounds[1:]):
            qi, ci = self._candidates(lo[a:b], hi[a:b])
            d = np.sqrt(((self.X_fit_[ci] - Q[a:b][qi]) ** 2).sum(axis=1))
            o = np.lexsort((d, qi))
            qi, ci, d = qi[o], ci[o], d[o]
            cnt = np.bincount(qi, minlength=b - a)
            n_cand[a:b] = cnt
            first = np.cumsum(cnt) - cnt
            ok = np.flatnonzero(cnt >= k)
            take = first[ok, None] + np.arange(k)
            dist[a + ok], ind[a + ok] = d[take], ci[take]
        short = np.flatnonzero(n_cand < k)
        if short.size:
            dist[short], ind[short] = self._brute(Q[short], k)
        return dist, ind, n_cand

    def _validated(self, X) -> np.ndarray:
        check_is_fitted(self)
        return validate_data(self, X, reset=False, dtype=np.float64)

    def kneighbors(self, X, n_neighbors: int | None = None,
                   return_distance: bool = True):
        """k nearest training points of each row of X (nq, d), closest first.

        Returns ``(dist, ind)``, both (nq, k) -- distances in X's units, row indices into the
        training set -- or ``ind`` alone when ``return_distance`` is False.
        """
        Q = self._validated(X)
        k = self.n_neighbors if n_neighbors is None else int(n_neighbors)
        if not 1 <= k <= self.X_fit_.shape[0]:
            raise ValueError(f"n_neighbors must be in [1, {self.X_fit_.shape[0]}] (training "
                             f"points), got {k}")
        dist, ind, _ = self._query(Q, k)
        return (dist, ind) if return_distance else ind

    def candidate_counts(self, X) -> np.ndarray:
        """Distinct LSH candidates (nq,) int of each query (fewer than k -> brute-force fallback)."""
        Q = self._validated(X)
        return self._query(Q, 1)[2]

    def predict(self, X) -> np.ndarray:
        """IDW mean of the targets of the k nearest (exact hit -> that point's target).

        X : (nq, d) float. Returns (nq,) or (nq, n_out) float, like the training targets.
        """
        Q = self._validated(X)
        k = self.n_neighbors
        if k > self.X_fit_.shape[0]:
            raise ValueError(f"n_neighbors={k} exceeds the {self.X_fit_.shape[0]} training points")
        dist, ind, _ = self._query(Q, k)
        y = self.y_fit_ if self.y_fit_.ndim == 2 else self.y_fit_[:, None]
        pred = _idw_mean(dist, ind, y)
        return pred if self.y_fit_.ndim == 2 else pred[:, 0]


__all__ = ["LSHKNeighborsRegressor"]
