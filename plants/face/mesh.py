"""Deterministic 163-node triangle mesh of the mid-face in 2-D atlas space, with muscle regions.

Atlas coordinates: x across the face (−0.5 … 0.5, so the face is 1 unit wide; the *subject's*
right is negative x, i.e. the picture is the face seen from the front), y up (−0.26 at the upper
cheek … 0.36 at the hairline). The eyes are open: each palpebral fissure is an elliptical hole
(centre (±0.22, −0.06), semi-axes 0.12 × 0.042) whose rim (16 nodes) is a free edge — the lid
margins — except the two canthi, which are tied to bone by the canthal tendons.

Construction (no randomness): a 13 × 11 structured grid over the rectangle, grid nodes inside an
eye or closer than 0.45 grid steps to an eye-rim node dropped, 16 rim nodes per eye added → exactly
163 nodes. Only the subject's right half (x ≤ 0) is triangulated (scipy Delaunay; the tiny
deterministic shear only breaks the co-circular ties of the grid squares) and the triangles are
mirrored, so the mesh — and therefore every left/right muscle pair — is exactly mirror-symmetric.

Fixed nodes: the outer border (hairline, temples, upper cheek), the nasal bridge
(|x| ≤ 0.09, y ≤ −0.12) and the medial/lateral canthi (ArtiSynth's face models likewise fix the
border, nose and ligament nodes).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import Delaunay

MUSCLES: tuple[str, ...] = (
    "frontalis_r", "frontalis_l", "corrugator", "lps_r", "lps_l", "oom_lower_r", "oom_lower_l",
)

# geometry constants (atlas units)
NX, NY = 13, 11
X_RANGE = (-0.5, 0.5)
Y_RANGE = (-0.26, 0.36)
EYE_X, EYE_Y = 0.22, -0.06          # eye centres at (±EYE_X, EYE_Y)
EYE_A, EYE_B = 0.12, 0.042          # fissure semi-axes
RIM_NODES = 16
RIM_MARGIN = 0.45                   # drop grid nodes closer than this many grid steps to the rim
BROW_Y = 0.08                       # brow line (top of the upper lid / bottom of the forehead)


@dataclass(frozen=True)
class FaceMesh:
    """Rest geometry and muscle layout.

    Attributes
    ----------
    nodes : (163, 2) float — rest positions (atlas units).
    tris : (T, 3) int — counter-clockwise triangles.
    fixed : (163,) bool — Dirichlet nodes.
    tri_muscle : (T,) int — index into MUSCLES of the muscle sheet a triangle belongs to, −1 = none.
    fibre : (T, 2) float — unit fibre direction in the rest configuration (zeros where no muscle).
    eye_centres : (2, 2) float — centres of the right (x < 0) and left eye openings.
    rim : (32,) int — eyelid-margin (fissure rim) nodes of both eyes, canthi included.
    """

    nodes: np.ndarray
    tris: np.ndarray
    fixed: np.ndarray
    tri_muscle: np.ndarray
    fibre: np.ndarray
    eye_centres: np.ndarray
    rim: np.ndarray


def _half_points() -> np.ndarray:
    """Nodes with x ≤ 0 (the subject's right half, midline included)."""
    xs = np.linspace(*X_RANGE, NX)
    ys = np.linspace(*Y_RANGE, NY)
    h = min(xs[1] - xs[0], ys[1] - ys[0])
    gx, gy = np.meshgrid(xs, ys)
    grid = np.c_[gx.ravel(), gy.ravel()]
    keep = np.ones(len(grid), bool)
    rims = []
    for s in (-1.0, 1.0):
        cx = s * EYE_X
        t = 2 * np.pi * np.arange(RIM_NODES) / RIM_NODES
        rim = np.c_[cx + EYE_A * np.cos(t), EYE_Y + EYE_B * np.sin(t)]
        rims.append(rim)
        inside = ((grid[:, 0] - cx) / EYE_A) ** 2 + ((grid[:, 1] - EYE_Y) / EYE_B) ** 2 <= 1.0
        dmin = np.min(np.linalg.norm(grid[:, None, :] - rim[None], axis=2), axis=1)
        keep &= ~inside & (dmin > RIM_MARGIN * h)
    pts = np.vstack([grid[keep]] + rims)
    pts = np.round(pts, 12)
    pts[np.abs(pts[:, 0]) < 1e-12, 0] = 0.0
    return pts[pts[:, 0] <= 0.0]


def _in_eye(c: np.ndarray, cx: float) -> np.ndarray:
    return ((c[:, 0] - cx) / EYE_A) ** 2 + ((c[:, 1] - EYE_Y) / EYE_B) ** 2 < 1.0


def build_face_mesh() -> FaceMesh:
    """Build the mesh (deterministic; ~5 ms). See the module docstring."""
    half = _half_points()
    # order: lexicographic (y, x) so node numbering is reproducible and readable
    half = half[np.lexsort((half[:, 0], half[:, 1]))]
    sheared = half + np.c_[1e-7 * half[:, 1], np.zeros(len(half))]
    tri = Delaunay(sheared).simplices
    cent = half[tri].mean(axis=1)
    tri = tri[~_in_eye(cent, -EYE_X)]
    # mirror to the left half
    mid = half[:, 0] == 0.0
    right = half[~mid]
    nodes = np.vstack([half, right * np.array([-1.0, 1.0])])
    mirror_index = np.empty(len(half), int)
    mirror_index[np.flatnonzero(mid)] = np.flatnonzero(mid)
    mirror_index[np.flatnonzero(~mid)] = len(half) + np.arange(len(right))
    tris_l = mirror_index[tri][:, ::-1]          # reverse to keep counter-clockwise orientation
    tris = np.vstack([tri, tris_l])
    # drop degenerate slivers along the midline (collinear hull triangles)
    p = nodes[tris]
    area2 = (p[:, 1, 0] - p[:, 0, 0]) * (p[:, 2, 1] - p[:, 0, 1]) - (p[:, 2, 0] - p[:, 0, 0]) * (
        p[:, 1, 1] - p[:, 0, 1])
    tris = tris[np.abs(area2) > 1e-10]
    p = nodes[tris]
    area2 = (p[:, 1, 0] - p[:, 0, 0]) * (p[:, 2, 1] - p[:, 0, 1]) - (p[:, 2, 0] - p[:, 0, 0]) * (
        p[:, 1, 1] - p[:, 0, 1])
    tris[area2 < 0] = tris[area2 < 0][:, ::-1]
    # final node order: by (y, x) again, for readable numbering
    order = np.lexsort((nodes[:, 0], np.round(nodes[:, 1], 9)))
    inv = np.empty_like(order)
    inv[order] = np.arange(len(order))
    nodes = nodes[order]
    tris = inv[tris]
    tris = tris[np.lexsort((tris[:, 2], tris[:, 1], tris[:, 0]))]

    x, y = nodes[:, 0], nodes[:, 1]
    eps = 1e-9
    border = (np.abs(x - X_RANGE[0]) < eps) | (np.abs(x - X_RANGE[1]) < eps) | (
        np.abs(y - Y_RANGE[0]) < eps) | (np.abs(y - Y_RANGE[1]) < eps)
    nose = (np.abs(x) <= 0.09) & (y <= -0.12)
    canthi = (np.abs(np.abs(x) - (EYE_X + EYE_A)) < eps) | (np.abs(np.abs(x) - (EYE_X - EYE_A)) < eps)
    canthi &= np.abs(y - EYE_Y) < eps
    fixed = border | nose | canthi

    tri_muscle, fibre = _muscle_layout(nodes[tris].mean(axis=1))
    rho = np.sqrt(((np.abs(x) - EYE_X) / EYE_A) ** 2 + ((y - EYE_Y) / EYE_B) ** 2)
    rim = np.flatnonzero(np.abs(rho - 1.0) < 1e-9)
    return FaceMesh(nodes=nodes, tris=tris, fixed=fixed, tri_muscle=tri_muscle, fibre=fibre,
                    eye_centres=np.array([[-EYE_X, EYE_Y], [EYE_X, EYE_Y]]), rim=rim)


def _muscle_layout(c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Assign each triangle (centroid c) to at most one muscle sheet and give its fibre direction.

    frontalis: vertical fibres, forehead above the brow line, one sheet per side;
    corrugator: horizontal fibres across the glabella between the brows (one sheet);
    levator palpebrae (lps): vertical fibres in the upper lid;
    lower orbicularis oculi (oom_lower): fibres tangent to the ellipses concentric with the eye
    (a sphincter) in the lower lid.
    """
    T = len(c)
    m = -np.ones(T, int)
    f = np.zeros((T, 2))
    x, y = c[:, 0], c[:, 1]
    idx = {name: i for i, name in enumerate(MUSCLES)}
    for side, sgn in (("r", -1.0), ("l", 1.0)):
        cx = sgn * EYE_X
        sx = sgn * x                       # >0 on this side
        dx, dy = x - cx, y - EYE_Y
        rho = np.sqrt((dx / EYE_A) ** 2 + (dy / EYE_B) ** 2)
        # forehead sheet
        sel = (sx > 0.04) & (y > BROW_Y + 0.04) & (y < Y_RANGE[1] - 0.02) & (m < 0)
        m[sel] = idx[f"frontalis_{side}"]
        f[sel] = (0.0, 1.0)
        # upper lid: above the fissure, below the brow, within the orbit
        sel = (dy > 0) & (y < BROW_Y) & (np.abs(dx) < EYE_A * 1.0) & (m < 0)
        m[sel] = idx[f"lps_{side}"]
        f[sel] = (0.0, 1.0)
        # lower lid sphincter: below the fissure, inside ~2.6× the fissure ellipse
        sel = (dy < 0) & (rho < 2.6) & (np.abs(dx) < EYE_A * 1.25) & (m < 0)
        t = np.c_[-dy / EYE_B ** 2, dx / EYE_A ** 2]
        t /= np.linalg.norm(t, axis=1, keepdims=True) + 1e-300
        m[sel] = idx[f"oom_lower_{side}"]
        f[sel] = t[sel]
    sel = (np.abs(x) < 0.17) & (y > BROW_Y - 0.07) & (y < BROW_Y + 0.06) & (m < 0)
    m[sel] = idx["corrugator"]
    f[sel] = (1.0, 0.0)
    # canonical fibre sign (the energy is even in the direction)
    flip = (f[:, 0] < 0) | ((f[:, 0] == 0) & (f[:, 1] < 0))
    f[flip] *= -1
    return m, f
