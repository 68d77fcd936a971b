"""The coupled face's muscle sheets (:class:`~motorlab.plants.face.coupled.CoupledFacePlant`):
which triangles each muscle's fibres cover and in which direction, in up to K layers per
triangle — the sheets overlap where the anatomy does (``OVERLAPS``; ``plants/face/README.md``)."""
from __future__ import annotations

import numpy as np

from motorlab.plants.face.mesh import BROW_Y, EYE_A, EYE_B, EYE_X, EYE_Y, MUSCLES, Y_RANGE, FaceMesh

#: documented overlaps (muscle pairs whose sheets share triangles)
OVERLAPS: tuple[tuple[str, str], ...] = (
    ("frontalis_r", "corrugator"), ("frontalis_l", "corrugator"),
    ("lps_r", "oom_lower_r"), ("lps_l", "oom_lower_l"))


def coupled_layout(mesh: FaceMesh) -> tuple[np.ndarray, np.ndarray]:
    """Fibre layers of the coupled face: muscle index (K, T) (−1 = none) and unit fibre
    direction (K, T, 2) of every triangle, K = the largest number of sheets on one triangle.

    frontalis_*: vertical, 0.04 < ±x, y from BROW_Y − 0.05 (over the brow) to the hairline − 0.02;
    corrugator: horizontal, |x| < 0.2, BROW_Y − 0.07 < y < BROW_Y + 0.08;
    lps_*: vertical, upper lid (above the fissure, below the brow line, |x − x_eye| < EYE_A);
    oom_lower_*: circumferential around the eye (sphincter), inside 2.6× the fissure ellipse
    below the fissure and inside 2.2× above it (the orbicularis ring over the upper lid).
    """
    c = mesh.nodes[mesh.tris].mean(axis=1)
    x, y = c[:, 0], c[:, 1]
    T = len(c)
    idx = {name: i for i, name in enumerate(MUSCLES)}
    members: list[list[tuple[int, tuple[float, float]]]] = [[] for _ in range(T)]

    def add(sel, m, dirs):
        for t in np.flatnonzero(sel):
            d = dirs[t] if isinstance(dirs, np.ndarray) else dirs
            members[t].append((m, (float(d[0]), float(d[1]))))

    for side, sgn in (("r", -1.0), ("l", 1.0)):
        cx = sgn * EYE_X
        sx = sgn * x
        dx, dy = x - cx, y - EYE_Y
        rho = np.sqrt((dx / EYE_A) ** 2 + (dy / EYE_B) ** 2)
        add((sx > 0.04) & (y > BROW_Y - 0.05) & (y < Y_RANGE[1] - 0.02), idx[f"frontalis_{side}"],
            (0.0, 1.0))
        add((dy > 0) & (y < BROW_Y) & (np.abs(dx) < EYE_A), idx[f"lps_{side}"], (0.0, 1.0))
        t = np.c_[-dy / EYE_B ** 2, dx / EYE_A ** 2]
        t /= np.linalg.norm(t, axis=1, keepdims=True) + 1e-300
        ring = np.where(dy < 0, rho < 2.6, rho < 2.2) & (np.abs(dx) < EYE_A * 1.25)
        add(ring, idx[f"oom_lower_{side}"], t)
    add((np.abs(x) < 0.2) & (y > BROW_Y - 0.07) & (y < BROW_Y + 0.08), idx["corrugator"], (1.0, 0.0))
    K = max(1, max(len(m) for m in members))
    mus = -np.ones((K, T), int)
    fib = np.zeros((K, T, 2))
    for t, mem in enumerate(members):
        for k, (m, d) in enumerate(sorted(mem)):
            mus[k, t] = m
            fib[k, t] = d
    flip = (fib[..., 0] < 0) | ((fib[..., 0] == 0) & (fib[..., 1] < 0))
    fib[flip] *= -1
    return mus, fib
