"""Generic MuJoCo plant: any MJCF with muscle (or general) actuators and a named end-effector site.

The configuration variable ``q`` is the world position (m) of one site; the activation ``u`` is
the control of the chosen actuators (model order by default). Everything is read by name.

Settling criterion (:meth:`MjcfPlant.settle`, :meth:`MjcfPlant.settle_batch`)
---------------------------------------------------------------------------------
Starting from the initial state (:meth:`MjcfPlant.reset`: ``mj_resetData``, or the keyframe
``keyframe``), the constant activation is applied and the model is stepped with ``mj_step``.
After step ``k`` (time ``t = k·timestep``) a step is *quiet* when

* the site's linear speed ``|v_site| < speed_tol`` (m/s), and
* every actuator with an activation state is within ``act_tol`` of its control
  (``|act − ctrl| < act_tol``; muscles' activation dynamics have finished).

A row has *converged* at the first step ``k`` with ``t >= min_time`` that ends a run of quiet
steps lasting ``hold_time`` (s) — the hold rules out a velocity zero-crossing at a turning point.
Its result is the site position of the state after step ``k``; ``steps = k``. Rows that never
converge stop at ``max_time`` (``converged = False``, the last position is returned).

Batches run in C threads with :func:`mujoco.rollout.rollout` in chunks of ``chunk_time``;
after each chunk only unconverged rows continue. Every row starts from the same initial state
with a zero constraint warm start, and chunk boundaries are at fixed times, so each row's result
depends only on its own activation: bit-identical between a single :meth:`settle`, any batch
composition and any ``n_threads``. Settling never changes the plant's current state.

Defaults: ``speed_tol`` 0.5 mm/s, ``act_tol`` 1e-3, ``hold_time`` 20 ms, ``min_time`` 50 ms,
``max_time`` 3 s (the cap, a plant parameter: ``plant.max_time``), ``chunk_time`` 50 ms.

Why a row did not settle (``Equilibria.reason``, :data:`motorlab.plants.base.SETTLE_REASONS`): over the
last ``OSCILLATION_WINDOW`` (0.5 s, or the whole run if shorter) before the cap, the site's path
length ``L`` and net displacement ``D`` are measured; ``D < OSCILLATION_RATIO · L`` (0.3) is
``oscillating`` (back and forth), otherwise ``moving`` (still drifting, or activations still
changing, at the cap). A non-finite state or a MuJoCo warning is ``unstable``: it raises
:class:`~plants.base.UnstableSimulation` (NaNs never enter a data set).

Design range defaults: ``design_low`` / ``design_high`` (a number, one per actuator,
or ``"auto"`` for ``design_high``; None = the ctrlrange) are this model's defaults for the
``design.low`` / ``design.high`` options (which win when set). They change no simulation.
"""
from __future__ import annotations

import math
from functools import cached_property
from numbers import Integral, Real
from pathlib import Path

import mujoco
import numpy as np
from sklearn.base import BaseEstimator

from motorlab._component import BuiltOnFirstUse
from motorlab._sklearn import Interval
from motorlab.plants.base import UnstableSimulation
from motorlab.plants.mjcf_files import (  # noqa: F401 (part of this module's API)
    _null_progress,
    _NullBar,
    _rebuild,
    _state_offsets,
    _warning_counts,
    _warning_names,
    load_spec,
    model_files,
    repo_root,
    resolve_model_path,
)
from motorlab.plants.mjcf_settle import OSCILLATION_RATIO, OSCILLATION_WINDOW, Settling  # noqa: F401

_FULL = mujoco.mjtState.mjSTATE_FULLPHYSICS
# get_state/set_state also carry the constraint warm start, so that set_state → step is
# reproducible regardless of what ran before (AVM identification relies on it).
_STATE_SPEC = mujoco.mjtState.mjSTATE_FULLPHYSICS | mujoco.mjtState.mjSTATE_WARMSTART
_SENSOR_PREFIX = "_motorlab_"
_REAL = (int, float, np.integer, np.floating)
_mj_step = mujoco.mj_step
_mj_kinematics, _mj_comPos, _mj_comVel = mujoco.mj_kinematics, mujoco.mj_comPos, mujoco.mj_comVel
_mj_objectVelocity = mujoco.mj_objectVelocity
_OBJ_SITE = mujoco.mjtObj.mjOBJ_SITE
_isfinite = math.isfinite




class MjcfPlant(Settling, BuiltOnFirstUse, BaseEstimator):
    """A MuJoCo model driven by constant activations; configuration = one site's position.

    Parameters
    ----------
    model : str — MJCF path; relative paths resolve against the repo root, then the cwd.
    site : str — name of the end-effector site (the configuration variable, m, world frame).
    actuators : list of str or None — actuators driven by ``u``, in this order; None = all, in
        model order. Actuators not listed get control 0.
    keyframe : str or None — name of the keyframe :meth:`reset` starts from (None = ``qpos0``).
    speed_tol : float — settled when the site speed is below this (m/s) …
    act_tol : float — … and every activation state is within this of its control …
    hold_time : float — … continuously for this long (s) …
    min_time : float — … but never before this time (s).
    max_time : float — settling cap (s); rows still moving are returned unconverged.
    chunk_time : float — simulated time per batched rollout call (s). Part of the result's
        definition only through the warm start reset at chunk boundaries (tiny); keep fixed.
    limit_margin : float — a joint "is at its limit" within this distance of a range end
        (rad for hinges, m for slides).
    n_threads : int — C threads for :meth:`settle_batch` (results do not depend on it).
    extra_gain_activations : list of dict — named activations (e.g. ``[{"EDC": 1.0}]``) used by
        gain scheduling; unnamed muscles are 0. See :meth:`extra_activation_matrix`.
    design_low, design_high : number, list (one per actuator) or None (``design_high`` may be
        ``"auto"``) — this model's default design range (``design.low`` / ``design.high`` win).

    See the module docstring for the settling criterion.
    """

    # scikit-learn's constraint system: checked by BaseEstimator._validate_params here and by
    # pipeline.schema at compose time (the same code).
    _parameter_constraints: dict[str, list] = {
        "model": [str, Path],
        "site": [str],
        "actuators": [list, tuple, None],
        "keyframe": [str, None],
        "speed_tol": [Interval(Real, 1e-9, 10.0, closed="both")],
        "act_tol": [Interval(Real, 1e-9, 1.0, closed="both")],
        "hold_time": [Interval(Real, 0.0, 10.0, closed="both")],
        "min_time": [Interval(Real, 0.0, 100.0, closed="both")],
        "max_time": [Interval(Real, 1e-4, 1000.0, closed="both")],
        "chunk_time": [Interval(Real, 1e-4, 100.0, closed="both")],
        "limit_margin": [Interval(Real, 0.0, 1.0, closed="both")],
        "n_threads": [Interval(Integral, 1, 256, closed="both")],
        "extra_gain_activations": [list, tuple],
        "design_low": [Real, list, tuple, None],
        "design_high": [Real, list, tuple, str, None],
    }

    config_names: tuple[str, ...] = ("x", "y", "z")
    #: parameters that change only how fast results come, never the results: not in cache keys
    execution_only: tuple[str, ...] = ("n_threads",)

    def __init__(self, *, model: str, site: str, actuators: list[str] | None = None,
                 keyframe: str | None = None, speed_tol: float = 5e-4, act_tol: float = 1e-3,
                 hold_time: float = 0.02, min_time: float = 0.05, max_time: float = 3.0,
                 chunk_time: float = 0.05, limit_margin: float = 0.01, n_threads: int = 2,
                 extra_gain_activations: list[dict[str, float]] = [],  # noqa: B006 (stored only)
                 design_low=None, design_high=None):
        self.model = model
        self.site = site
        self.actuators = actuators
        self.keyframe = keyframe
        self.speed_tol = speed_tol
        self.act_tol = act_tol
        self.hold_time = hold_time
        self.min_time = min_time
        self.max_time = max_time
        self.chunk_time = chunk_time
        self.limit_margin = limit_margin
        self.n_threads = n_threads
        self.extra_gain_activations = extra_gain_activations
        self.design_low = design_low
        self.design_high = design_high

    def _build(self) -> None:
        """Check the parameters and compile the model (on first use; see :mod:`motorlab._component`)."""
        self._check_params()
        self._load()

    # -- construction ----------------------------------------------------------------------
    def __reduce__(self):
        # MjModel/MjData are rebuilt from the parameters in the receiving process.
        return (_rebuild, (self.__class__, self.get_params()))

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.get_params().items())
        return f"{type(self).__name__}({args})"

    def _check_params(self) -> None:
        self._validate_params()   # _parameter_constraints (raises naming the parameter)
        name = type(self).__name__
        if self.actuators is not None and not all(isinstance(a, str) for a in self.actuators):
            raise TypeError(f"{name}: actuators must be a list of actuator names, got {self.actuators!r}")
        for i, row in enumerate(self.extra_gain_activations):
            if not (hasattr(row, "items") and all(isinstance(a, str) and isinstance(b, _REAL)
                                                  and not isinstance(b, bool) for a, b in row.items())):
                raise TypeError(f"{name}: extra_gain_activations[{i}] must map muscle names to "
                                f"numbers, got {row!r}")
        if self.min_time > self.max_time:
            raise ValueError(f"{name}: min_time={self.min_time} exceeds max_time={self.max_time}")

    def _load(self) -> None:
        self.model_path_ = resolve_model_path(self.model)
        spec = load_spec(self.model_path_)
        # Site position and velocity are recorded at every step of a rollout by two sensors
        # added here (the MJCF on disk is unchanged).
        site_names = [s.name for s in spec.sites]
        if self.site not in site_names:
            raise ValueError(f"site: unknown site {self.site!r} in {self.model_path_.name}; "
                             f"sites: {[s for s in site_names if s]}")
        for stype, suffix in ((mujoco.mjtSensor.mjSENS_FRAMEPOS, "pos"),
                              (mujoco.mjtSensor.mjSENS_FRAMELINVEL, "vel")):
            spec.add_sensor(name=f"{_SENSOR_PREFIX}site_{suffix}", type=stype,
                            objtype=mujoco.mjtObj.mjOBJ_SITE, objname=self.site)
        try:
            m = spec.compile()
        except ValueError as e:
            raise ValueError(f"model: {self.model_path_.name} does not compile "
                             f"({' '.join(str(e).split())})") from None
        self._m = m
        self.timestep = float(m.opt.timestep)
        self._site_id = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, self.site)

        self._load_actuators(m)
        self._load_joints(m)
        self._offsets = _state_offsets(m, _FULL)
        self._nstate_full = mujoco.mj_stateSize(m, _FULL)
        sens_pos = m.sensor(f"{_SENSOR_PREFIX}site_pos")
        sens_vel = m.sensor(f"{_SENSOR_PREFIX}site_vel")
        self._sens_pos = int(sens_pos.adr[0])
        self._sens_vel = int(sens_vel.adr[0])
        self._d = mujoco.MjData(m)
        self._scratch = mujoco.MjData(m)  # for kinematics of settled states
        self._thread_data: list[mujoco.MjData] = []
        self.reset()
        self._initial_state = self._get(self._d, _FULL)

    def _load_actuators(self, m: mujoco.MjModel) -> None:
        """The chosen actuators (by name), their control bounds, the design range checked against
        them, and the activation states to watch while settling."""
        all_act = [m.actuator(i).name for i in range(m.nu)]
        if self.actuators is None:
            names = all_act
        else:
            names = list(self.actuators)
            unknown = [a for a in names if a not in all_act]
            if unknown:
                raise ValueError(f"actuators: unknown actuator(s) {unknown} in {self.model_path_.name}; "
                                 f"actuators: {all_act}")
            if len(set(names)) != len(names):
                raise ValueError(f"actuators: listed twice: {names}")
        if not names:
            raise ValueError(f"{self.model_path_.name} has no actuators")
        self.muscles = tuple(names)
        self._act_ids = np.array([m.actuator(a).id for a in names], dtype=int)

        lo = np.zeros(len(names))
        hi = np.ones(len(names))
        for k, i in enumerate(self._act_ids):
            if m.actuator_ctrllimited[i]:
                lo[k], hi[k] = m.actuator_ctrlrange[i]
            elif int(m.actuator_dyntype[i]) != int(mujoco.mjtDyn.mjDYN_MUSCLE):
                raise ValueError(f"actuator {all_act[i]!r} has no ctrlrange; activation bounds "
                                 "are needed (set ctrlrange in the MJCF)")
        self._lo, self._hi = lo, hi
        if self.design_low is not None or self.design_high is not None:
            from motorlab.plants.ranges import check_range  # the design options' own check

            check_range(self.design_low, self.design_high, actuators=self.muscles, ctrl_low=lo,
                        ctrl_high=hi, keys=("design_low", "design_high"))

        # activation states to watch: actuators with dynamics (act) and their control index
        adr = m.actuator_actadr
        self._act_watch = np.array([i for i in range(m.nu) if adr[i] >= 0], dtype=int)
        self._act_adr = np.array([adr[i] + m.actuator_actnum[i] - 1 for i in self._act_watch],
                                 dtype=int)

    def _load_joints(self, m: mujoco.MjModel) -> None:
        """The keyframe, the limited scalar joints and the named gain activations."""
        if self.keyframe is not None:
            keys = [m.key(i).name for i in range(m.nkey)]
            if self.keyframe not in keys:
                raise ValueError(f"unknown keyframe {self.keyframe!r} in "
                                 f"{self.model_path_.name}; keyframes: {keys}")
            self._key_id = keys.index(self.keyframe)
        else:
            self._key_id = -1

        scalar = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
        limited = [j for j in range(m.njnt) if m.jnt_limited[j] and int(m.jnt_type[j]) in scalar]
        self.limited_joints = tuple(m.joint(j).name for j in limited)
        self._lim_qadr = np.array([m.jnt_qposadr[j] for j in limited], dtype=int)
        self._lim_range = np.array([m.jnt_range[j] for j in limited]).reshape(-1, 2)

        for i, row in enumerate(self.extra_gain_activations):
            bad = [k for k in row if k not in self.muscles]
            if bad:
                raise ValueError(f"extra_gain_activations[{i}] names unknown muscle(s) {bad}; "
                                 f"muscles: {list(self.muscles)}")

    # -- small helpers ---------------------------------------------------------------------
    @property
    def mj_model(self) -> mujoco.MjModel:
        """The compiled MuJoCo model (with two added site sensors)."""
        return self._m

    @property
    def mj_data(self) -> mujoco.MjData:
        return self._d

    def _get(self, d: mujoco.MjData, spec: int) -> np.ndarray:
        out = np.empty(mujoco.mj_stateSize(self._m, spec))
        mujoco.mj_getState(self._m, d, out, spec)
        return out

    def _check_u(self, u: np.ndarray) -> np.ndarray:
        u = np.asarray(u, dtype=float)
        if u.ndim == 0 or u.shape[-1] != len(self.muscles):
            raise ValueError(f"activation must have {len(self.muscles)} entries "
                             f"({', '.join(self.muscles)}), got shape {u.shape}")
        if not np.isfinite(u).all():
            raise ValueError("activation contains NaN or Inf")
        return u

    def _ctrl(self, U: np.ndarray) -> np.ndarray:
        """Full control vectors (…, nu) from activations (…, n_muscles), clipped to bounds."""
        U = np.clip(U, self._lo, self._hi)
        C = np.zeros(U.shape[:-1] + (self._m.nu,))
        C[..., self._act_ids] = U
        return C

    def extra_activation_matrix(self) -> np.ndarray:
        """``extra_gain_activations`` as an (n, n_muscles) array in :attr:`muscles` order."""
        A = np.zeros((len(self.extra_gain_activations), len(self.muscles)))
        for i, row in enumerate(self.extra_gain_activations):
            for k, v in row.items():
                A[i, self.muscles.index(k)] = v
        return A

    # -- protocol --------------------------------------------------------------------------
    def activation_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper activation bounds, shape (n_muscles,) each (the ctrlrange)."""
        return self._lo.copy(), self._hi.copy()

    def reset(self) -> None:
        """Back to the initial state (keyframe ``keyframe`` or qpos0, at rest, zero controls)."""
        if self._key_id >= 0:
            mujoco.mj_resetDataKeyframe(self._m, self._d, self._key_id)
        else:
            mujoco.mj_resetData(self._m, self._d)
        self._d.ctrl[:] = 0.0
        mujoco.mj_forward(self._m, self._d)

    def get_state(self) -> np.ndarray:
        """Full physics state + constraint warm start (``mj_getState``), shape (nstate,)."""
        return self._get(self._d, _STATE_SPEC)

    def set_state(self, state: np.ndarray) -> None:
        """Restore a state from :meth:`get_state` (or a full-physics state from settle)."""
        state = np.asarray(state, dtype=float)
        n_ws = mujoco.mj_stateSize(self._m, _STATE_SPEC)
        if state.shape == (n_ws,):
            mujoco.mj_setState(self._m, self._d, state, _STATE_SPEC)
        elif state.shape == (self._nstate_full,):
            mujoco.mj_setState(self._m, self._d, state, _FULL)
            self._d.qacc_warmstart[:] = 0.0
        else:
            raise ValueError(f"state must have shape ({n_ws},) (get_state) or "
                             f"({self._nstate_full},) (full physics), got {state.shape}")
        mujoco.mj_forward(self._m, self._d)

    def config(self) -> np.ndarray:
        """Site position (m, world frame), shape (3,)."""
        return self._d.site_xpos[self._site_id].copy()

    def config_velocity(self) -> np.ndarray:
        """Site linear velocity (m/s, world frame), shape (3,)."""
        res = np.zeros(6)
        _mj_objectVelocity(self._m, self._d, _OBJ_SITE, self._site_id, res, 0)
        return res[3:].copy()

    def step(self, u: np.ndarray, duration: float) -> None:
        """Hold activation u for round(duration / timestep) (at least 1) steps of ``mj_step``.

        Raises UnstableSimulation on a non-finite state or any MuJoCo warning.

        Afterwards the kinematics of the new state are current — body/site poses
        (``mj_kinematics``), centre-of-mass quantities (``mj_comPos``) and com-based velocities
        (``mj_comVel``), i.e. everything :meth:`config` and :meth:`config_velocity` read, with
        the values a full ``mj_forward`` would give (the same functions on the same state).
        Other derived quantities (forces, accelerations, sensors, …) are those of the last
        ``mj_step``. Skipping the rest of ``mj_forward`` changes no trajectory: it changes no
        state (the integrator saves the warm start), and every ``mj_step`` recomputes all of
        it from the state. (A warning that only the rest of ``mj_forward`` at the new state
        would raise — e.g. a full contact buffer — is raised by the next step instead.)
        """
        # Hot path (once per control step). A float64 (n_muscles,) array whose entries sum to a
        # finite number is finite, hence valid; anything else (lists, other shapes, NaN/Inf,
        # or a sum that overflows) gets the full check of _check_u (same errors as before).
        if not (u.__class__ is np.ndarray and u.shape == self._u_shape
                and u.dtype == np.float64 and _isfinite(sum(u.tolist()))):
            u = self._check_u(u)
        n = max(1, int(round(duration / self.timestep)))
        m, d = self._m, self._d
        ctrl, warnings, qpos, qvel = self._live_views  # views into d (live)
        if self._ctrl_all:  # the driven actuators are all of them, in model order
            np.minimum(np.maximum(u, self._lo), self._hi, out=ctrl)
        else:
            ctrl[self._act_ids] = np.minimum(np.maximum(u, self._lo), self._hi)
        before = warnings.tolist()
        _mj_step(m, d, n)  # n × mj_step, looped in C
        # positions/velocities of the state after the last step (see the docstring)
        _mj_kinematics(m, d)
        _mj_comPos(m, d)
        _mj_comVel(m, d)
        # Fast acceptance: no counter moved and the state sums are finite (a finite sum
        # implies finite entries); otherwise the exact checks below decide.
        if warnings.tolist() == before and _isfinite(sum(qpos.tolist()) + sum(qvel.tolist())):
            return
        delta = _warning_counts(d) - np.asarray(before)
        if delta.any() or not (np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all()):
            raise UnstableSimulation(
                f"{self.model_path_.name}: simulation unstable under u={u.tolist()} "
                f"(warnings: {_warning_names(delta) or 'none'}; finite state: "
                f"{bool(np.all(np.isfinite(d.qpos)))})")

    # step() constants, computed on first use (the model is fixed after construction)
    @cached_property
    def _u_shape(self) -> tuple[int]:
        return (len(self.muscles),)

    @cached_property
    def _ctrl_all(self) -> bool:
        ids = self._act_ids
        return ids.size == self._m.nu and bool((ids == np.arange(ids.size)).all())

    @cached_property
    def _live_views(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        # views into self._d's buffers (self._d is created once, in _load, and never replaced):
        # ctrl, the warning counters, qpos, qvel
        d = self._d
        return d.ctrl, d.warning.number, d.qpos, d.qvel

    def at_joint_limits(self) -> bool:
        """Whether any limited joint is within ``limit_margin`` of a range end (current state)."""
        return bool(self.joints_at_limits(self._get(self._d, _FULL)[None, :])[0].any())

    def joints_at_limits(self, states: np.ndarray) -> np.ndarray:
        """(n, n_limited) bool: joint :attr:`limited_joints`[j] of full-physics state i is within
        ``limit_margin`` of (or beyond) an end of its range."""
        states = np.atleast_2d(np.asarray(states, dtype=float))
        q0, _ = self._offsets[int(mujoco.mjtState.mjSTATE_QPOS)]
        qpos = states[:, q0 + self._lim_qadr]
        lo, hi = self._lim_range[:, 0], self._lim_range[:, 1]
        return (qpos <= lo + self.limit_margin) | (qpos >= hi - self.limit_margin)

    def limit_mask(self, states: np.ndarray) -> np.ndarray:
        """(n,) bool: sample i ends with at least one joint at a limit (see joints_at_limits)."""
        return self.joints_at_limits(states).any(axis=1)

    def joint_positions(self, states: np.ndarray) -> np.ndarray:
        """(n, nq) qpos of full-physics states (e.g. from :meth:`settle_states`)."""
        states = np.atleast_2d(np.asarray(states, dtype=float))
        q0, nq = self._offsets[int(mujoco.mjtState.mjSTATE_QPOS)]
        return states[:, q0:q0 + nq].copy()

    def model_files(self) -> list[Path]:
        """The MJCF and every file it includes (recursively) or loads (meshes, textures)."""
        return model_files(self.model_path_)

    def check_control_step(self, dt: float, what: str = "control step") -> None:
        """ValueError unless ``dt`` is a whole number of this model's timestep (plan time too)."""
        from motorlab.plants.base import check_control_step

        check_control_step(self, dt, what)

    def check_design_range(self, low, high, *, keys: tuple[str, str] = ("design.low", "design.high"),
                           name: str | None = None) -> None:
        """``low`` / ``high`` against this plant's actuators and ctrlrange (``plan`` calls it)."""
        from motorlab.plants.ranges import check_plant_range

        check_plant_range(self, low, high, keys=keys, name=name)
