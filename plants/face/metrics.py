"""Pose and activation error metrics of thesis §3.2.1 (eqs. 3.8–3.10).

Poses are (163, 2) arrays (or flattened (326,) in (x0, y0, x1, y1, …) order; both accepted).
"""
from __future__ import annotations

import numpy as np

MOVING_THRESHOLD = 0.05


def _as_points(P: np.ndarray) -> np.ndarray:
    P = np.asarray(P, dtype=float)
    if P.shape[-1] != 2:
        P = P.reshape(*P.shape[:-1], -1, 2)
    return P


def point_range(poses: np.ndarray) -> np.ndarray:
    """Per-point range r(p_i) (163,) from sampled poses (n, 163, 2) or (n, 326).

    r(p_i) = ‖(max x_i − min x_i, max y_i − min y_i)‖₂ over the samples (thesis §3.2.1): the
    diagonal of the point's axis-aligned bounding box.
    """
    P = _as_points(poses)
    ext = P.max(axis=0) - P.min(axis=0)
    return np.linalg.norm(ext, axis=-1)


def moving_mask(r: np.ndarray, threshold: float = MOVING_THRESHOLD) -> np.ndarray:
    """Points whose range exceeds the threshold (thesis: r(p_i) > 0.05 → 49 of 163)."""
    return np.asarray(r) > threshold


def relative_point_errors(P_hat: np.ndarray, P: np.ndarray, r: np.ndarray,
                          mask: np.ndarray | None = None) -> np.ndarray:
    """‖P̂_i − P_i‖ / r(p_i) over the moving points, shape (..., n_moving)."""
    r = np.asarray(r, float)
    mask = moving_mask(r) if mask is None else np.asarray(mask, bool)
    d = np.linalg.norm(_as_points(P_hat) - _as_points(P), axis=-1)
    return d[..., mask] / r[mask]


def pose_errors(P_hat: np.ndarray, P: np.ndarray, r: np.ndarray,
                mask: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(average, maximum) relative per-point pose error, eqs. 3.9 and 3.10 (per pose)."""
    e = relative_point_errors(P_hat, P, r, mask)
    return e.mean(axis=-1), e.max(axis=-1)


def activation_error(u_hat: np.ndarray, u_true: np.ndarray) -> np.ndarray:
    """‖û − u‖₂ / ‖u‖₂ (eq. 3.8), over the last axis."""
    u_hat, u_true = np.asarray(u_hat, float), np.asarray(u_true, float)
    return np.linalg.norm(u_hat - u_true, axis=-1) / np.linalg.norm(u_true, axis=-1)


def pose_value(P_hat: np.ndarray, P: np.ndarray, r: np.ndarray,
               mask: np.ndarray | None = None) -> float:
    """Local-search value V = −½ (avg + max) relative pose error (eq. 3.11)."""
    a, m = pose_errors(P_hat, P, r, mask)
    return float(-0.5 * (a + m))
