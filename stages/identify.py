"""Stages of thesis ch. 5 identification: the AVM table (§5.2) and the gains table (§5.4).

Pure functions per the contract in :mod:`motorlab.stages.common`: keyword-only, the plant arrives
instantiated, randomness from ``rng``, progress via the ``progress`` factory, no I/O.
"""
from __future__ import annotations

from contextlib import contextmanager
from typing import Iterator, Sequence

import numpy as np

from motorlab.controllers.identify import (
    DURATIONS_MS,
    avm_interpolator,
    avm_locations,
    estimate_gains,
    extra_gain_activations,
    gains_locations,
    identify_avm,
    identify_carry_over,
    maximin_lhs,
    pulse_response,
    state_config,
)
from motorlab.stages.common import fig_to_png, null_progress

__all__ = ["avm_table", "gains_table", "location_figures", "step_response_figure"]


@contextmanager
def _design_box(plant, bounds: dict | None) -> Iterator[None]:
    """Within the block, ``plant.activation_bounds()`` is the design range (``bounds``: the
    ``design_range`` stage's ``low`` / ``high``), so the identification designs (AVM and gains
    locations, the extra gains activations' clipping) draw in the same box as the training
    design. ``None``: unchanged (the ctrlrange). The plant's own control clipping is untouched."""
    if bounds is None:
        yield
        return
    lo = np.asarray(bounds["low"], dtype=float).copy()
    hi = np.asarray(bounds["high"], dtype=float).copy()
    plant.activation_bounds = lambda: (lo.copy(), hi.copy())   # instance attribute, removed below
    try:
        yield
    finally:
        del plant.activation_bounds


def avm_table(*, plant, n_locations: int = 154, dt: float = 0.003, probe_steps: int = 1,
              max_time: float = 2.0, settle_tol: float | None = None, rng: np.random.Generator,
              progress=null_progress, bounds: dict | None = None,
              carry_over: bool = False) -> dict:
    """AVMs by Algorithm 2 at ``n_locations`` stationary configurations (+ the initial state).

    ``probe_steps`` > 1 holds each probe for that many controller steps (per-step average; see
    :func:`motorlab.controllers.identify.identify_avm`); 1 is the thesis's method.

    Locations: a maximin Latin hypercube of activations, each settled from the reset state
    (:func:`motorlab.controllers.identify.avm_locations`). The baseline's fixed AVM is identified at
    the plant's reset (initial) state. ``bounds``: the ``design_range`` stage's box (the
    locations' activations are drawn in it; default the ctrlrange).

    Returns
    -------
    dict — ``q`` (n, d) m, ``qd`` (n, d) m/s (≈0), ``R`` (n, d, m) (m/s per unit activation per
    step Δt), ``u`` (n, m) settling activations, ``converged`` (n,) bool, ``q_init`` (d,),
    ``R_init`` (d, m), ``dt`` (float, s), ``probe_steps`` (int); with ``carry_over``
    also ``A`` (n, d, d) and ``A_init`` (d, d), the carry-over matrices of the one-step model
    q̇_{t+1} = A q̇_t + R u_t at the same locations
    (:func:`motorlab.controllers.identify.identify_carry_over`; R itself is Algorithm 2's, unchanged).
    """
    with progress(total=n_locations, desc="AVM locations") as bar, _design_box(plant, bounds):
        U, states, conv = avm_locations(plant, n=n_locations, rng=rng, max_time=max_time,
                                        tol=settle_tol, progress=bar.update)
    Q, QD, R, A = [], [], [], []
    for s in states:
        q, qd = state_config(plant, s)
        Q.append(q)
        QD.append(qd)
        R.append(identify_avm(plant, s, dt, probe_steps))
        if carry_over:
            A.append(identify_carry_over(plant, s, dt, probe_steps)[1])
    plant.reset()
    s0 = plant.get_state()
    q0, _ = state_config(plant, s0)
    R0 = identify_avm(plant, s0, dt, probe_steps)
    out = {"q": np.asarray(Q), "qd": np.asarray(QD), "R": np.asarray(R), "u": U,
           "converged": conv, "q_init": q0, "R_init": R0, "dt": float(dt),
           "probe_steps": int(probe_steps)}
    if carry_over:
        out["A"] = np.asarray(A)
        out["A_init"] = identify_carry_over(plant, s0, dt, probe_steps)[1]
        # the identified one-step models against the plant (figure data): the pulse response
        # of every muscle at the location nearest the table's median configuration
        j = int(np.argmin(np.linalg.norm(out["q"] - np.median(out["q"], axis=0), axis=1)))
        out["pulse"] = np.asarray([pulse_response(plant, states[j], i, dt)
                                   for i in range(len(R0[0]))])
        out["pulse_index"] = j
    plant.reset()
    return out


def gains_table(*, plant, avm: dict | None = None, n_lhs: int = 500, n_extra: int = 100,
                durations_ms: Sequence[float] = DURATIONS_MS, dt: float = 0.003,
                avm_k: int = 3, settle_tol: float | None = None, rng: np.random.Generator,
                progress=null_progress, bounds: dict | None = None,
                model: str = "one_step") -> dict:
    """Optimal PD gains by Algorithm 3 at position-velocity locations (thesis §5.4).

    Locations: ``n_lhs`` maximin-LHS activations + ``n_extra`` activations built from
    ``plant.extra_gain_activations`` (random levels, see
    :func:`motorlab.controllers.identify.extra_gain_activations`; none if the plant lacks it), each
    applied from rest for the cumulative ``durations_ms`` and abandoned once stable.
    R(q) in Algorithm 3 is the controller's variable AVM: the IDW mean of the ``avm_k`` nearest
    entries of ``avm`` (the thesis's "assume a variable AVM"); without ``avm`` the AVM is
    identified at each location itself (Algorithm 2). ``bounds``: the ``design_range`` stage's
    box (both kinds of location activations lie in it; default the ctrlrange). ``model``
    "carry_over" (needs ``avm`` with ``A``): Algorithm 3's ideal command uses the
    carry-over one-step model the controller uses (:func:`motorlab.controllers.identify.estimate_gains`
    with A); "one_step" is the thesis's.

    Returns
    -------
    dict — ``q`` (N, d), ``qd`` (N, d), ``kp`` (N,), ``kd`` (N,) (before ×Δt/2), ``kd_eff`` (N,)
    (= kd·Δt/2), ``residual`` (N,) and ``rel_residual`` (N,) of the NNLS fit, ``u`` (N, m)
    activation that reached the location, ``t_ms`` (N,) checkpoint, ``dt`` (float).
    """
    with _design_box(plant, bounds):
        lo, hi = plant.activation_bounds()
        U = np.vstack([maximin_lhs(n_lhs, lo, hi, rng) if n_lhs > 0 else np.zeros((0, len(lo))),
                       extra_gain_activations(plant, n_extra, rng)])
    with progress(total=len(U), desc="gains locations") as bar:
        states, src, tms = gains_locations(plant, U=U, durations_ms=durations_ms,
                                           tol=settle_tol, progress=bar.update)
    if model not in ("one_step", "carry_over"):
        raise ValueError(f"gains_table: model must be 'one_step' or 'carry_over', got {model!r}")
    if model == "carry_over" and (avm is None or "A" not in avm):
        raise ValueError("gains_table(model='carry_over') needs the avm table with its "
                         "carry-over matrices 'A' (avm_table(carry_over=True))")
    interp = avm_interpolator(avm["q"], avm["R"], k=avm_k) if avm is not None else None
    a_interp = (avm_interpolator(avm["q"], avm["A"], k=avm_k) if model == "carry_over"
                else None)
    out = {k: [] for k in ("q", "qd", "kp", "kd", "kd_eff", "residual", "rel_residual")}
    with progress(total=len(states), desc="gains (Algorithm 3)") as bar:
        for s in states:
            q, qd = state_config(plant, s)
            R = interp.predict_one(q) if interp is not None else identify_avm(plant, s, dt)
            g = estimate_gains(plant, s, R, dt,
                               A=a_interp.predict_one(q) if a_interp is not None else None)
            out["q"].append(q)
            out["qd"].append(qd)
            for k in ("kp", "kd", "kd_eff", "residual", "rel_residual"):
                out[k].append(getattr(g, k))
            bar.update(1)
    plant.reset()
    res = {k: np.asarray(v, dtype=float) for k, v in out.items()}
    res["u"] = U[src] if len(src) else np.zeros((0, len(lo)))
    res["t_ms"] = tms
    res["dt"] = float(dt)
    return res


def location_figures(*, avm: dict, gains: dict | None = None) -> dict:
    """3-D scatter plots (cm) of the AVM locations (Fig. 5.3) and gains positions (Fig. 5.8).

    Returns dict of PNG bytes: ``fig_avm_locations`` and, with gains, ``fig_gains_locations``.
    """
    import matplotlib.pyplot as plt

    figs = {}
    for key, table, title in (("fig_avm_locations", avm, "AVM locations"),
                              ("fig_gains_locations", gains, "gains locations")):
        if table is None:
            continue
        q = np.asarray(table["q"]) * 100.0
        fig = plt.figure(figsize=(5, 4.5))
        if q.shape[1] >= 3:
            ax = fig.add_subplot(projection="3d")
            ax.scatter(q[:, 0], q[:, 1], q[:, 2], s=4)
            ax.set_zlabel("q3 (cm)")
        else:
            ax = fig.add_subplot()
            ax.scatter(q[:, 0], q[:, 1], s=4)
        ax.set_xlabel("q1 (cm)")
        ax.set_ylabel("q2 (cm)")
        ax.set_title(f"{title} (n={len(q)})")
        figs[key] = fig_to_png(fig)
    return figs


def step_response_figure(*, avm: dict) -> dict:
    """Whether a step's velocity change persists, as the thesis's AVM assumes: the plant's
    velocity response to a one-step pulse of each muscle (at the AVM
    location nearest the table's median) against what the two one-step models identified from
    the same probes predict one step ahead: q̇_{k+1} = q̇_k (the thesis's, A = I: a step's change
    persists unchanged) and q̇_{k+1} = A q̇_k (carry-over), each from the plant's q̇_k; step 1 is
    R e_i for both. Returns {``fig_step_response``: PNG} ({} without ``A``)."""
    import matplotlib.pyplot as plt

    if "A" not in avm or "pulse" not in avm:
        return {}
    P = np.asarray(avm["pulse"])           # (m, K, d)
    j = int(avm["pulse_index"])
    R, A = np.asarray(avm["R"])[j], np.asarray(avm["A"])[j]
    m, K, d = P.shape
    t = np.arange(1, K + 1)
    cols = min(m, 4)
    rows = int(np.ceil(m / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(3 * cols, 2.4 * rows), squeeze=False)
    for i in range(m):
        ax = axes[i // cols][i % cols]
        one = np.vstack([R[:, i], P[i, :-1]])            # q̇_{k+1} = q̇_k
        co = np.vstack([R[:, i], P[i, :-1] @ A.T])       # q̇_{k+1} = A q̇_k
        ax.plot(t, np.linalg.norm(P[i], axis=1) * 100, "k-", lw=1.5, label="plant")
        ax.plot(t, np.linalg.norm(one, axis=1) * 100, "b--", lw=1.0, label="one-step (A = I)")
        ax.plot(t, np.linalg.norm(co, axis=1) * 100, "r:", lw=1.5, label="carry-over (A)")
        ax.set_title(f"muscle {i}", fontsize=8)
        ax.set_xlabel("steps after the pulse", fontsize=7)
        if i % cols == 0:
            ax.set_ylabel("|Δq̇| (cm/s)", fontsize=7)
    for k in range(m, rows * cols):
        axes[k // cols][k % cols].axis("off")
    axes[0][0].legend(fontsize=6)
    fig.suptitle("one-step-ahead predictions from the plant's velocity", fontsize=8)
    fig.tight_layout()
    return {"fig_step_response": fig_to_png(fig)}
