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
"""
from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

__all__ = ["IDWInterpolator", "gains_features"]

_sum = np.add.reduce  # ndarray.sum without the Python-level wrapper (same reduction)
try:  # np.einsum's C implementation (np.einsum without `optimize` calls exactly this)
    from numpy._core.multiarray import c_einsum as _einsum
except ImportError:  # pragma: no cover - other numpy layouts
    _einsum = np.einsum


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
        return self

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
        X = self.X_
        if len(X) > self.brute_max:
            i, w = self.query(x)
            return (w @ self._Yflat[i]).reshape(self._yshape)
        diff = X - x
        d2 = _einsum("ij,ij->i", diff, diff)
        k = self.k_
        if k == 1:  # the nearest sample's value (weight exactly 1 either way)
            return self._Yflat[d2.argmin()].reshape(self._yshape).copy()
        i = d2.argpartition(k - 1)[:k] if k < len(d2) else self._all
        d = np.sqrt(d2[i])
        j = d.argmin()
        if d[j] <= self.exact_tol:
            return self._Yflat[i[j]].reshape(self._yshape).copy()
        w = 1.0 / d
        w /= _sum(w)
        out = w @ self._Yflat[i]
        return out if self.Y_.ndim == 2 else out.reshape(self._yshape)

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
