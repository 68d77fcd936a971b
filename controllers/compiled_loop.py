"""The compiled control step of one rollout (:meth:`~motorlab.controllers.hierarchical.
HierarchicalController.compiled_loop`): the arrays the numba kernel (``controllers/_compiled.py``)
reads, built once per rollout, and the per-step call with its hand-over to the Python path."""
from __future__ import annotations

import os
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from motorlab.controllers.hierarchical import HierarchicalController

class CompiledLoop:
    """The compiled control step of one rollout (see :meth:`HierarchicalController.compiled_loop`).

    ``step(k, q, qd)`` runs the kernel for step k of the prepared trajectory from the observed
    (q, q̇): it writes ``rec[k]`` = [u (m), v (d), v_p (d), kp, kd] and keeps u as the next
    step's u_prev; where the kernel hands over (ties in a lookup; in the QP the primal active set,
    lstsq, a near-singular Gram matrix, non-finite values) the
    controller's own :meth:`~HierarchicalController.compute` runs that step instead and its
    values are written the same way. Returns u (a view of rec[k, :m]). ``n_fallback`` counts
    the steps the Python path ran."""

    __slots__ = ("ctrl", "F", "I", "rec", "u_prev", "kernel", "tq", "tqd", "d", "m",
                 "n_fallback", "cols")

    #: Python control steps a process runs before it loads the compiled step when the choice
    #: is automatic: loading costs about a second (numba's import and its cached machine
    #: code) and each compiled step saves about 50 µs, so a process pays for the load only
    #: once it has spent about as long in Python steps (a selection stage's many rollouts, a
    #: thesis-scale run) — never more than twice the better choice's time
    AUTO_AFTER_STEPS = 20_000
    _python_steps = 0  # Python control steps run in this process so far (auto mode)

    @staticmethod
    def mode(compiled: bool | None = None) -> str:
        """"off", "on" or "auto": ``compiled`` False / True, else ``MOTORLAB_COMPILED``
        (0 / 1; unset or "auto": automatic, see :data:`AUTO_AFTER_STEPS`); "off" without
        numba."""

        if compiled is None:
            env = os.environ.get("MOTORLAB_COMPILED", "auto").strip().lower()
            want = ("off" if env in ("0", "false", "no", "off") else
                    "on" if env in ("1", "true", "yes", "on") else "auto")
        else:
            want = "on" if compiled else "off"
        if want == "off":
            return want
        try:
            import numba  # noqa: F401  (motorlab: optional speed-up, results identical)
        except ImportError:
            return "off"
        return want

    @classmethod
    def build(cls, ctrl: HierarchicalController, q_refs, qd_refs, u_prev,
              compiled: bool | None = None):
        qp = ctrl._qp
        if qp is None:
            return None
        mode = cls.mode(compiled)
        if mode == "off":
            return None
        if mode == "auto" and CompiledLoop._python_steps < cls.AUTO_AFTER_STEPS:
            CompiledLoop._python_steps += len(q_refs)
            return None
        if not qp._box_ok:
            return None  # fixed variables (lo = hi): every step takes the general path
        q_refs = np.ascontiguousarray(q_refs, dtype=float)
        qd_refs = np.ascontiguousarray(qd_refs, dtype=float)
        T, d = q_refs.shape
        m = ctrl.n_muscles_
        if d < 2 or m < 2:  # numpy's np.dot picks other BLAS calls for vectors of one entry
            return None
        from motorlab.controllers import _compiled as K

        kernel = _kernel(K, wait=mode == "on")
        if kernel is None:
            return None   # another process is compiling the kernel: this rollout in Python
        packed = _buffers(K, ctrl, qp, q_refs, qd_refs, u_prev)
        if packed is None:
            return None
        self = cls()
        self.ctrl = ctrl
        self.F, self.I = packed
        I = self.I
        o = int(I[K.I_OFF_UPREV])
        self.u_prev = self.F[o:o + m]  # a view: the kernel's u_prev slot
        self.rec = np.full((T, m + 2 * d + 2), np.nan)
        self.cols = {"command": self.rec[:, :m], "velocity_command": self.rec[:, m:m + d],
                     "passive_command": self.rec[:, m + d:m + 2 * d],
                     "kp": self.rec[:, m + 2 * d], "kd": self.rec[:, m + 2 * d + 1]}
        self.kernel = kernel
        self.tq, self.tqd = q_refs, qd_refs
        self.d, self.m = d, m
        self.n_fallback = 0
        return self

    def step(self, k: int, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        if self.kernel(self.F, self.I, self.rec, q, qd, k):
            self._fallback(k, q, qd)
        return self.rec[k, :self.m]

    def _fallback(self, k: int, q: np.ndarray, qd: np.ndarray) -> None:
        """Step k by the controller's Python compute(), written as the kernel writes it."""
        self.n_fallback += 1
        s = self.ctrl.compute(q, qd, self.tq[k], self.tqd[k], self.u_prev.copy())
        m, d = self.m, self.d
        row = self.rec[k]
        row[:m] = s.u
        row[m:m + d] = s.v
        row[m + d:m + 2 * d] = s.v_p
        row[m + 2 * d] = s.kp
        row[m + 2 * d + 1] = s.kd
        self.u_prev[:] = s.u


def _kernel(K, wait: bool):
    """:func:`~motorlab.controllers._compiled.control_step`, compiled for its signature in this
    process (loaded from numba's cache, or compiled and cached: about 19 s on a machine whose
    cache is cold — a fresh install). One process of a machine compiles at a time: while another
    holds the lock (the stage workers of a first run reach the kernel at about the same time),
    ``wait=False`` returns None at once — the caller runs this rollout in Python (the same
    values) and asks again at the next — so that the second worker keeps working instead of
    compiling the same code twice; ``wait=True`` (compiled=True) waits for the lock and then
    loads what the other process cached."""
    if K.control_step.signatures:
        return K.control_step
    try:
        import fcntl
    except ImportError:   # no flock (Windows): each process compiles or loads on its own
        return K.loaded_control_step()
    import hashlib
    import tempfile
    from pathlib import Path

    where = hashlib.sha256(str(Path(K.__file__).resolve()).encode()).hexdigest()[:16]
    try:
        fd = os.open(Path(tempfile.gettempdir()) / f"motorlab-kernel-{where}.lock", os.O_CREAT | os.O_RDWR, 0o666)
    except OSError:
        return K.loaded_control_step()
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX if wait else fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            return None
        return K.loaded_control_step()
    finally:
        os.close(fd)   # releases the lock


def _buffers(K, ctrl: HierarchicalController, qp, q_refs: np.ndarray, qd_refs: np.ndarray,
             u_prev) -> tuple[np.ndarray, np.ndarray] | None:
    """The kernel's buffers (F float64: every table and parameter; I int64: offsets and flags)
    for a rollout of ``ctrl`` along (q_refs, qd_refs) from ``u_prev``, or None where a table is
    not in the form the kernel reproduces bit for bit (then the rollout runs in Python)."""
    T, d = q_refs.shape
    m = ctrl.n_muscles_
    lookups = []  # (I slot, interpolator, value width)
    if ctrl.avm_interp_ is not None:
        lookups.append((K.I_LK_AVM, ctrl.avm_interp_))
    if ctrl.gains_interp_ is not None:
        lookups.append((K.I_LK_GAINS, ctrl.gains_interp_))
    if ctrl.a_interp_ is not None:
        lookups.append((K.I_LK_A, ctrl.a_interp_))
    segs: list[np.ndarray] = []
    off = [0]

    def put(a) -> int:
        a = np.ascontiguousarray(a, dtype=float).ravel()
        o = off[0]
        segs.append(a)
        off[0] += a.size
        return o

    I = np.zeros(K.I_LEN, dtype=np.int64)
    I[K.I_LK_A + 6] = -1
    if not _pack_lookups(K, lookups, I, put):
        return None
    if ctrl.avm_interp_ is None:
        R = ctrl.R_fixed_
        if not (R.dtype == np.float64 and R.flags.c_contiguous and R.shape == (d, m)):
            return None
        I[K.I_OFF_RFIX] = put(R)
    if ctrl.model == "carry_over" and ctrl.a_interp_ is None:
        A = ctrl.A_fixed_
        if not (A.dtype == np.float64 and A.shape == (d, d)):
            return None
        I[K.I_OFF_AFIX] = put(A)
    I[K.I_OFF_LO] = put(qp.lo)
    I[K.I_OFF_HI] = put(qp.hi)
    I[K.I_OFF_TQ] = put(q_refs)
    I[K.I_OFF_TQD] = put(qd_refs)
    if ctrl.eq_interp_ is not None:
        cache = ctrl._ueq_cache
        pts = ctrl.ueq_points(q_refs, qd_refs)  # q_refs itself without a lead
        rows = [cache.get(x.tobytes()) for x in pts]
        if any(r is None for r in rows):
            return None
        I[K.I_OFF_UEQ] = put(np.asarray(rows, dtype=float).reshape(T, m))
    else:
        I[K.I_OFF_UEQ] = put(np.zeros((T, m)))
    up = np.minimum(np.maximum(np.asarray(u_prev, float), ctrl.lo_), ctrl.hi_) \
        if u_prev is not None else np.zeros(m)
    # u_prev as given (compute() clips a copy; the kernel does the same with its slot)
    I[K.I_OFF_UPREV] = put(np.asarray(u_prev, float) if u_prev is not None else up)
    I[K.I_OFF_P] = put(_param_vector(K, ctrl, qp))
    _set_flags(K, I, ctrl, d, m)
    # β + γ ≈ 0 (every step, or where the scale makes it so): the semidefinite pivoting,
    # once it has been seen to give numpy's values here
    from motorlab.controllers._compiled_semidefinite import semidefinite_agrees

    I[K.I_SEMIDEF] = semidefinite_agrees(d, m, qp.lo, qp.hi)
    return (np.concatenate(segs) if segs else np.zeros(1)), I


def _pack_lookups(K, lookups, I, put) -> bool:
    """Each IDW lookup's points and values into the kernel's arrays (``put``) and its slot of
    ``I``; False where the kernel would not give the Python lookup's values bit for bit."""
    for slot, it in lookups:
        n, p = it.X_.shape
        k = it.k_
        mode = K.MODE_TREE if it._use_tree else K.MODE_BRUTE
        if k > K.MAX_K:
            return False
        if mode == K.MODE_BRUTE and 1 < k < n and not K.argpartition_sorts(n, k):
            return False
        if it._yshape != it.Y_.shape[1:] or it._Yflat.shape[0] != n:
            return False
        probes = it._probes()
        if not K.formula_agrees(it.X_, mode, probes):
            return False
        I[slot:slot + K.LK_LEN] = (put(it.X_), put(it._Yflat), n, p, it._Yflat.shape[1],
                                   k, mode)
    return True


def _param_vector(K, ctrl, qp) -> np.ndarray:
    """The controller's and the QP's scalars, at the kernel's ``P_*`` slots."""
    cap, floor = ctrl._kd_cap, ctrl.kd_eff_min
    su = ctrl._units
    P = np.zeros(K.P_LEN)
    P[[K.P_ALPHA, K.P_BETA, K.P_GAMMA, K.P_C]] = qp.alpha, qp.beta, qp.gamma, qp._c
    P[K.P_KP], P[K.P_KD] = float(ctrl.kp), float(ctrl.kd)
    P[K.P_GSCALE], P[K.P_KDSCALE] = ctrl.gains_scale, ctrl.kd_scale
    P[K.P_FEATH] = getattr(ctrl, "_feat_h", 0.0)
    P[K.P_HALFDT] = ctrl._half_dt
    P[K.P_CAP] = 0.0 if cap is None else float(cap)
    P[K.P_FLOOR] = 0.0 if floor is None else float(floor)
    P[K.P_UNITS] = 1.0 if su is None else float(su)
    for slot, tol_slot in ((K.I_LK_AVM, K.P_TOL_AVM), (K.I_LK_GAINS, K.P_TOL_GAINS),
                           (K.I_LK_A, K.P_TOL_A)):
        it = {K.I_LK_AVM: ctrl.avm_interp_, K.I_LK_GAINS: ctrl.gains_interp_,
              K.I_LK_A: ctrl.a_interp_}[slot]
        P[tol_slot] = 0.0 if it is None else float(it.exact_tol)
    P[K.P_SPAN], P[K.P_TOLU] = qp._span, qp._tol_u
    return P


def _set_flags(K, I, ctrl, d: int, m: int) -> None:
    """Sizes and the controller's options, at the kernel's ``I_*`` flag slots."""
    I[K.I_D], I[K.I_M] = d, m
    I[K.I_AVM_VAR] = ctrl.avm_interp_ is not None
    I[K.I_GAINS_SCHED] = ctrl.gains_interp_ is not None
    I[K.I_PASSIVE] = bool(ctrl.passive)
    I[K.I_ANCHORED] = bool(ctrl._anchored)
    I[K.I_CARRY] = ctrl.model == "carry_over"
    I[K.I_UNITS] = ctrl._units is None
    I[K.I_HAS_CAP] = ctrl._kd_cap is not None
    I[K.I_HAS_FLOOR] = ctrl.kd_eff_min is not None
    I[K.I_HAS_UEQ] = ctrl.eq_interp_ is not None
