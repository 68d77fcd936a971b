"""The hierarchical trajectory-tracking controller of thesis chapter 5 — one class, five presets.

High level (eq. 5.1, §5.5)::

    v_b = K_P (q_r − q_t) + K_D·(Δt/2)·(q̇_r − q̇_t)        # kd given "before ×Δt/2"
    v_t = v_b + v_p,     v_p = R(q_t)·u_eq(q_r)  if passive else 0

Low level (eq. 5.4 / 5.7)::

    u_t = argmin α‖R(q_t) u − v_t‖² + β‖u‖² + γ‖u − u_{t−1}‖²,   lo ≤ u ≤ hi

Units: q in m, q̇ in m/s, v in m/s (velocity change over one controller step Δt), R in
(m/s) per unit activation. ``kp`` therefore maps a position error (m) to a velocity change
(m/s) per step; the effective velocity gain is ``kd·dt/2`` (dimensionless).

The thesis's five controllers are parameter sets:

============== ========= ============ ======= ===================== ===========
preset          avm       gains        passive alpha, beta, gamma   kp, kd
============== ========= ============ ======= ===================== ===========
baseline        fixed     fixed        False   1, 0, 0               1.9, 7.6
variable_avm    variable  fixed        False   1, 0, 0               1.9, 7.6
smoothed        variable  fixed        False   .984, .014, .002      1.9, 7.6
gain_scheduled  variable  scheduled    False   .984, .014, .002      (table)
passive         variable  scheduled    True    .984, .014, .002      (table)
============== ========= ============ ======= ===================== ===========

(defined once, in ``conf/controller/*.yaml``: each extends the one above it by ``defaults:``;
``motorlab.pipeline.config.presets.controller(name)`` builds one outside the pipeline). Tables are attached with :meth:`HierarchicalController.attach`. In the
pipeline the selection stages replace the presets' numbers: ``select_gains`` (kp, kd of the fixed-
gain presets), ``select_smoothing`` (α, β, γ of ``smoothed``) and ``select_schedule``
(``gains_scale``, ``kd_scale`` and α, β, γ of each scheduled preset; see ``gains_scale``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from numbers import Integral, Real
from typing import TYPE_CHECKING

import numpy as np
from sklearn.base import BaseEstimator

from motorlab._sklearn import Interval, StrOptions
from motorlab.controllers.interp import IDWInterpolator
from motorlab.controllers.qp import BoxQP

if TYPE_CHECKING:
    from motorlab.controllers.compiled_loop import CompiledLoop

__all__ = ["HierarchicalController", "ControlStep"]


@dataclass(frozen=True)
class ControlStep:
    """One controller evaluation: activation u (m,), total command v (d,), feedback v_b,
    passive term v_p, gains kp and kd (kd before ×Δt/2), AVM R (d, m)."""

    u: np.ndarray
    v: np.ndarray
    v_b: np.ndarray
    v_p: np.ndarray
    kp: float
    kd: float
    R: np.ndarray


def _control_step(u, v, v_b, v_p, kp, kd, R) -> ControlStep:
    """ControlStep(u=u, …, R=R) without the frozen-dataclass __init__ (seven
    object.__setattr__ calls): the same object, filled through its instance dict once."""
    step = _new_object(ControlStep)
    step.__dict__.update(u=u, v=v, v_b=v_b, v_p=v_p, kp=kp, kd=kd, R=R)
    return step


_new_object = object.__new__
_dot_flat = np.dot


class HierarchicalController(BaseEstimator):
    """Hierarchical PD + constrained-least-squares controller (thesis ch. 5).

    Parameters
    ----------
    avm : "fixed" | "variable" — one AVM identified at the plant's initial state (§5.1), or the
        IDW mean of the ``avm_k`` nearest tabulated AVMs by position (§5.2).
    avm_k : int — neighbours for the variable AVM (thesis: 3).
    gains : "fixed" | "scheduled" — constant (kp, kd), or the IDW mean of the ``gains_k``
        nearest entries of the gains table in position-velocity space (§5.4).
    kp : float ≥ 0 — position gain (used when gains="fixed"). Thesis: 1.9.
    kd : float ≥ 0 — velocity gain *before* ×Δt/2 (thesis convention; the applied coefficient
        is kd·dt/2). Thesis: 7.6.
    gains_k : int — neighbours for scheduled gains (thesis: 30).
    gains_scale : float > 0 — multiplies the scheduled (kp, kd) (default 1 = Algorithm 3 as
        is). kd_scale : float > 0 — further multiplies the scheduled kd. Not in the thesis:
        Algorithm 3's one-step "ideal" gains are near-deadbeat (kp·Δt/2 + kd·Δt/2 ≈ 1, the
        thesis's own K_P ≈ 2 in per-step units) and lightly damped; on a plant with muscle
        activation dynamics (10 / 40 ms) that chatters. These two factors keep Algorithm 3's
        configuration dependence and let the §5.1.1 automatic selection set the level and the
        damping, like the fixed gains (the ``select_schedule`` stage).
    gains_metric : "standardized" | "dt" — how position and velocity are "scaled comparably"
        in the gains lookup: features [q, q̇·s] with s = RMS std of the table's q over RMS std
        of its q̇ (both halves of equal spread; default), or s = Δt/2 (the displacement a
        velocity change causes over one step — on the finger that makes the velocity half
        ~100× narrower than the position half, i.e. a position-only lookup).
    passive : bool — add the passive-dynamics term v_p = R(q_t)·u_eq(q_r) (§5.5), u_eq by
        1-NN over the converged equilibrium pairs.
    alpha, beta, gamma : float ≥ 0 with α + β + γ = 1 (±1e-6), α > 0 — QP blending weights.
    dt : float — controller step Δt (s). Thesis: 0.003.
    regulariser : "norm" | "equilibrium" — what the β term pulls towards: the thesis's β‖u‖²
        (eq. 5.7), or β‖u − u_eq(q_r)‖² with u_eq the equilibrium activation of the reference
        (the passive term's 1-NN lookup). R is d × m with m > d, so ‖Ru − v‖² leaves
        an (m − d)-dimensional null space; β‖u‖² fills it with small activations, which is not
        where the plant rests, so at a still target the loop settles off it. The anchored term
        makes u_eq the QP's answer when v = R u_eq: at rest on the target the plant gets the
        activation that holds it there.
    ueq_k : int ≥ 1 — neighbours of the equilibrium lookup u_eq(q_r) (the passive term and the
        equilibrium regulariser): 1 = the thesis's nearest neighbour (§5.5); k > 1 the
        inverse-distance-weighted mean of the k nearest equilibrium activations. The muscles
        are redundant (m > d), so neighbouring postures' equilibria can hold very different
        activations: along a moving reference the 1-NN answer jumps from one to the next (on
        the 39,000 tablet pairs by 0.15 per step on average, which is the 2-D circle's
        chatter), while at a fixed posture the muscle forces are affine in u, so a convex
        combination of equilibria of (nearly) the same posture is again (nearly) one.
    qp_units : "si" | "cm" | "relative" — the units the QP's tracking term is written in, i.e.
        what β and γ are relative to: "si" (R in m/s per activation; today's), "cm" (R and v in
        cm/s — the thesis's units, so its 0.984 / 0.014 / 0.002 mean what they meant there;
        the tracking term is 10⁴× larger than in "si"), "relative" (R and v divided by the rms
        column norm of R(q) at each step: β and γ relative to one muscle's ‖R e_i‖², unit-free).
    model : "one_step" | "carry_over" — the one-step model the QP inverts: the thesis's
        q̇_{t+1} = q̇_t + R u_t (a step's activation changes the velocity within that step), or
        the carry-over model q̇_{t+1} = A q̇_t + R u_t identified from the same probes
        (:func:`motorlab.controllers.identify.identify_carry_over`; the avm table's ``A``, interpolated
        like R): the QP then asks R u = v − (A − I) q̇ — what the plant will do anyway in the
        next step is not asked for again.
    kd_eff_max : float > 0, "auto" or None — cap on the applied velocity coefficient kd·Δt/2
        (None: no cap, the thesis). 1 is the one-step model's deadbeat value: a larger
        coefficient asks each step to reverse more than the whole velocity error. "auto" takes
        the cap from the identified carry-over (the avm table's ``A``): min(1, 1/ā) with ā the
        mean of tr(A)/d over the table — a pulse whose velocity keeps growing ā-fold asks for ā
        times less per step, or the velocity loop rings (on the MuJoCo muscles ā ≈ 2 → 0.5;
        Uncapped, Algorithm 3's kd times the selected kd_scale reached kd·Δt/2 ≈ 2.4
        at hold points where the passive controller chattered bang-bang). The recorded kd is
        the applied one.
    ueq_lead : float ≥ 0 — seconds of lead in the equilibrium lookup: u_eq is looked up at
        q_r + ueq_lead·q̇_r instead of q_r (0: at the reference itself, the thesis, which
        "ignore[s] the target velocity"). Not in the thesis. The passive term and the anchor
        hold the plant at rest where u_eq puts its equilibrium; under the muscles' activation
        dynamics and the finger's passive stiffness and damping the plant settles there only
        after a lag, so along a moving reference the equilibrium looked up at q_r trails the
        reference and the feedback has to make up the difference (on the 2-D trial circle the
        passive controller's error grew to 0.076 cm where kp is low). A lead of a few tens of
        ms puts the equilibrium where the reference will be; at a still target (q̇_r = 0) it
        changes nothing.
    kd_eff_min : float ≥ 0 or None — floor on the applied kd·Δt/2 (None or 0: none, the thesis;
        never above the cap). Algorithm 3's NNLS fit puts kd at 0 for many table entries (the
        kd ≥ 0 corner; about a third of the 2-D table), kd_scale leaves 0 at 0, and where the
        lookup averages such entries the velocity loop is undamped.
    """

    _qp: BoxQP | None = None  # built by attach(); None = no tables yet
    #: motorlab plan builds it (cheap: parameters only) and calls check_params(), so
    #: alpha + beta + gamma = 1 is checked before anything runs, as attach() would check it
    _check_at_plan_ = True

    # scikit-learn's constraint system: checked by BaseEstimator._validate_params in
    # check_params() and by pipeline.schema at compose time (the same code).
    _parameter_constraints = {
        "avm": [StrOptions({"fixed", "variable"})],
        "avm_k": [Interval(Integral, 1, 10_000, closed="both")],
        "gains": [StrOptions({"fixed", "scheduled"})],
        "kp": [Interval(Real, 0.0, 1e9, closed="both")],
        "kd": [Interval(Real, 0.0, 1e9, closed="both")],
        "gains_k": [Interval(Integral, 1, 100_000, closed="both")],
        "gains_scale": [Interval(Real, 1e-9, 1e9, closed="both")],
        "kd_scale": [Interval(Real, 1e-9, 1e9, closed="both")],
        "gains_metric": [StrOptions({"dt", "standardized"})],
        "passive": ["boolean"],
        "alpha": [Interval(Real, 0.0, 1.0, closed="both")],
        "beta": [Interval(Real, 0.0, 1.0, closed="both")],
        "gamma": [Interval(Real, 0.0, 1.0, closed="both")],
        "dt": [Interval(Real, 1e-6, 1.0, closed="both")],
        "regulariser": [StrOptions({"norm", "equilibrium"})],
        "qp_units": [StrOptions({"si", "cm", "relative"})],
        "model": [StrOptions({"one_step", "carry_over"})],
        "kd_eff_max": [Interval(Real, 0.0, None, closed="neither"), StrOptions({"auto"}), None],
        "ueq_k": [Interval(Integral, 1, 100_000, closed="both")],
        "kd_eff_min": [Interval(Real, 0.0, None, closed="left"), None],
        "ueq_lead": [Interval(Real, 0.0, 10.0, closed="both")],
    }

    def __init__(self, *, avm: str = "variable", avm_k: int = 3, gains: str = "fixed",
                 kp: float = 1.9, kd: float = 7.6, gains_k: int = 30,
                 gains_scale: float = 1.0, kd_scale: float = 1.0,
                 gains_metric: str = "standardized", passive: bool = False,
                 alpha: float = 1.0, beta: float = 0.0, gamma: float = 0.0,
                 dt: float = 0.003, regulariser: str = "norm", qp_units: str = "si",
                 model: str = "one_step", kd_eff_max: float | str | None = None,
                 ueq_k: int = 1, kd_eff_min: float | None = None, ueq_lead: float = 0.0):
        self.avm = avm
        self.avm_k = avm_k
        self.gains = gains
        self.kp = kp
        self.kd = kd
        self.gains_k = gains_k
        self.gains_scale = gains_scale
        self.kd_scale = kd_scale
        self.gains_metric = gains_metric
        self.passive = passive
        self.alpha = alpha
        self.beta = beta
        self.gamma = gamma
        self.dt = dt
        self.regulariser = regulariser
        self.qp_units = qp_units
        self.model = model
        self.kd_eff_max = kd_eff_max
        self.ueq_k = ueq_k
        self.kd_eff_min = kd_eff_min
        self.ueq_lead = ueq_lead

    # -- parameters: scikit-learn's contract ------------------------------------------------
    # __init__ only stores; get_params / set_params / __repr__ are BaseEstimator's and
    # sklearn.base.clone gives an unattached copy (the tables are fitted state: for a copy with
    # the same tables, ``clone(c).attach(**c.tables_)``). set_params does not rebuild the
    # tables' lookups: call attach() again, as one refits a scikit-learn estimator.
    def check_params(self) -> "HierarchicalController":
        """Check the parameters: each against ``_parameter_constraints`` and
        α + β + γ = 1 (±1e-6) with α > 0; raises ValueError naming the parameter. Called by
        :meth:`attach` and at plan time (``_check_at_plan_``); returns self."""
        self._validate_params()
        s = self.alpha + self.beta + self.gamma
        if abs(s - 1.0) > 1e-6:
            raise ValueError(f"HierarchicalController: alpha + beta + gamma must equal 1, got "
                             f"alpha={self.alpha}, beta={self.beta}, gamma={self.gamma} "
                             f"(sum {s:.6g})")
        if self.alpha <= 0:
            raise ValueError("HierarchicalController: alpha must be > 0 (with alpha=0 the "
                             "activation ignores the velocity command)")
        return self

    # -- tables -----------------------------------------------------------------------------
    def attach(self, *, avm_table: dict, gains_table: dict | None = None,
               equilibria: dict | None = None,
               bounds: tuple[np.ndarray, np.ndarray] | None = None) -> "HierarchicalController":
        """Give the controller its identified tables; returns self.

        Parameters
        ----------
        avm_table : dict with ``q`` (n, d) and ``R`` (n, d, m) (variable AVM) and/or
            ``R_init`` (d, m) (fixed AVM; the AVM at the plant's initial state). A bare
            ``{"R": (d, m)}`` is accepted as a fixed AVM.
        gains_table : dict with ``q`` (n, d), ``qd`` (n, d), ``kp`` (n,), ``kd`` (n,) (kd before
            ×Δt/2); required when gains="scheduled".
        equilibria : dict with ``u`` (n, m), ``q`` (n, d), optional ``converged`` (n,);
            required when passive=True.
        bounds : (lo, hi) activation bounds (m,); default [0, 1]^m.
        """
        self.check_params()
        if avm_table is None:
            raise ValueError("HierarchicalController.attach: avm_table is required")
        self.tables_ = dict(avm_table=avm_table, gains_table=gains_table,
                            equilibria=equilibria, bounds=bounds)
        R = np.asarray(avm_table.get("R_init", avm_table.get("R")), dtype=float)
        m = R.shape[-1]
        if bounds is None:
            lo, hi = np.zeros(m), np.ones(m)
        else:
            lo, hi = (np.broadcast_to(np.asarray(b, float), (m,)).copy() for b in bounds)
        self.lo_, self.hi_ = lo, hi
        self.n_muscles_ = m
        self._build_lookups()
        return self

    def _build_lookups(self) -> None:
        self._ueq_cache: dict[bytes, np.ndarray] = {}
        self._qp = None  # the per-step solver; set last, once the tables are valid
        tables = getattr(self, "tables_", None)
        if tables is None:
            return
        at, gt, eq = tables["avm_table"], tables["gains_table"], tables["equilibria"]
        self._avm_lookups(at)
        self._gains_lookup(gt)
        self._equilibrium_lookup(eq)
        self._units = {"si": 1.0, "cm": 100.0}.get(self.qp_units)  # None: relative
        self._kd_cap = self._kd_cap_value(at)
        #: the applied cap on kd·Δt/2 ("auto" resolved; None: no cap)
        self.kd_eff_cap_ = None if self._kd_cap is None else float(self._kd_cap)
        self._half_dt = self.dt / 2.0
        self._zeros_m = np.zeros(self.n_muscles_)
        self._lo_l, self._hi_l = self.lo_.tolist(), self.hi_.tolist()
        self._qp = BoxQP(self.n_muscles_, alpha=self.alpha, beta=self.beta, gamma=self.gamma,
                         lo=self.lo_, hi=self.hi_)
        # compute()'s quick "u_prev inside the box" test: the interval common to all muscles
        self._lo_max, self._hi_min = max(self._lo_l), min(self._hi_l)

    def _avm_lookups(self, at: dict) -> None:
        """R(q) (fixed, or the IDW lookup of the AVM table) and, for the carry-over model, A(q)."""
        if self.avm == "fixed":
            R = at.get("R_init")
            if R is None:
                R = at["R"]
                if np.ndim(R) == 3:
                    raise ValueError("HierarchicalController(avm='fixed') needs avm_table "
                                     "['R_init'] (d, m) (the AVM at the initial state)")
            self.R_fixed_ = np.asarray(R, dtype=float)
            self.avm_interp_ = None
        else:
            if "q" not in at or np.ndim(at["R"]) != 3:
                raise ValueError("HierarchicalController(avm='variable') needs avm_table with "
                                 "'q' (n, d) and 'R' (n, d, m)")
            self.avm_interp_ = IDWInterpolator(k=self.avm_k).fit(at["q"], at["R"])
            self.R_fixed_ = None
        self.A_fixed_ = self.a_interp_ = None
        if self.model == "carry_over":
            key = "A_init" if self.avm == "fixed" else "A"
            if key not in at:
                raise ValueError(f"HierarchicalController(model='carry_over', avm={self.avm!r}) "
                                 f"needs avm_table[{key!r}] (the carry-over matrices: "
                                 "motorlab.stages.identify.avm_table(carry_over=True))")
            if self.avm == "fixed":
                self.A_fixed_ = np.asarray(at["A_init"], dtype=float)
            else:
                self.a_interp_ = IDWInterpolator(k=self.avm_k).fit(at["q"], at["A"])

    def _gains_lookup(self, gt: dict | None) -> None:
        """The gains schedule's IDW lookup over [q, q̇·s] (``gains='scheduled'``), else None."""
        if self.gains == "scheduled":
            if gt is None:
                raise ValueError("HierarchicalController(gains='scheduled') needs a gains_table "
                                 "(q, qd, kp, kd)")
            self._feat_h = self._velocity_feature_scale(gt)
            X = self._gains_features(gt["q"], gt["qd"])
            Y = np.column_stack([gt["kp"], gt["kd"]])
            self.gains_interp_ = IDWInterpolator(k=self.gains_k).fit(X, Y)
        else:
            self.gains_interp_ = None

    def _equilibrium_lookup(self, eq: dict | None) -> None:
        """u_eq(q): the equilibrium table's IDW lookup, for the passive term and the anchor."""
        self._anchored = self.regulariser == "equilibrium" and self.beta > 0
        if self.passive or self._anchored:
            if eq is None:
                need = ("passive=True" if self.passive else
                        "regulariser='equilibrium' (with beta > 0)")
                raise ValueError(f"HierarchicalController({need}) needs equilibria "
                                 "(u, q, converged)")
            ok = np.asarray(eq.get("converged", np.ones(len(eq["q"]), bool)), dtype=bool)
            qe = np.asarray(eq["q"], float)
            ok &= np.all(np.isfinite(qe), axis=1)
            if not ok.any():
                raise ValueError("HierarchicalController: no converged equilibrium pairs "
                                 "(the passive term and the equilibrium regulariser need them)")
            self.eq_interp_ = IDWInterpolator(k=int(self.ueq_k)).fit(
                qe[ok], np.asarray(eq["u"], float)[ok])
        else:
            self.eq_interp_ = None

    def _kd_cap_value(self, at: dict):
        """The cap on kd·Δt/2: a number, None, or ``auto`` = min(1, 1/ā) of the carry-over."""
        cap = self.kd_eff_max
        if self.kd_eff_max == "auto":
            A = at.get("A", at.get("A_init"))
            if A is None:
                raise ValueError("HierarchicalController(kd_eff_max='auto') needs the avm table's "
                                 "carry-over matrices 'A' (stages.identify.avm_table("
                                 "carry_over=True)); or give a number")
            A = np.asarray(A, dtype=float).reshape(-1, *np.shape(A)[-2:])
            a_bar = float(np.mean(np.trace(A, axis1=1, axis2=2))) / A.shape[-1]
            cap = min(1.0, 1.0 / a_bar) if a_bar > 0 else 1.0
        return cap

    def _gains_features(self, q, qd) -> np.ndarray:
        """Gains-lookup features [q, q̇·s] (…, 2d), s = ``_feat_h`` (see ``gains_metric``)."""
        return np.concatenate([np.asarray(q, float), np.asarray(qd, float) * self._feat_h],
                              axis=-1)

    def _velocity_feature_scale(self, gt) -> float:
        """Seconds multiplying q̇ in the gains lookup's features [q, q̇·s]."""
        if self.gains_metric == "dt":
            return self.dt / 2.0
        q = np.asarray(gt["q"], float)
        qd = np.asarray(gt["qd"], float)
        sq = float(np.sqrt(np.mean(np.var(q, axis=0))))
        sv = float(np.sqrt(np.mean(np.var(qd, axis=0))))
        return sq / sv if sv > 0 and sq > 0 else self.dt / 2.0

    # -- control ----------------------------------------------------------------------------
    def avm_at(self, q: np.ndarray) -> np.ndarray:
        """AVM R(q) (d, m)."""
        if self.avm_interp_ is None:
            return self.R_fixed_
        return self.avm_interp_.predict_one(q)

    def gains_at(self, q: np.ndarray, qd: np.ndarray) -> tuple[float, float]:
        """(kp, kd) at state (q, q̇), kd before ×Δt/2."""
        if self.gains_interp_ is None:
            return float(self.kp), float(self.kd)
        kp, kd = self.gains_interp_.predict_one(self._gains_features(q, qd))
        return float(kp) * self.gains_scale, float(kd) * self.gains_scale * self.kd_scale

    def compute(self, q, qd, q_ref, qd_ref, u_prev=None) -> ControlStep:
        """Evaluate the controller at one step (see module docstring).

        The per-step hot path: everything step-invariant (tables, QP weights and bounds,
        Δt/2) was validated and prepared in :meth:`attach`.
        """
        qp = self._qp
        if qp is None:
            raise RuntimeError("HierarchicalController: call attach(avm_table=...) before use")
        q = np.asarray(q, float)
        qd = np.asarray(qd, float)
        qr = np.asarray(q_ref, float)
        qdr = np.asarray(qd_ref, float)
        # Elementwise arithmetic on the d = 3 vectors is done in Python floats: the same IEEE
        # operations in the same order as the numpy expressions they replace (identical
        # values), without numpy's per-call overhead.
        small = qr.shape == q.shape == qdr.shape == qd.shape and q.ndim == 1
        ql, qdl = (q.tolist(), qd.tolist()) if small else (None, None)
        ai = self.avm_interp_
        R = self.R_fixed_ if ai is None else ai.predict_one(q)
        kp, kd, kdh = self._feedback_gains(q, qd, ql, qdl)
        if small:  # v_b = kp (q_r − q) + kd·Δt/2 (q̇_r − q̇)
            v_b = np.array([kp * (a - b) + kdh * (c - e)
                            for a, b, c, e in zip(qr.tolist(), ql, qdr.tolist(), qdl)])
        else:  # broadcasting (or its error) as before
            v_b = kp * (qr - q) + kdh * (qdr - qd)
        u_eq = None
        if self.eq_interp_ is not None:
            xq = qr if not self.ueq_lead else self._ueq_point(qr, qdr)
            u_eq = self._ueq_cache.get(xq.tobytes())
            if u_eq is None:
                u_eq = self.eq_interp_.predict_one(xq)
        if self.passive:
            # = R @ u_eq; for the interpolated R (a new C-contiguous float64 array) np.dot
            # makes the same BLAS gemv call with less overhead
            v_p = R @ u_eq if ai is None else np.dot(R, u_eq)
        else:
            v_p = np.zeros(v_b.shape)  # = np.zeros_like(v_b) (float64), without its wrapper
        v = v_b + v_p
        if self.model == "carry_over":  # R u = v − (A − I) q̇
            A = self.A_fixed_ if self.a_interp_ is None else self.a_interp_.predict_one(q)
            v_qp = v - (A @ qd - qd)
        else:
            v_qp = v
        u = self._solve(qp, R, v_qp, u_prev, u_eq)
        return _control_step(u, v, v_b, v_p, kp, kd, R)

    def _feedback_gains(self, q, qd, ql, qdl) -> tuple[float, float, float]:
        """(kp, kd, kd·Δt/2) at the observed state: fixed or scheduled, kd·Δt/2 capped and
        floored; ``ql``, ``qdl``: q and q̇ as lists (d-vectors), else None."""
        small = ql is not None
        h = self._half_dt
        gi = self.gains_interp_
        if gi is None:
            kp, kd = float(self.kp), float(self.kd)
        else:
            # self._gains_features(q, qd), inlined
            fh = self._feat_h
            f = np.array(ql + [x * fh for x in qdl]) if small else np.concatenate((q, qd * fh))
            kp, kd = gi.predict_one(f).tolist()
            kp *= self.gains_scale
            kd *= self.gains_scale * self.kd_scale
        kdh = kd * h
        cap = self._kd_cap
        if cap is not None and kdh > cap:
            kdh = float(cap)
            kd = kdh / h
        floor = self.kd_eff_min
        if floor is not None and kdh < floor:
            kdh = float(floor) if cap is None else min(float(floor), float(cap))
            kd = kdh / h
        return kp, kd, kdh

    def _solve(self, qp, R, v_qp, u_prev, u_eq) -> np.ndarray:
        """The QP of eq. 5.4 / 5.7 at this step: u_prev clipped into the box, the anchor (with
        the equilibrium regulariser) and the units of β, γ."""
        up = self._zeros_m if u_prev is None else np.asarray(u_prev, float)
        upl = up.tolist()
        # all of u_prev in [max lo, min hi] ⇒ each entry in its [lo_i, hi_i]: the quick test;
        # else the per-muscle one (clipping leaves in-box entries' values unchanged anyway)
        if not (self._lo_max <= min(upl, default=0.0) and max(upl, default=0.0) <= self._hi_min
                or all(lo_i <= x <= hi_i for x, lo_i, hi_i in zip(upl, self._lo_l, self._hi_l))):
            up = np.minimum(np.maximum(up, self.lo_), self.hi_)  # = np.clip(up, lo, hi)
        anchor = u_eq if self._anchored else None
        su = self._units
        if su is None:  # relative: R / rms column norm (β, γ relative to one muscle's ‖R e_i‖²)
            n2 = float(_dot_flat(R.ravel(), R.ravel())) / self.n_muscles_
            su = 1.0 / math.sqrt(n2) if n2 > 0 else 1.0
        if su == 1.0:
            u = (qp.solve(R, v_qp, up, anchor=anchor) if anchor is not None
                 else qp.solve(R, v_qp, up))
        else:
            u = qp.solve(R * su, v_qp * su, up, anchor=anchor)
        return u

    def _ueq_point(self, q_ref, qd_ref) -> np.ndarray:
        """Where u_eq is looked up: q_r + ueq_lead·q̇_r (elementwise, so a batch of rows gives
        each row's value bit for bit); q_r itself without a lead."""
        q_ref = np.asarray(q_ref, float)
        if not self.ueq_lead:
            return q_ref
        return q_ref + float(self.ueq_lead) * np.asarray(qd_ref, float)

    def ueq_points(self, q_refs: np.ndarray, qd_refs: np.ndarray | None = None) -> np.ndarray:
        """The u_eq lookup points (T, d) of a trajectory (see ``ueq_lead``)."""
        if self.ueq_lead and qd_refs is None:
            raise ValueError("HierarchicalController(ueq_lead > 0): the lookup needs the "
                             "reference velocities (prepare(q_refs, qd_refs))")
        return self._ueq_point(q_refs, qd_refs)

    def prepare(self, q_refs: np.ndarray,
                qd_refs: np.ndarray | None = None) -> "HierarchicalController":
        """Precompute the passive term's equilibrium activations for known targets (T, d)
        (and their velocities, needed with ``ueq_lead``) in one batched query — an exact
        cache, the same values compute() would find."""
        if getattr(self, "eq_interp_", None) is not None:
            if self.ueq_lead and qd_refs is None:
                return self  # compute() looks each one up
            X = self.ueq_points(np.asarray(q_refs, float), qd_refs)
            U = self.eq_interp_.predict(X)
            self._ueq_cache = {x.tobytes(): u for x, u in zip(X, U)}
        return self

    def compiled_loop(self, q_refs: np.ndarray, qd_refs: np.ndarray, u_prev: np.ndarray,
                      compiled: bool | None = None) -> "CompiledLoop | None":
        """The compiled per-step path for a rollout along (q_refs, qd_refs) (T, d) starting from
        activation ``u_prev``: a :class:`CompiledLoop` whose :meth:`CompiledLoop.step` computes
        what :meth:`compute` computes, bit for bit (``controllers/_compiled.py``), or None where
        it does not apply — numba missing or disabled (``MOTORLAB_COMPILED=0``), fixed variables in
        the QP (lo ≥ hi somewhere), a lookup whose neighbour
        order numpy does not give sorted here, or distance formulas that do not reproduce
        numpy's on these tables. ``compiled``: True always, False never, None by
        ``MOTORLAB_COMPILED`` (default: automatic, :data:`CompiledLoop.AUTO_AFTER_STEPS`). Call
        after :meth:`prepare` (the u_eq rows are read from its cache)."""
        from motorlab.controllers.compiled_loop import CompiledLoop

        return CompiledLoop.build(self, q_refs, qd_refs, u_prev, compiled)

    def act(self, q, qd, q_ref, qd_ref, u_prev=None) -> np.ndarray:
        """Activation u_t (m,) for state (q, q̇), reference (q_r, q̇_r) and previous u."""
        return self.compute(q, qd, q_ref, qd_ref, u_prev).u

