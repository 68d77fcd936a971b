"""The hierarchical controller's control step compiled with numba — the same arithmetic as
:meth:`motorlab.controllers.hierarchical.HierarchicalController.compute`, bit for bit.

One call of :func:`control_step` does what ``compute`` does for one control step of a rollout
(both lookups, the feedback law, the passive term, the carry-over correction, the unit scaling
and the box QP) and writes the record row the rollout keeps (command, velocity command, passive
command, kp, kd). Each operation is the one the Python path performs, in the same order:

* the BLAS and LAPACK calls (RᵀR, Rᵀv, the IDW weighted means, R·u_eq, A·q̇, H_FB·u_B, H·u, the
  face solves) are numba's ``np.dot`` / ``np.linalg.solve``, which call the same OpenBLAS
  kernels (scipy's build) with the same arguments as numpy's (numpy's build): the same values;
* elementwise arithmetic is IEEE double in the same order (numba contracts nothing into FMA
  without ``fastmath``);
* reductions that numpy performs in its own order are written out in that order: the squared
  distances of the brute-force lookup (``einsum("ij,ij->i")``: numpy's two-lane sum of
  products), those of the k-d tree (sequential), ``np.add.reduce`` (numpy's pairwise sum);
* the neighbours come in numpy's order: ascending distance (``argpartition`` sorts the whole
  array when it has at most 256 entries; the tree returns its k sorted);
* the products of the Python path's ``@`` (numpy's matmul, which chooses its BLAS call by the
  operands' shapes and strides, unlike ``np.dot``) are made as matmul makes them
  (:func:`_matmul_mv`): one output entry 0.0 + ddot, one column 0.0 + a·x without BLAS, else
  gemv on the same layout (``R[:, F]`` is F-contiguous: the kernel gathers it so); a matrix
  times its transpose is numpy's syrk, upper triangle copied down (numba's gemm gives the same
  values here: :func:`semidefinite_agrees`).

The QP: with β + γ > 1e-9·scale, BoxQP.solve's strictly convex pivoting (:func:`bpp_pd`); else
the general path's (``qp._solve_general`` with pd=False: :func:`qp_semidefinite` →
:func:`bpp_semidefinite` → :func:`min_norm_lstsq`, the minimum-norm least-squares face solves
through the Gram matrix).

Where the Python path could choose differently on exact or near ties of distances (which
neighbour ``argpartition`` or the tree keeps, or where the reference leaves the screened search
for the tree), and wherever the QP leaves the pivoting the kernel reproduces (a non-finite face
solve, the pivoting cap → the primal active set, ``np.linalg.lstsq``'s SVD, a Gram matrix that
is singular or nearly so — numpy's LinAlgError, which numba would raise inside compiled code),
the kernel does not decide: it returns a non-zero status and the caller runs the Python
``compute`` for that step. :func:`formula_agrees` checks the distance formulas against numpy and
scipy on the table itself before the kernel is used, :func:`semidefinite_agrees` the
semidefinite QP against the Python one (:meth:`HierarchicalController.compiled_loop`); the tests
compare whole rollouts bit for bit.

Layout of the buffers (built by ``HierarchicalController.compiled_loop``): ``F`` float64 holds
every table and parameter, ``I`` int64 the offsets and flags (the ``I_*`` / ``P_*`` indices
below), ``rec`` (T, m + 2d + 2) the rows the kernel writes.
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np

from motorlab.controllers._compiled_semidefinite import (
    FALLBACK,
    OK,
    _hessian_scale,
    partition,
    qp_semidefinite,
    warm_partition,
)

# -- I (int64) slots -------------------------------------------------------------------------
I_D, I_M = 0, 1
I_AVM_VAR, I_GAINS_SCHED, I_PASSIVE, I_ANCHORED, I_CARRY = 2, 3, 4, 5, 6
I_UNITS = 7  # 0 numeric factor (P_UNITS), 1 relative
# lookups: base index of (offX, offY, n, p, q, k, mode) for avm, gains, carry-over A
I_LK_AVM, I_LK_GAINS, I_LK_A = 8, 15, 22
LK_LEN = 7
I_OFF_RFIX, I_OFF_AFIX, I_OFF_LO, I_OFF_HI = 29, 30, 31, 32
I_OFF_TQ, I_OFF_TQD, I_OFF_UEQ, I_OFF_UPREV = 33, 34, 35, 36
I_HAS_CAP, I_HAS_FLOOR, I_HAS_UEQ, I_OFF_P = 37, 38, 39, 40
I_SEMIDEF = 41  # 1: the kernel solves the semidefinite QP (semidefinite_agrees), 0: hands over
I_LEN = 42
# -- parameter slots, relative to I[I_OFF_P] ----------------------------------------------
(P_ALPHA, P_BETA, P_GAMMA, P_C, P_KP, P_KD, P_GSCALE, P_KDSCALE, P_FEATH, P_HALFDT, P_CAP,
 P_FLOOR, P_UNITS, P_TOL_AVM, P_TOL_GAINS, P_TOL_A, P_SPAN, P_TOLU) = range(18)
P_LEN = 18
MODE_BRUTE, MODE_TREE = 0, 1
#: relative gap between the k-th and (k+1)-th squared distance below which the Python path
#: would leave the screened search for the tree (interp._NEAR_TIE): the kernel hands over
NEAR_TIE = 1e-9


@nb.njit(cache=True, nogil=True)
def _pairwise_sum(a, n0, n):
    """numpy's pairwise summation of a[n0:n0+n] (``DOUBLE_pairwise_sum``) for n ≤ 128: below
    8 terms left to right, else eight accumulators over blocks of 8, added as a tree, then the
    rest. (Above 128 terms numpy halves recursively; the loop does not use the kernel there.)"""
    if n < 8:
        res = 0.0
        for i in range(n0, n0 + n):
            res += a[i]
        return res
    r0, r1, r2, r3 = a[n0], a[n0 + 1], a[n0 + 2], a[n0 + 3]
    r4, r5, r6, r7 = a[n0 + 4], a[n0 + 5], a[n0 + 6], a[n0 + 7]
    i = 8
    stop = n - (n % 8)
    while i < stop:
        b = n0 + i
        r0 += a[b]
        r1 += a[b + 1]
        r2 += a[b + 2]
        r3 += a[b + 3]
        r4 += a[b + 4]
        r5 += a[b + 5]
        r6 += a[b + 6]
        r7 += a[b + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[n0 + i]
        i += 1
    return res


#: the largest k the kernel's weight sum reproduces (numpy's pairwise sum without recursion)
MAX_K = 128


@nb.njit(cache=True, nogil=True)
def add_reduce(a):
    """``np.add.reduce(a)`` of a 1-D float64 array, the same value."""
    return 0.0 + _pairwise_sum(a, 0, a.size)


@nb.njit(cache=True, nogil=True)
def sq_dists(X, x, mode, out):
    """Squared distances of the rows of X (n, p) to x (p,) into out (n,): ``mode`` 0 as
    ``einsum("ij,ij->i", X − x, X − x)`` sums them (two lanes, then the lanes added), 1 as the
    k-d tree (and scipy's ``cdist_sqeuclidean``) does (sequentially)."""
    n, p = X.shape
    for i in range(n):
        if mode == MODE_BRUTE:
            v0 = 0.0
            v1 = 0.0
            j = 0
            while j + 1 < p:
                t0 = X[i, j] - x[j]
                t1 = X[i, j + 1] - x[j + 1]
                v0 = v0 + t0 * t0
                v1 = v1 + t1 * t1
                j += 2
            if j < p:
                t0 = X[i, j] - x[j]
                v0 = v0 + t0 * t0
            out[i] = 0.0 + (v0 + v1)
        else:
            s = 0.0
            for j in range(p):
                t = X[i, j] - x[j]
                s += t * t
            out[i] = s


@nb.njit(cache=True, nogil=True)
def _k_smallest(d2, k, idx):
    """Indices of the k + 1 smallest entries of d2 (fewer if d2 is shorter) in ascending order
    into idx, ties by index; returns how many were found."""
    n = d2.size
    kk = min(k + 1, n)
    cnt = 0
    for i in range(n):
        v = d2[i]
        if cnt == kk and not v < d2[idx[cnt - 1]]:
            continue
        j = cnt if cnt < kk else kk - 1
        while j > 0 and v < d2[idx[j - 1]]:
            if j < kk:
                idx[j] = idx[j - 1]
            j -= 1
        idx[j] = i
        if cnt < kk:
            cnt += 1
    return cnt


@nb.njit(cache=True, nogil=True)
def idw_one(X, Y, x, k, mode, exact_tol, out):
    """IDWInterpolator.predict_one(x) into out (q,), for a fitted table X (n, p), Y (n, q)
    (``mode``: 0 the brute-force search, n ≤ 256; 1 the k-d tree's answer). Returns False where
    the Python path could pick other neighbours (exact or near ties): nothing is written."""
    n = X.shape[0]
    q = Y.shape[1]
    d2 = np.empty(n)
    sq_dists(X, x, mode, d2)
    if k >= n:  # brute force with k = n: all samples, in table order (tree: not used)
        if mode == MODE_TREE:
            return False
        sel = np.arange(n)
        kk = n
    else:
        idx = np.empty(k + 1, np.int64)
        cnt = _k_smallest(d2, k, idx)
        # ties among the k + 1 nearest: the order (or the set) could differ from numpy's
        for j in range(1, cnt):
            if d2[idx[j]] == d2[idx[j - 1]]:
                return False
        if mode == MODE_TREE and k > 1:
            kth, nxt = d2[idx[k - 1]], d2[idx[k]]
            if nxt - kth <= NEAR_TIE * nxt:
                return False
        sel = idx[:k]
        kk = k
    if kk == 1:
        i0 = sel[0]
        for j in range(q):
            out[j] = Y[i0, j]
        return True
    d = np.empty(kk)
    for j in range(kk):
        d[j] = math.sqrt(d2[sel[j]])
    # exact hit: the first minimum of d (in the order of sel)
    jmin = 0
    for j in range(1, kk):
        if d[j] < d[jmin]:
            jmin = j
    if d[jmin] <= exact_tol:
        i0 = sel[jmin]
        for j in range(q):
            out[j] = Y[i0, j]
        return True
    w = np.empty(kk)
    for j in range(kk):
        w[j] = 1.0 / d[j]
    tot = add_reduce(w)
    for j in range(kk):
        w[j] = w[j] / tot
    Yg = np.empty((kk, q))
    for j in range(kk):
        r = sel[j]
        for c in range(q):
            Yg[j, c] = Y[r, c]
    if q == 1:  # numpy: a (k, 1) operand is a column → a vector dot product
        res = np.empty(1)
        res[0] = np.dot(w, np.ascontiguousarray(Yg[:, 0]))
    else:
        res = np.dot(w, Yg)
    for j in range(q):
        out[j] = res[j]
    return True


@nb.njit(cache=True, nogil=True)
def _dot_mv(A, x):
    """``np.dot(A, x)`` for A (r, c) C-contiguous and x (c,) as numpy computes it: numpy calls
    BLAS by the operands' shapes — one column (x of one entry) is a scalar times A's column
    (``axpy`` into zeros: the products), one row is a vector dot product (``ddot``), else
    ``gemv``; numba's ``np.dot`` makes the same BLAS calls for the last two."""
    r, c = A.shape
    if c == 1:
        out = np.empty(r)
        for i in range(r):
            out[i] = A[i, 0] * x[0]
        return out
    if r == 1:
        out = np.empty(1)
        out[0] = np.dot(np.ascontiguousarray(A[0]), x)
        return out
    return np.dot(A, x)


@nb.njit(cache=True, nogil=True)
def _table(F, I, base):
    offx, offy, n, p, q = I[base], I[base + 1], I[base + 2], I[base + 3], I[base + 4]
    X = F[offx:offx + n * p].reshape((n, p))
    Y = F[offy:offy + n * q].reshape((n, q))
    return X, Y


@nb.njit(cache=True, nogil=True)
def bpp_pd(H, gneg, lo, hi, W, tol, tol_u, u):
    """BoxQP._bpp_pd: block principal pivoting for positive-definite H, the same iterations
    and face solves. W (m,) int64 the start partition (−1 lower, 0 free, +1 upper), modified;
    u (m,) receives the result. Returns True on a verified KKT point, False where the Python
    path leaves pivoting (cap reached, a non-finite face solve)."""
    m = gneg.size
    best = m + 1
    backup = 3
    mtol = -tol
    bad_i = np.empty(m, np.int64)
    bad_w = np.empty(m, np.int64)
    for _ in range(50):
        Fi, Bi = partition(W)
        nf, nb_ = Fi.size, Bi.size
        if nb_ == 0:
            if not np.all(np.isfinite(H)) or not np.all(np.isfinite(gneg)):
                return False
            z = np.linalg.solve(H, gneg)
            for i in range(m):
                u[i] = z[i]
        else:
            uB = np.empty(nb_)
            uB_zero = True
            for j in range(nb_):
                i = Bi[j]
                val = lo[i] if W[i] < 0 else hi[i]
                uB[j] = val
                if val != 0.0 or math.copysign(1.0, val) < 0:
                    uB_zero = False
            for i in range(m):
                u[i] = 0.0
            for j in range(nb_):
                u[Bi[j]] = uB[j]
            if nf:
                rhs = np.empty(nf)
                for j in range(nf):
                    rhs[j] = gneg[Fi[j]]
                if not uB_zero:
                    Hfb = np.empty((nf, nb_))
                    for r in range(nf):
                        for c in range(nb_):
                            Hfb[r, c] = H[Fi[r], Bi[c]]
                    t = _dot_mv(Hfb, uB)
                    for j in range(nf):
                        rhs[j] = rhs[j] - t[j]
                Hff = np.empty((nf, nf))
                for r in range(nf):
                    for c in range(nf):
                        Hff[r, c] = H[Fi[r], Fi[c]]
                if not np.all(np.isfinite(Hff)) or not np.all(np.isfinite(rhs)):
                    return False
                z = np.linalg.solve(Hff, rhs)
                for j in range(nf):
                    u[Fi[j]] = z[j]
        s = 0.0
        for i in range(m):
            s += u[i]
        if not math.isfinite(s):
            return False
        nbad = 0
        clip = False
        for j in range(nf):  # primal feasibility of the free variables
            i = Fi[j]
            x = u[i]
            if x < lo[i]:
                if x < lo[i] - tol_u:
                    bad_i[nbad] = i
                    bad_w[nbad] = -1
                    nbad += 1
                else:
                    clip = True
            elif x > hi[i]:
                if x > hi[i] + tol_u:
                    bad_i[nbad] = i
                    bad_w[nbad] = 1
                    nbad += 1
                else:
                    clip = True
        if nb_:  # dual feasibility of the bound ones
            Hu = np.dot(H, u)
            for i in range(m):
                if W[i] < 0 and Hu[i] - gneg[i] < mtol:
                    bad_i[nbad] = i
                    bad_w[nbad] = 0
                    nbad += 1
            for i in range(m):
                if W[i] > 0 and Hu[i] - gneg[i] > tol:
                    bad_i[nbad] = i
                    bad_w[nbad] = 0
                    nbad += 1
        if nbad == 0:
            if clip:
                for i in range(m):
                    x = u[i] if u[i] >= lo[i] else lo[i]
                    u[i] = x if x <= hi[i] else hi[i]
            return True
        if nbad < best:
            best = nbad
            backup = 3
        elif backup > 0:
            backup -= 1
        else:  # Murty's rule: only the largest infeasible index
            jmax = 0
            for j in range(1, nbad):
                if bad_i[j] > bad_i[jmax]:
                    jmax = j
            bad_i[0] = bad_i[jmax]
            bad_w[0] = bad_w[jmax]
            nbad = 1
        for j in range(nbad):
            W[bad_i[j]] = bad_w[j]
    return False


@nb.njit(cache=True, nogil=True)
def control_step(F, I, rec, q, qd, k):
    """One control step of HierarchicalController.compute at step k of the prepared
    trajectory, from the observed (q, q̇): writes rec[k] = [u, v, v_p, kp, kd] and the new
    u_prev. Returns OK, or FALLBACK where the Python path must decide (nothing written)."""
    d = I[I_D]
    m = I[I_M]
    po = I[I_OFF_P]
    P = F[po:po + P_LEN]
    lo = F[I[I_OFF_LO]:I[I_OFF_LO] + m]
    hi = F[I[I_OFF_HI]:I[I_OFF_HI] + m]
    qr = F[I[I_OFF_TQ] + k * d:I[I_OFF_TQ] + (k + 1) * d]
    qdr = F[I[I_OFF_TQD] + k * d:I[I_OFF_TQD] + (k + 1) * d]
    up = F[I[I_OFF_UPREV]:I[I_OFF_UPREV] + m]
    # R(q)
    if I[I_AVM_VAR]:
        X, Y = _table(F, I, I_LK_AVM)
        Rf = np.empty(d * m)
        if not idw_one(X, Y, q, I[I_LK_AVM + 5], I[I_LK_AVM + 6], P[P_TOL_AVM], Rf):
            return FALLBACK
        R = Rf.reshape((d, m))
    else:
        o = I[I_OFF_RFIX]
        R = F[o:o + d * m].reshape((d, m))
    # gains
    h = P[P_HALFDT]
    if I[I_GAINS_SCHED]:
        X, Y = _table(F, I, I_LK_GAINS)
        f = np.empty(2 * d)
        fh = P[P_FEATH]
        for i in range(d):
            f[i] = q[i]
            f[d + i] = qd[i] * fh
        g = np.empty(2)
        if not idw_one(X, Y, f, I[I_LK_GAINS + 5], I[I_LK_GAINS + 6], P[P_TOL_GAINS], g):
            return FALLBACK
        kp = g[0] * P[P_GSCALE]
        kd = g[1] * (P[P_GSCALE] * P[P_KDSCALE])
    else:
        kp = P[P_KP]
        kd = P[P_KD]
    kdh = kd * h
    if I[I_HAS_CAP] and kdh > P[P_CAP]:
        kdh = P[P_CAP]
        kd = kdh / h
    if I[I_HAS_FLOOR] and kdh < P[P_FLOOR]:
        kdh = P[P_FLOOR] if not I[I_HAS_CAP] else min(P[P_FLOOR], P[P_CAP])
        kd = kdh / h
    v_b = np.empty(d)
    for i in range(d):
        v_b[i] = kp * (qr[i] - q[i]) + kdh * (qdr[i] - qd[i])
    ueq = F[I[I_OFF_UEQ] + k * m:I[I_OFF_UEQ] + (k + 1) * m]
    if I[I_PASSIVE]:
        v_p = np.dot(R, ueq)
    else:
        v_p = np.zeros(d)
    v = np.empty(d)
    for i in range(d):
        v[i] = v_b[i] + v_p[i]
    if I[I_CARRY]:  # R u = v − (A − I) q̇
        if I[I_LK_A + 6] >= 0:
            X, Y = _table(F, I, I_LK_A)
            Af = np.empty(d * d)
            if not idw_one(X, Y, q, I[I_LK_A + 5], I[I_LK_A + 6], P[P_TOL_A], Af):
                return FALLBACK
            A = Af.reshape((d, d))
        else:
            o = I[I_OFF_AFIX]
            A = F[o:o + d * d].reshape((d, d))
        qdc = np.empty(d)
        for i in range(d):
            qdc[i] = qd[i]
        Aq = np.dot(A, qdc)
        v_qp = np.empty(d)
        for i in range(d):
            v_qp[i] = v[i] - (Aq[i] - qd[i])
    else:
        v_qp = v
    upc = np.empty(m)
    for i in range(m):  # = np.minimum(np.maximum(u_prev, lo), hi) (unchanged inside the box)
        x = up[i]
        if not (lo[i] <= x <= hi[i]):
            x = x if x >= lo[i] else lo[i]
            x = x if x <= hi[i] else hi[i]
        upc[i] = x
    if I[I_UNITS] == 1:
        Rflat = R.copy().reshape(d * m)
        n2 = np.dot(Rflat, Rflat) / m
        su = 1.0 / math.sqrt(n2) if n2 > 0 else 1.0
    else:
        su = P[P_UNITS]
    if su == 1.0:
        Rq = np.ascontiguousarray(R)
        vq = v_qp
    else:
        Rq = np.empty((d, m))
        for i in range(d):
            for j in range(m):
                Rq[i, j] = R[i, j] * su
        vq = np.empty(d)
        for i in range(d):
            vq[i] = v_qp[i] * su
    # BoxQP.solve: H = α RᵀR + (β+γ) I and its scale
    alpha, beta, gamma, c = P[P_ALPHA], P[P_BETA], P[P_GAMMA], P[P_C]
    H = np.dot(Rq.T, Rq)
    scale = _hessian_scale(H, alpha, c)
    if scale != scale:
        return FALLBACK
    u = np.empty(m)
    if c > 1e-9 * scale:  # the strictly convex pivoting of BoxQP.solve
        Rtv = np.dot(Rq.T, vq)
        gneg = np.empty(m)
        for i in range(m):
            gneg[i] = Rtv[i] * alpha + gamma * upc[i]
        if I[I_ANCHORED]:
            for i in range(m):
                gneg[i] = gneg[i] + beta * ueq[i]
        if not bpp_pd(H, gneg, lo, hi, warm_partition(upc, lo, hi), 1e-12 * scale * P[P_SPAN], P[P_TOLU], u):
            return FALLBACK
    else:  # β + γ ≈ 0: the general path's pivoting (semidefinite H)
        if not I[I_SEMIDEF]:
            return FALLBACK
        if not qp_semidefinite(Rq, vq, H, scale, upc, ueq, I[I_ANCHORED], alpha, beta, gamma,
                               lo, hi, P[P_SPAN], P[P_TOLU], u):
            return FALLBACK
    row = rec[k]
    for i in range(m):
        row[i] = u[i]
        up[i] = u[i]
    for i in range(d):
        row[m + i] = v[i]
        row[m + d + i] = v_p[i]
    row[m + 2 * d] = kp
    row[m + 2 * d + 1] = kd
    return OK


#: the one signature the rollout calls control_step with (F, I, rec, q, qd, k)
SIGNATURE = "int64(float64[::1], int64[::1], float64[:, ::1], float64[::1], float64[::1], int64)"


def loaded_control_step():
    """:func:`control_step` compiled for :data:`SIGNATURE` (loaded from numba's cache after the
    first build on a machine), so that the rollout's timed loop does not include loading it."""
    if not control_step.signatures:
        control_step.compile(SIGNATURE)
    return control_step


def formula_agrees(X: np.ndarray, mode: int, probes: np.ndarray) -> bool:
    """Whether :func:`sq_dists` reproduces, on table X at the probe points, the squared
    distances the Python lookup computes (mode 0: ``einsum("ij,ij->i")`` of X − x; mode 1: the
    k-d tree's, i.e. scipy's ``cdist_sqeuclidean``), bit for bit."""
    X = np.ascontiguousarray(X, dtype=float)
    out = np.empty(len(X))
    for x in probes:
        x = np.ascontiguousarray(x, dtype=float)
        sq_dists(X, x, mode, out)
        if mode == MODE_BRUTE:
            diff = X - x
            ref = np.einsum("ij,ij->i", diff, diff)
        else:
            from scipy.spatial import cKDTree

            kk = min(8, len(X))
            dd, ii = cKDTree(X).query(x, kk)
            dd, ii = np.atleast_1d(dd), np.atleast_1d(ii)
            if not np.array_equal(np.sqrt(out[ii]), dd):
                return False
            continue
        if not np.array_equal(out, ref):
            return False
    return True


def argpartition_sorts(n: int, k: int) -> bool:
    """Whether ``np.argpartition(a, k − 1)[:k]`` comes out in ascending order for arrays of n
    entries here (numpy's SIMD selection sorts arrays of ≤ 256 entries whole; the scalar
    introselect does so only for k ≤ 3) — checked on random arrays."""
    if k <= 3:
        return True
    if n > 256:
        return False
    rng = np.random.default_rng(12345)
    for _ in range(20):
        a = rng.random(n)
        i = np.argpartition(a, k - 1)[:k]
        if not np.array_equal(i, np.argsort(a, kind="stable")[:k]):
            return False
    return True
