"""Energy, gradient and sparse Hessian of the face membrane (vectorised over triangles).

Per triangle t with rest area A_t and deformation gradient F (2×2, constant on a linear triangle)::

    W_t = A_t [ mu/2 (tr FᵀF − 2) − mu ln J + lam/2 (ln J)²            (compressible neo-Hookean)
              + k_f ψ_c((|F a_t| − l_t(u))_+) ]                         (tension-only fibre)
    ψ_c(e) = (exp(c e) − 1 − c e) / c²     (c > 0: exponential toe of the passive FL curve,
                                            Fig. 3.2; ψ_0(e) = e²/2, a linear fibre spring)
    l_t(u) = 1 − s_max · u_{m(t)}                                      (active shortening)

``a_t`` is the unit fibre direction of triangle t's muscle sheet m(t) (fibre term absent when the
triangle belongs to no muscle). Activation moves the fibre's passive stress–strain curve to a
shorter rest length (thesis Fig. 3.2). The element maps vec(F) = G_t x_e (x_e the triangle's six
node coordinates, vec row-major (F11, F12, F21, F22)), so grad_e = G_tᵀ P and
hess_e = G_tᵀ C G_t with P = ∂W/∂F and C = ∂²W/∂F² in closed form.
"""
from __future__ import annotations

import numpy as np

# constant Hessian of det F in vec(F) = (a, b, c, d): J = ad − bc
_HJ = np.array([[0, 0, 0, 1], [0, 0, -1, 0], [0, -1, 0, 0], [1, 0, 0, 0]], float)
_Z2 = np.zeros(2)


def element_operators(nodes: np.ndarray, tris: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rest areas (T,) and the linear maps G (T, 4, 6) with vec(F) = G @ x_e."""
    p = nodes[tris]                                   # (T, 3, 2)
    Dm = np.stack([p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]], axis=2)   # columns = edges
    area = 0.5 * np.linalg.det(Dm)
    if np.any(area <= 0):
        raise ValueError("mesh has inverted or degenerate triangles")
    B = np.linalg.inv(Dm)                             # (T, 2, 2)
    c = np.empty((len(tris), 3, 2))                   # dF_ij/dx_{n,i} = c[n, j]
    c[:, 1] = B[:, 0, :]
    c[:, 2] = B[:, 1, :]
    c[:, 0] = -(B[:, 0, :] + B[:, 1, :])
    G = np.zeros((len(tris), 4, 6))
    for i in range(2):
        for j in range(2):
            for n in range(3):
                G[:, 2 * i + j, 2 * n + i] = c[:, n, j]
    return area, G


def fibre_law(e: np.ndarray, c: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """ψ_c(e), ψ_c'(e), ψ_c''(e) for fibre over-length e ≥ 0 (see module docstring)."""
    if c == 0.0:
        return 0.5 * e * e, e, np.ones_like(e)
    ex = np.exp(c * e)
    return (np.expm1(c * e) - c * e) / c ** 2, np.expm1(c * e) / c, ex


def skin_terms(F: np.ndarray, area: np.ndarray, mu: float, lam: float, order: int):
    """The neo-Hookean part of :func:`element_terms` alone (no fibre term): energy (T,), stress
    P (T, 4) if order ≥ 1, tangent C (T, 4, 4) if order ≥ 2, all times the rest area.

    The same arithmetic as ``element_terms(F, area, 0, False, 1, mu, lam, 0.0, order)`` (whose
    fibre terms are then exact zeros), without computing those zeros; the zero additions are
    kept (``+ 0.0``, ``+ zf``) so that even the signs of zero results are the same."""
    a, b, c, d = F[:, 0], F[:, 1], F[:, 2], F[:, 3]
    J = a * d - b * c
    bad = J <= 0
    Js = np.where(bad, 1.0, J)
    L = np.log(Js)
    I1 = a * a + b * b + c * c + d * d
    W = 0.5 * mu * (I1 - 2.0) - mu * L + 0.5 * lam * L * L
    W = W + 0.0
    W = np.where(bad, np.inf, W) * area
    if order == 0:
        return W, None, None
    gJ = np.stack([d, -c, -b, a], axis=1)
    coef = (lam * L - mu) / Js
    P = mu * F + coef[:, None] * gJ
    # element_terms adds 0·(n ⊗ a) with a = 0, n = F a: zeros signed like F a
    v = np.stack([a * 0.0 + b * 0.0, c * 0.0 + d * 0.0], axis=1)
    P = P + 0.0 * (v[:, :, None] * _Z2[None, None, :]).reshape(-1, 4)
    P = P * area[:, None]
    if order == 1:
        return W, P, None
    C = mu * np.eye(4)[None] + ((lam - lam * L + mu) / Js ** 2)[:, None, None] * (
        gJ[:, :, None] * gJ[:, None, :]) + coef[:, None, None] * _HJ[None]
    C = C + 0.0
    C = C * area[:, None, None]
    return W, P, C


def skin_tangent(F: np.ndarray, area: np.ndarray, mu: float, lam: float) -> np.ndarray:
    """The tangent C (T, 4, 4) of :func:`skin_terms` alone: ``skin_terms(F, area, mu, lam, 2)[2]``
    bit for bit (the same operations on the same values), without the energy and stress."""
    a, b, c, d = F[:, 0], F[:, 1], F[:, 2], F[:, 3]
    J = a * d - b * c
    bad = J <= 0
    Js = np.where(bad, 1.0, J)
    L = np.log(Js)
    gJ = np.stack([d, -c, -b, a], axis=1)
    coef = (lam * L - mu) / Js
    C = mu * np.eye(4)[None] + ((lam - lam * L + mu) / Js ** 2)[:, None, None] * (
        gJ[:, :, None] * gJ[:, None, :]) + coef[:, None, None] * _HJ[None]
    C = C + 0.0
    return C * area[:, None, None]


def element_terms(F: np.ndarray, area: np.ndarray, fibre: np.ndarray, has_fibre: np.ndarray,
                  rest_len: np.ndarray, mu: float, lam: float, k_f: float, order: int,
                  fibre_exponent: float = 0.0):
    """Energy (T,), and if order ≥ 1 first PK stress P (T, 4), if order ≥ 2 tangent C (T, 4, 4).

    Returns energies as +inf where J ≤ 0 (inverted element). All quantities already multiplied
    by the rest area.
    """
    a, b, c, d = F[:, 0], F[:, 1], F[:, 2], F[:, 3]
    J = a * d - b * c
    bad = J <= 0
    Js = np.where(bad, 1.0, J)
    L = np.log(Js)
    I1 = a * a + b * b + c * c + d * d
    W = 0.5 * mu * (I1 - 2.0) - mu * L + 0.5 * lam * L * L
    v = np.stack([a * fibre[:, 0] + b * fibre[:, 1], c * fibre[:, 0] + d * fibre[:, 1]], axis=1)
    lf = np.sqrt((v * v).sum(axis=1))
    e = np.where(has_fibre, np.maximum(lf - rest_len, 0.0), 0.0)
    psi, dpsi, d2psi = fibre_law(e, fibre_exponent)
    W = W + k_f * psi
    W = np.where(bad, np.inf, W) * area
    if order == 0:
        return W, None, None
    gJ = np.stack([d, -c, -b, a], axis=1)
    coef = (lam * L - mu) / Js
    P = mu * F + coef[:, None] * gJ
    lfs = np.where(lf > 0, lf, 1.0)
    n = v / lfs[:, None]
    dl = (n[:, :, None] * fibre[:, None, :]).reshape(-1, 4)    # d|Fa|/dvecF = n ⊗ a
    P = P + (k_f * dpsi)[:, None] * dl
    P = P * area[:, None]
    if order == 1:
        return W, P, None
    C = mu * np.eye(4)[None] + ((lam - lam * L + mu) / Js ** 2)[:, None, None] * (
        gJ[:, :, None] * gJ[:, None, :]) + coef[:, None, None] * _HJ[None]
    active = (e > 0).astype(float)
    proj = (np.eye(2)[None] - n[:, :, None] * n[:, None, :]) / lfs[:, None, None]   # (T,2,2)
    aa = fibre[:, :, None] * fibre[:, None, :]
    d2l = (proj[:, :, None, :, None] * aa[:, None, :, None, :]).reshape(-1, 4, 4)
    C = C + k_f * ((active * d2psi)[:, None, None] * dl[:, :, None] * dl[:, None, :]
                   + dpsi[:, None, None] * d2l)
    C = C * area[:, None, None]
    return W, P, C
