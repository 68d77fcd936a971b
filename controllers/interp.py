"""Inverse-distance-weighted k-nearest-neighbour interpolation over an exact k-d tree.

Used for the controller's lookup tables (thesis §5.2, §5.4, §5.5):

* AVM table — k = 3 neighbours by position q (m);
* gains table — k = 30 neighbours in position-velocity space, features ``[q, q̇·Δt/2]``: the
  thesis's own common scale (§5.1.1: a body accelerated for Δt moves Δt/2 times its velocity
  change), so both halves of the feature vector are in metres;
* equilibrium lookup for the passive term — 1-NN by position.

Weights are ``1/dist``; an exact hit (distance ≤ ``exact_tol``) returns that sample's value.
Single-point queries on small tables (n ≤ ``brute_max``) use an exact brute-force search
(faster than the tree's call overhead there); larger tables use scipy's cKDTree. Both are exact.

:meth:`IDWInterpolator.predict_one` (the controller's per-step lookup) computes exactly what
that description gives — the same neighbours in the same order, the same weights, bit for
bit — in fewer and cheaper numpy calls:

* brute force, k < 8: the weights are formed in Python floats (the same correctly rounded
  √ and /, and the left-to-right sum numpy uses below 8 terms);
* tree, k > 1: a screened brute force returns the tree's answer (same neighbours, same
  order, same distances) — all squared distances in one C call (scipy's
  ``cdist_sqeuclidean``: the tree's sequential sum of squared differences, checked against
  the tree when the table is fitted), an upper bound on the k-th of them (the k-th smallest
  over every 8th sample: k distinct samples lie within it), and a sort of only the samples
  inside that bound. Whenever the answer could depend on tie-breaking or on rounding in the
  tree's pruning (two of the k + 1 smallest squared distances equal, or the k-th and
  (k+1)-th within a relative 1e-9) the tree itself answers.
"""
from __future__ import annotations

import math
from operator import eq as _eq

import numpy as np
from scipy.spatial import cKDTree

__all__ = ["IDWInterpolator", "gains_features"]

_sum = np.add.reduce  # ndarray.sum without the Python-level wrapper (same reduction)
_sqrt = math.sqrt  # correctly rounded, as np.sqrt
_dot = np.dot  # w @ Y for (k,)·(k, q): the same BLAS gemv call as @, less overhead
try:  # np.einsum's C implementation (np.einsum without `optimize` calls exactly this)
    from numpy._core.multiarray import c_einsum as _einsum
except ImportError:  # pragma: no cover - other numpy layouts
    _einsum = np.einsum
try:  # squared Euclidean distances in one C call (scipy.spatial.distance.cdist's kernel)
    from scipy.spatial._distance_pybind import cdist_sqeuclidean as _cdist_sq
except ImportError:  # pragma: no cover - other scipy layouts: the tree answers
    _cdist_sq = None
_SCREEN_STRIDE = 8  # the k-th smallest over every 8th sample bounds the k-th smallest overall
_NEAR_TIE = 1e-9  # relative gap between the k-th and (k+1)-th below which the tree answers


def gains_features(q: np.ndarray, qd: np.ndarray, dt: float) -> np.ndarray:
    """Position-velocity features ``[q, q̇·Δt/2]`` (… , 2d) used to look up the gains table."""
    return np.concatenate([np.asarray(q, float), np.asarray(qd, float) * (dt / 2.0)], axis=-1)


class IDWInterpolator:
    """k-NN inverse-distance-weighted mean of tabulated values.

    Parameters
    ----------
    k : int — neighbours (clamped to the table size).
    exact_tol : float — distances at or below this count as an exact hit.

    Attributes (after :meth:`fit`)
    ------------------------------
    X_ : (n, p) sample locations; Y_ : (n, ...) values; tree_ : cKDTree.
    """

    def __init__(self, *, k: int = 3, exact_tol: float = 1e-12, brute_max: int = 512):
        if int(k) < 1:
            raise ValueError(f"k must be a positive integer, got {k!r}")
        self.k = int(k)
        self.exact_tol = exact_tol
        self.brute_max = brute_max

    def fit(self, X: np.ndarray, Y: np.ndarray) -> "IDWInterpolator":
        X = np.asarray(X, dtype=float)
        Y = np.asarray(Y, dtype=float)
        if X.ndim != 2 or len(X) == 0 or len(X) != len(Y):
            raise ValueError(f"need X (n, p) and Y (n, ...) with n ≥ 1, got {X.shape}, {Y.shape}")
        if not (np.all(np.isfinite(X)) and np.all(np.isfinite(Y))):
            raise ValueError("interpolation table contains non-finite values")
        self.X_ = X
        self.Y_ = Y
        self._Yflat = Y.reshape(len(Y), -1)
        self._yshape = Y.shape[1:]
        self._all = np.arange(len(X))
        self.k_ = min(self.k, len(X))
        self.tree_ = cKDTree(X)
        # predict_one's constants (see the module docstring): which search, whether the
        # screened search reproduces the tree on this table, whether the value needs a reshape
        n = len(X)
        k = self.k_
        self._use_tree = n > self.brute_max
        self._flat_y = Y.ndim == 2
        self._one = np.ones(1)
        self._screen = (self._use_tree and 1 < k and k * _SCREEN_STRIDE < n
                        and _cdist_sq is not None)
        if self._screen:
            self._screen = self._screen_agrees()
        return self

    def _probes(self) -> np.ndarray:
        """Points to check the fast forms on: samples spread over the table, midpoints
        between pairs of them, and points just off samples."""
        X = self.X_
        idx = np.linspace(0, len(X) - 1, 12).astype(int)
        near = X[idx] + 1e-7 * (X.max(axis=0) - X.min(axis=0) + 1.0)
        return np.concatenate([X[idx], 0.5 * (X[idx] + X[idx[::-1]]), near])

    def _screen_agrees(self) -> bool:
        """Whether the screened search returns the tree's answer, bit for bit, on probes: it
        relies on ``cdist_sqeuclidean`` summing the squared differences in the tree's order,
        which this checks."""
        k = self.k_
        for x in self._probes():
            got = self._screened(x)
            if got is None:
                continue
            d_ref, i_ref = self.tree_.query(x, k)
            if not (np.array_equal(got[0], d_ref) and np.array_equal(got[1], i_ref)):
                return False
        return True

    def _screened(self, x: np.ndarray):
        """(d, i) as ``tree_.query(x, k_)`` returns them (k_ > 1), by the screened brute force
        of the module docstring; None where the tree must answer (ties or near-ties)."""
        k = self.k_
        s = _cdist_sq(x.reshape(1, -1), self.X_)[0]
        sub = s[::_SCREEN_STRIDE].copy()
        sub.partition(k - 1)
        bound = sub[k - 1]  # the k-th smallest of a subset: ≥ the k-th smallest of s
        cand = (s <= bound).nonzero()[0]  # ≥ k samples; all others are farther than bound
        if len(cand) <= k:  # the (k+1)-th lies outside: its gap to the k-th is unknown
            return None
        sc = s[cand]
        order = sc.argsort()
        sorted_d2 = sc[order[:k + 1]]
        ds = sorted_d2.tolist()
        kth, nxt = ds[k - 1], ds[k]
        if nxt - kth <= _NEAR_TIE * nxt or any(map(_eq, ds, ds[1:])):
            return None
        return np.sqrt(sorted_d2[:k]), cand[order[:k]]

    def query(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Indices (k,) and weights (k,) summing to 1 for one point x (p,)."""
        x = np.asarray(x, dtype=float)
        k = self.k_
        if len(self.X_) <= self.brute_max:
            diff = self.X_ - x
            d2 = np.einsum("ij,ij->i", diff, diff)
            if k == 1:
                i = np.array([int(np.argmin(d2))])
            elif k < len(d2):
                i = np.argpartition(d2, k - 1)[:k]
            else:
                i = np.arange(len(d2))
            d = np.sqrt(d2[i])
        else:
            d, i = self.tree_.query(x, k=k)
            if k == 1:
                d, i = np.array([d]), np.array([i])
        j = int(np.argmin(d))
        if d[j] <= self.exact_tol:
            return i[j:j + 1], np.ones(1)
        w = 1.0 / d
        return i, w / w.sum()

    def predict_one(self, x: np.ndarray) -> np.ndarray:
        """Interpolated value at one point x (p,) → shape Y.shape[1:].

        Same arithmetic as ``query`` followed by the weighted mean (so the same values), in
        fewer numpy calls: this is the controller's per-step lookup.
        """
        if x.__class__ is not np.ndarray or x.dtype != np.float64:
            x = np.asarray(x, dtype=float)
        k = self.k_
        if self._use_tree:
            if k == 1:
                i, w = self.query(x)
                return (w @ self._Yflat[i]).reshape(self._yshape)
            # query() inlined: the tree returns the k distances sorted ascending, so its
            # argmin (the first minimum) is entry 0
            if not self._screen or (di := self._screened(x)) is None:
                d, i = self.tree_.query(x, k)
            else:
                d, i = di
            if d[0] <= self.exact_tol:  # exact hit: query()'s (i[j:j+1], ones(1)), as before
                return (self._one @ self._Yflat[i[0:1]]).reshape(self._yshape)
            w = 1.0 / d
            w /= _sum(w)  # = w / w.sum()
            out = _dot(w, self._Yflat.take(i, 0))
            return out if self._flat_y else out.reshape(self._yshape)
        diff = self.X_ - x
        d2 = _einsum("ij,ij->i", diff, diff)
        if k == 1:  # the nearest sample's value (weight exactly 1 either way)
            return self._Yflat[d2.argmin()].reshape(self._yshape).copy()
        i = d2.argpartition(k - 1)[:k] if k < len(d2) else self._all
        if k < 8:
            # d = √d2, w = 1/d, w /= Σw in Python floats: √ and / are correctly rounded in
            # both, and numpy sums fewer than 8 terms left to right (its pairwise summation
            # starts with blocks of 8), as the loop below: the same weights bit for bit
            d = [_sqrt(s) for s in d2[i].tolist()]
            dmin = min(d)
            if dmin <= self.exact_tol:  # d.argmin() = the first minimum
                return self._Yflat[i[d.index(dmin)]].reshape(self._yshape).copy()
            w = [1.0 / di for di in d]
            tot = 0.0
            for wi in w:
                tot += wi
            out = _dot(np.array([wi / tot for wi in w]), self._Yflat.take(i, 0))
            return out if self._flat_y else out.reshape(self._yshape)
        d = np.sqrt(d2[i])
        dl = d.tolist()
        dmin = min(dl)
        if dmin <= self.exact_tol:  # d.argmin() = the first minimum
            return self._Yflat[i[dl.index(dmin)]].reshape(self._yshape).copy()
        w = 1.0 / d
        w /= _sum(w)
        out = _dot(w, self._Yflat.take(i, 0))
        return out if self._flat_y else out.reshape(self._yshape)

    def predict(self, X: np.ndarray) -> np.ndarray:
        """Interpolated values at points X (n, p) → (n, ...)."""
        X = np.atleast_2d(np.asarray(X, dtype=float))
        d, idx = self.tree_.query(X, k=self.k_)
        d = d.reshape(len(X), -1)
        idx = idx.reshape(len(X), -1)
        exact = d[:, 0] <= self.exact_tol
        with np.errstate(divide="ignore"):
            w = 1.0 / d
        w[exact] = 0.0
        w[exact, 0] = 1.0
        w /= w.sum(axis=1, keepdims=True)
        out = np.einsum("nk,nkj->nj", w, self._Yflat[idx])
        return out.reshape((len(X),) + self.Y_.shape[1:])
