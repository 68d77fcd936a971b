"""The compiled control step's semidefinite box QP (β + γ ≤ 1e-9·scale) — ``qp._solve_general``
with pd=False, bit for bit: block principal pivoting (:func:`bpp_semidefinite`) with the
minimum-norm least-squares face solves through the Gram matrix (:func:`min_norm_lstsq`), the
products made as numpy's matmul makes them. Called by :func:`motorlab.controllers._compiled.
control_step`; see that module's docstring for how bit identity is kept and where the kernel
hands a step back to Python. :func:`semidefinite_agrees` checks it against the Python QP once per
process and problem size before a rollout uses it.
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np

#: the kernel's status codes (``controllers._compiled`` re-exports them): OK = computed here,
#: FALLBACK = the Python path decides this step
OK, FALLBACK = 0, 1


@nb.njit(cache=True, nogil=True)
def _finite_vec(x):
    """Whether every entry of the vector x is finite."""
    for i in range(x.size):
        if not math.isfinite(x[i]):
            return False
    return True


@nb.njit(cache=True, nogil=True)
def _finite_mat(M):
    """Whether every entry of the matrix M (r, c) is finite."""
    for i in range(M.shape[0]):
        if not _finite_vec(M[i]):
            return False
    return True


@nb.njit(cache=True, nogil=True)
def partition(W):
    """(free indices, bounded indices) of the pivoting partition W (−1 lower, 0 free, +1
    upper), each ascending — the F and B lists of both pivotings (qp._bpp, BoxQP._bpp_pd)."""
    m = W.size
    nf = 0
    for i in range(m):
        if W[i] == 0:
            nf += 1
    Fi = np.empty(nf, np.int64)
    Bi = np.empty(m - nf, np.int64)
    a = 0
    b = 0
    for i in range(m):
        if W[i] == 0:
            Fi[a] = i
            a += 1
        else:
            Bi[b] = i
            b += 1
    return Fi, Bi


@nb.njit(cache=True, nogil=True)
def warm_partition(up, lo, hi):
    """The pivoting's start partition from u_prev's active set: −1 at or below lo, +1 at or
    above hi, else 0 (both pivotings warm-start so)."""
    m = up.size
    W = np.empty(m, np.int64)
    for i in range(m):
        x = up[i]
        W[i] = -1 if x <= lo[i] else (1 if x >= hi[i] else 0)
    return W


# -- the semidefinite QP (β + γ ≤ 1e-9·scale): qp._solve_general's pivoting, pd=False ---------
@nb.njit(cache=True, nogil=True)
def _matmul_mv(A, x):
    """``A @ x`` (numpy's matmul, not np.dot) for A (r, c) C- or F-contiguous and x (c,)
    contiguous: numpy's matmul loop chooses by the core dimensions — a single row (one output
    entry): ``DOUBLE_dot``, 0.0 + ddot; a single column: its loop without BLAS, 0.0 + a·x;
    else gemv (transposed or not as the layout says; numba's np.dot makes the same call)."""
    r, c = A.shape
    if r == 1:
        out = np.empty(1)
        out[0] = 0.0 + np.dot(np.ascontiguousarray(A[0]), x)
        return out
    if c == 1:
        out = np.empty(r)
        for i in range(r):
            out[i] = 0.0 + A[i, 0] * x[0]
        return out
    return np.dot(A, x)


@nb.njit(cache=True, nogil=True)
def _syrk_upper(G):
    """numpy's matmul computes a matrix times its own transpose with syrk (the upper triangle)
    and copies the upper triangle to the lower one: the same copy after numba's np.dot."""
    n = G.shape[0]
    for i in range(n):
        for j in range(i + 1, n):
            G[j, i] = G[i, j]
    return G


#: a Gram matrix G (n ≤ 3, symmetric) goes to the LU solve only if det G / (tr G)ⁿ exceeds this
#: (see :func:`_solve_or_none`)
GRAM_RATIO = 1e-10


@nb.njit(cache=True, nogil=True)
def _gram_regular(G):
    """Whether LU with partial pivoting of the symmetric Gram matrix G (n ≤ 3) is certain to
    meet no zero pivot (numpy's LinAlgError). n = 1: G ≠ 0 (exact). n = 2, 3: det G / (tr G)ⁿ >
    GRAM_RATIO: for G positive semidefinite λ_min ≥ det G / λ_maxⁿ⁻¹ ≥ (det G / (tr G)ⁿ) λ_max,
    the determinant's rounding error is below 1e-14 (tr G)ⁿ, and a zero pivot needs
    λ_min ≲ 1e-14 λ_max (LU's backward error, n ≤ 3, growth ≤ 4): a margin of ~10⁴. Near
    singular matrices are handed over without trying (where the Python path usually fails
    its residual check and goes to lstsq anyway)."""
    n = G.shape[0]
    if n == 1:
        return G[0, 0] != 0.0
    tr = 0.0
    for i in range(n):
        tr += G[i, i]
    if not tr > 0.0:
        return False
    if n == 2:
        det = G[0, 0] * G[1, 1] - G[0, 1] * G[1, 0]
        return det / (tr * tr) > GRAM_RATIO
    if n == 3:
        det = (G[0, 0] * (G[1, 1] * G[2, 2] - G[1, 2] * G[2, 1])
               - G[0, 1] * (G[1, 0] * G[2, 2] - G[1, 2] * G[2, 0])
               + G[0, 2] * (G[1, 0] * G[2, 1] - G[1, 1] * G[2, 0]))
        return det / (tr * tr * tr) > GRAM_RATIO
    return False


@nb.njit(cache=True, nogil=True)
def _solve_or_none(G, b, out):
    """``np.linalg.solve(G, b)`` (LAPACK gesv) of a Gram matrix G into out; False where numpy
    could raise LinAlgError (a zero pivot; :func:`_gram_regular` decides without factorising)
    or where an operand is not finite (numba's solve refuses those; numpy's would go on).
    (numba's solve raises on a zero pivot, and catching that inside compiled code leaks the
    exception's memory: the check before the call keeps it from being raised; the try is a
    second guard only.)"""
    n = b.size
    if not (_finite_vec(b) and _finite_mat(G)):
        return False
    if not _gram_regular(G):
        return False
    try:
        z = np.linalg.solve(G, b)
    except Exception:  # (not reached after _gram_regular)
        return False
    for i in range(n):
        out[i] = z[i]
    return True


@nb.njit(cache=True, nogil=True)
def _absmax(a):
    """``np.abs(a).max()`` of a 1-D array (the maximum does not depend on the order); NaN
    if there is one."""
    s = 0.0
    for i in range(a.size):
        x = abs(a[i])
        if x != x:
            return x
        if i == 0 or x > s:
            s = x
    return s


@nb.njit(cache=True, nogil=True)
def min_norm_lstsq(At, r, x):
    """qp._min_norm_lstsq(A, r) for A = At.T (d, n) — as ``R[:, F]`` is laid out, F-contiguous
    — into x (n,), by its Gram-matrix fast path with the same BLAS / LAPACK calls: wide A
    (n ≥ d): x = Aᵀ (A Aᵀ)⁻¹ r, tall A: x = (AᵀA)⁻¹ Aᵀ r, accepted if the residual check passes.
    Returns False where the Python path goes on to ``np.linalg.lstsq`` (the check fails, a
    singular Gram matrix, non-finite values): the SVD is not reproduced, the caller hands over."""
    A = At.T
    rows, cols = A.shape
    if cols >= rows:
        G = _syrk_upper(np.dot(A, At))  # A @ A.T: syrk
        y = np.empty(rows)
        if not _solve_or_none(G, r, y):
            return False
        xs = _matmul_mv(At, y)  # A.T @ y
        t = _matmul_mv(A, xs)
        res = np.empty(rows)
        for i in range(rows):
            res[i] = t[i] - r[i]  # A @ x − r
        ref = _absmax(r)
    else:
        if cols == 1:  # A.T @ A: one output entry, DOUBLE_dot
            G = np.empty((1, 1))
            G[0, 0] = 0.0 + np.dot(np.ascontiguousarray(At[0]), np.ascontiguousarray(At[0]))
        else:
            G = _syrk_upper(np.dot(At, A))  # syrk
        b = _matmul_mv(At, r)  # A.T @ r
        xs = np.empty(cols)
        if not _solve_or_none(G, b, xs):
            return False
        t = _matmul_mv(A, xs)
        t2 = np.empty(rows)
        for i in range(rows):
            t2[i] = t[i] - r[i]
        res = _matmul_mv(At, t2)  # A.T @ (A @ x − r)
        ref = 0.0
        for i in range(cols):
            ref = max(ref, _absmax(At[i]))  # np.abs(A).max()
        ref = ref * _absmax(r)
    mres = _absmax(res)
    if not mres <= 1e-11 * ref:  # (NaN: not accepted either)
        return False
    for j in range(cols):
        x[j] = xs[j]
    return True


@nb.njit(cache=True, nogil=True)
def bpp_semidefinite(R, v, H, g, lo, hi, W, tol, tol_u, u):
    """qp._bpp with the face solve of qp._bpp_warm(pd=False) — minimum-norm least squares on
    R's free columns, r = v − R_B u_B — and its cap of 12 iterations: the same partitions, face
    solves, KKT tests (in index order, gradient H u + g for all i), flips (Murty's rule: the
    last violator) and the final ``np.clip(u, lo, hi)``. W (m,) int64 the start partition,
    modified; u (m,) receives the result. Returns True on the verified KKT point, False where
    the Python path would leave this pivoting or take a step the kernel does not reproduce
    (the cap → primal active set, ``np.linalg.lstsq``, non-finite values)."""
    d, m = R.shape
    best = m + 1
    backup = 3
    mtol = -tol
    bad_i = np.empty(m, np.int64)
    bad_w = np.empty(m, np.int64)
    for _ in range(12):
        Fi, Bi = partition(W)
        nf, nb_ = Fi.size, Bi.size
        for j in range(nb_):
            i = Bi[j]
            u[i] = lo[i] if W[i] < 0 else hi[i]
        if nf:
            r = np.empty(d)
            if nb_:  # r = v − R[:, B] @ u_B (R[:, B] F-contiguous)
                RBt = np.empty((nb_, d))
                uB = np.empty(nb_)
                for j in range(nb_):
                    uB[j] = u[Bi[j]]
                    for k in range(d):
                        RBt[j, k] = R[k, Bi[j]]
                t = _matmul_mv(RBt.T, uB)
                for k in range(d):
                    r[k] = v[k] - t[k]
            else:
                for k in range(d):
                    r[k] = v[k]
            At = np.empty((nf, d))  # R[:, F] (F-contiguous), as its transpose
            for j in range(nf):
                for k in range(d):
                    At[j, k] = R[k, Fi[j]]
            x = np.empty(nf)
            if not min_norm_lstsq(At, r, x):
                return False
            for j in range(nf):
                u[Fi[j]] = x[j]
        for i in range(m):
            if not math.isfinite(u[i]):
                return False
        Hu = _matmul_mv(H, u)
        nbad = 0
        for i in range(m):
            w = W[i]
            gi = Hu[i] + g[i]  # (H @ u + g)[i]
            if not math.isfinite(gi):
                return False
            if w == 0:
                x_ = u[i]
                if x_ < lo[i] - tol_u:
                    bad_i[nbad] = i
                    bad_w[nbad] = -1
                    nbad += 1
                elif x_ > hi[i] + tol_u:
                    bad_i[nbad] = i
                    bad_w[nbad] = 1
                    nbad += 1
            elif (w < 0 and gi < mtol) or (w > 0 and gi > tol):
                bad_i[nbad] = i
                bad_w[nbad] = 0
                nbad += 1
        if nbad == 0:
            for i in range(m):  # np.clip: min(max(u, lo), hi) with numpy's comparisons
                x_ = u[i] if u[i] > lo[i] else lo[i]
                u[i] = x_ if x_ < hi[i] else hi[i]
            return True
        if nbad < best:
            best = nbad
            backup = 3
        elif backup > 0:
            backup -= 1
        else:  # Murty's rule: bad[-1:], the last (largest) infeasible index
            bad_i[0] = bad_i[nbad - 1]
            bad_w[0] = bad_w[nbad - 1]
            nbad = 1
        for j in range(nbad):
            W[bad_i[j]] = bad_w[j]
    return False


@nb.njit(cache=True, nogil=True)
def qp_semidefinite(Rq, vq, H, scale, upc, anchor, anchored, alpha, beta, gamma, lo, hi,
                    span, tol_u, u):
    """BoxQP.solve where β + γ ≤ 1e-9·scale: qp._solve_general with u_prev (warm start) and
    lo < hi — H (as BoxQP.solve formed it: the same values as _hessian_gradient's) and its
    ``scale`` given; g = −(α Rᵀv + γ u_prev) [− β anchor] formed here as _hessian_gradient
    forms it; then the pivoting of :func:`bpp_semidefinite` from u_prev's active set. u (m,)
    receives the minimiser; False where the Python path must decide (nothing to use in u)."""
    d, m = Rq.shape
    if not (_finite_vec(vq) and _finite_mat(Rq) and _finite_mat(H)):
        return False
    Rtv = np.dot(Rq.T, vq)  # R.T @ v: gemv
    g = np.empty(m)
    for i in range(m):
        g[i] = -(alpha * Rtv[i] + gamma * upc[i])
    if anchored:
        for i in range(m):
            g[i] = g[i] - beta * anchor[i]
    return bpp_semidefinite(Rq, vq, H, g, lo, hi, warm_partition(upc, lo, hi), 1e-12 * scale * span,
                            tol_u, u)


@nb.njit(cache=True, nogil=True)
def _hessian_scale(H, alpha, c):
    """H = RᵀR (given) → α RᵀR + c I in place, as BoxQP.solve forms it; returns
    max(|H|.max(), 1e-300), NaN if H has one."""
    m = H.shape[0]
    scale = 0.0
    for i in range(m):
        for j in range(m):
            H[i, j] *= alpha
    for i in range(m):
        H[i, i] += c
    for i in range(m):
        for j in range(m):
            a_ = abs(H[i, j])
            if a_ != a_:
                return a_
            if a_ > scale:
                scale = a_
    return max(scale, 1e-300)


@nb.njit(cache=True, nogil=True)
def semidefinite_step(R, v, up, anchor, anchored, alpha, beta, gamma, c, lo, hi, span, tol_u,
                      u):
    """The QP part of :func:`control_step` for R (d, m) C-contiguous, v (d,), u_prev (m,) inside
    the box: OK with u (m,) the minimiser BoxQP.solve returns where it takes the semidefinite
    path (β + γ ≤ 1e-9·scale), FALLBACK where the kernel hands over, 2 where BoxQP.solve would
    take the strictly convex pivoting instead (the tests and :func:`semidefinite_agrees`)."""
    H = np.dot(R.T, R)
    scale = _hessian_scale(H, alpha, c)
    if scale != scale:
        return FALLBACK
    if c > 1e-9 * scale:
        return 2
    if not qp_semidefinite(R, v, H, scale, up, anchor, anchored, alpha, beta, gamma, lo, hi,
                           span, tol_u, u):
        return FALLBACK
    return OK


_SEMIDEF_AGREES: dict[tuple, bool] = {}


def semidefinite_problems(d: int, m: int, lo: np.ndarray, hi: np.ndarray, n: int, seed: int):
    """n random problems (R (d, m), v (d,), u_prev (m,)) for the QP with bounds lo < hi: R of
    scales 1e-3 … 10, a third of them rank-deficient (a zero column, two equal columns, rank
    one), v a mix of reachable and unreachable commands, u_prev inside the box, some entries on
    its bounds (the warm start's active set)."""
    rng = np.random.default_rng(seed)
    for t in range(n):
        R = rng.normal(size=(d, m)) * 10.0 ** rng.uniform(-3, 1)
        kind = t % 6
        if kind == 1:
            R[:, rng.integers(m)] = 0.0
        elif kind == 3:
            i, j = rng.choice(m, 2, replace=False)
            R[:, j] = R[:, i]
        elif kind == 5:
            R = np.outer(rng.normal(size=d), rng.normal(size=m)) * 10.0 ** rng.uniform(-3, 1)
        R = np.ascontiguousarray(R)
        w = rng.uniform(-0.5, 1.5, size=m)
        v = R @ (lo + (hi - lo) * w) + rng.normal(size=d) * rng.uniform(0, 1) * np.abs(R).max()
        up = lo + (hi - lo) * rng.uniform(0.0, 1.0, size=m)
        on = rng.random(m)
        up = np.where(on < 0.25, lo, np.where(on > 0.75, hi, up))
        yield R, v, up


def semidefinite_agrees(d: int, m: int, lo: np.ndarray, hi: np.ndarray, n: int = 240) -> bool:
    """Whether :func:`semidefinite_step` reproduces BoxQP's general path (``_solve_general``,
    β = γ = 0) bit for bit on random problems of this size and box (:func:`semidefinite_problems`)
    wherever it does not hand over — its BLAS and LAPACK calls (numba's, scipy's OpenBLAS)
    against numpy's here; and that it hands over on few of them. Checked once per process and
    size (:meth:`CompiledLoop.build` sets the kernel's ``I_SEMIDEF`` by it)."""
    lo = np.ascontiguousarray(lo, dtype=float)
    hi = np.ascontiguousarray(hi, dtype=float)
    key = (d, m, lo.tobytes(), hi.tobytes())
    ok = _SEMIDEF_AGREES.get(key)
    if ok is not None:
        return ok
    from motorlab.controllers.qp import BoxQP, _solve_general

    qp = BoxQP(m, alpha=1.0, beta=0.0, gamma=0.0, lo=lo, hi=hi)
    u = np.empty(m)
    none = np.zeros(m)
    ok, done = True, 0
    for R, v, up in semidefinite_problems(d, m, lo, hi, n, 20240611):
        st = semidefinite_step(R, v, up, none, 0, 1.0, 0.0, 0.0, 0.0, lo, hi, qp._span,
                               qp._tol_u, u)
        if st == OK:
            ref = _solve_general(R, v, alpha=1.0, beta=0.0, gamma=0.0, u_prev=up, lo=lo, hi=hi)
            if ref.tobytes() != u.tobytes():
                ok = False
                break
            done += 1
    ok = ok and done >= n // 2
    _SEMIDEF_AGREES[key] = ok
    return ok
