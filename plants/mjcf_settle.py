"""Batched settling of an :class:`~motorlab.plants.mjcf.MjcfPlant` — the criterion of
:mod:`motorlab.plants.mjcf`'s docstring: every row from the initial state, stepped in C threads
(:func:`mujoco.rollout.rollout`) in chunks of ``chunk_time``, unconverged rows continued, why a
row did not settle classified (:data:`motorlab.plants.base.SETTLE_REASONS`)."""
from __future__ import annotations

import math
from typing import Callable

import mujoco
import numpy as np
from mujoco import rollout as mj_rollout

from motorlab.plants.base import SETTLE_REASONS, Equilibria, UnstableSimulation
from motorlab.plants.mjcf_files import _null_progress, _warning_counts, _warning_names

_FULL = mujoco.mjtState.mjSTATE_FULLPHYSICS
_MAX_ROWS_PER_CALL = 2048  # bounds the rollout output buffers (rows × chunk steps × nstate)
OSCILLATION_WINDOW = 0.5   # s: the window before the cap that classifies an unsettled row
OSCILLATION_RATIO = 0.3    # net displacement / path length below this: oscillating


class Settling:
    """The settling methods of :class:`~motorlab.plants.mjcf.MjcfPlant` (a mixin: it reads the
    compiled model and the parameters the plant holds)."""

    def settle(self, u: np.ndarray) -> tuple[np.ndarray, bool, int]:
        """Settle one activation from the initial state; (q (3,), converged, steps).

        Does not change the plant's current state. Identical to the matching row of
        :meth:`settle_batch`.
        """
        u = self._check_u(u)
        if u.ndim != 1:
            raise ValueError(f"settle takes one activation of shape ({len(self.muscles)},), "
                             f"got {u.shape}; use settle_batch")
        eq, _ = self.settle_states(u[None, :])
        return eq.q[0], bool(eq.converged[0]), int(eq.steps[0])

    def settle_batch(self, U: np.ndarray, progress: Callable | None = None) -> Equilibria:
        """Settle every row of U (n, n_muscles) from the initial state (see module docstring).

        ``progress``: optional factory ``progress(total=n, desc=...)`` → context manager with
        ``.update(k)``; advanced as rows finish.
        """
        return self.settle_states(U, progress)[0]

    def settle_states(self, U: np.ndarray, progress: Callable | None = None,
                      ) -> tuple[Equilibria, np.ndarray]:
        """As :meth:`settle_batch`, also returning the final full-physics states (n, nstate)
        (feed them to :meth:`limit_mask`, :meth:`joint_positions` or :meth:`set_state`)."""
        U = self._check_u(np.atleast_2d(U))
        if U.ndim != 2:
            raise ValueError(f"U must be 2-D (n, {len(self.muscles)}), got {U.shape}")
        n = U.shape[0]
        Q = np.zeros((n, 3))
        conv = np.zeros(n, dtype=bool)
        steps = np.zeros(n, dtype=np.int64)
        reason = np.zeros(n, dtype=np.int8)
        final = np.zeros((n, self._nstate_full))
        if progress is None:
            progress = _null_progress
        threads = self.n_threads if (self.n_threads > 1 and n > 1) else 0  # 0: calling thread
        with progress(total=n, desc=f"settle {self.model_path_.stem}") as bar:
            with mj_rollout.Rollout(nthread=threads) as ro:
                for start in range(0, n, _MAX_ROWS_PER_CALL):
                    rows = np.arange(start, min(n, start + _MAX_ROWS_PER_CALL))
                    self._settle_rows(ro, U[rows], rows, Q, conv, steps, final, bar, reason)
        return Equilibria(q=Q, converged=conv, steps=steps, reason=reason), final

    # -- batched settling ------------------------------------------------------------------
    def _data_pool(self) -> list[mujoco.MjData]:
        while len(self._thread_data) < self.n_threads:
            self._thread_data.append(mujoco.MjData(self._m))
        return self._thread_data[: self.n_threads]

    def _settle_rows(self, ro, U, rows, Q, conv, steps, final, bar, reason=None) -> None:
        dt = self.timestep
        cap = max(1, int(round(self.max_time / dt)))
        chunk = max(1, int(round(self.chunk_time / dt)))
        hold = max(1, int(round(self.hold_time / dt)))
        kmin = int(math.ceil(self.min_time / dt - 1e-9))
        a0, na = self._offsets[int(mujoco.mjtState.mjSTATE_ACT)]
        sp = self._sens_pos
        # why-unsettled window: per chunk, the site's start position, end position, path length
        window = _MotionWindow(len(rows), max(1, int(math.ceil(
            OSCILLATION_WINDOW / max(chunk * dt, 1e-12) - 1e-9))))
        ctrl_all = self._ctrl(U)  # (r, nu)
        ctrl_watch = ctrl_all[:, self._act_watch]
        act_cols = a0 + self._act_adr

        active = np.arange(len(rows))  # local indices still running
        state = np.tile(self._initial_state, (len(rows), 1))
        quiet_run = np.zeros(len(rows), dtype=np.int64)
        k0 = 0
        datas = self._data_pool()[: max(1, ro.nthread)]
        while active.size and k0 < cap:
            T = min(chunk, cap - k0)
            st, sd = self._rollout_chunk(ro, datas, U, rows, active, state, ctrl_all, T)
            q_state = self._quiet_steps(st, sd, ctrl_watch[active], act_cols)
            window.record(active, sd[:, :, sp:sp + 3], T)
            done_at, quiet_run[active] = _first_hold(q_state, quiet_run[active], k0, hold, kmin)
            finished = done_at >= 0
            last = T - 1
            idx = np.where(finished, done_at, last)
            fin_state = st[np.arange(active.size), idx, :]
            state[active] = st[:, last, :]
            g = rows[active]
            steps[g] = k0 + idx + 1
            final[g] = fin_state
            conv[g] = finished
            k0 += T
            ended = finished | (k0 >= cap)
            if reason is not None:
                reason[g[finished]] = SETTLE_REASONS.index("settled")
                capped = ~finished & (k0 >= cap)
                if capped.any():
                    reason[g[capped]] = np.where(window.oscillating(active[capped]),
                                                 SETTLE_REASONS.index("oscillating"),
                                                 SETTLE_REASONS.index("moving"))
            if ended.any():
                Q[g[ended]] = self._site_positions(fin_state[ended])
                bar.update(int(ended.sum()))
            active = active[~finished]

    def _rollout_chunk(self, ro, datas, U, rows, active, state, ctrl_all, T: int
                       ) -> tuple[np.ndarray, np.ndarray]:
        """``T`` steps of the rows still running (``active``) from ``state``: states
        ``(a, T, nstate)`` and sensor data ``(a, T, nsensordata)``. A MuJoCo warning or a
        non-finite state raises (:meth:`_raise_unstable`)."""
        m = self._m
        before = [_warning_counts(d) for d in datas]
        st, sd = ro.rollout(
            m, datas, state[active], ctrl_all[active][:, None, :], nstep=T,
            initial_warmstart=np.zeros((active.size, m.nv)))
        delta = sum((_warning_counts(d) - b for d, b in zip(datas, before)),
                    np.zeros_like(before[0]))
        bad = ~np.all(np.isfinite(st), axis=(1, 2))
        if delta.any() or bad.any():
            self._raise_unstable(U, rows, active, state, ctrl_all, T, delta, bad)
        return st, sd

    def _quiet_steps(self, st: np.ndarray, sd: np.ndarray, ctrl_watch: np.ndarray,
                     act_cols: np.ndarray) -> np.ndarray:
        """``(a, T)`` bool: after each step of the chunk, the site slower than ``speed_tol`` and
        every watched activation state within ``act_tol`` of its control."""
        sv = self._sens_vel
        T = st.shape[1]
        # sensordata of step j is computed at the start of that step, i.e. for the state
        # before it: sd[:, j] describes st[:, j - 1]. Shift by one; the state after the
        # chunk's last step is not sensed yet, so its speed is computed directly.
        speed = np.linalg.norm(sd[:, 1:, sv:sv + 3], axis=2)  # (a, T - 1)
        q_state = np.empty((st.shape[0], T), dtype=bool)
        q_state[:, :-1] = speed < self.speed_tol
        q_state[:, -1] = self._speed_quiet(st[:, -1, :])
        if act_cols.size:
            q_state &= np.all(np.abs(st[:, :, act_cols] - ctrl_watch[:, None, :])
                              < self.act_tol, axis=2)
        return q_state

    def _speed_quiet(self, states: np.ndarray) -> np.ndarray:
        """(n,) bool: site speed below ``speed_tol`` for full-physics states (exact)."""
        m, d = self._m, self._scratch
        out = np.zeros(len(states), dtype=bool)
        res = np.zeros(6)
        for i, s in enumerate(states):
            mujoco.mj_setState(m, d, s, _FULL)
            mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)
            mujoco.mj_comVel(m, d)
            mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_SITE, self._site_id, res, 0)
            out[i] = np.linalg.norm(res[3:]) < self.speed_tol
        return out

    def _site_positions(self, states: np.ndarray) -> np.ndarray:
        """Site positions (n, 3) of full-physics states (forward kinematics, exact)."""
        m, d = self._m, self._scratch
        out = np.empty((len(states), 3))
        for i, s in enumerate(states):
            mujoco.mj_setState(m, d, s, _FULL)
            mujoco.mj_kinematics(m, d)
            out[i] = d.site_xpos[self._site_id]
        return out

    def _raise_unstable(self, U, rows, active, state, ctrl_all, T, delta, bad) -> None:
        # Find the culprit rows by re-running the chunk one row at a time (rare path).
        culprits = [int(rows[a]) for a, b in zip(active, bad) if b]
        if not culprits:
            d = mujoco.MjData(self._m)
            for a in active:
                w0 = _warning_counts(d)
                st, _ = mj_rollout.rollout(self._m, d, state[a][None, :],
                                           ctrl_all[a][None, None, :], nstep=T,
                                           initial_warmstart=np.zeros((1, self._m.nv)))
                if (_warning_counts(d) - w0).any() or not np.all(np.isfinite(st)):
                    culprits.append(int(rows[a]))
        shown = culprits[:5]
        first = U[rows.tolist().index(culprits[0])].tolist() if culprits else "?"
        err = UnstableSimulation(
            f"{self.model_path_.name}: simulation unstable while settling rows {shown}"
            f"{' …' if len(culprits) > 5 else ''} (MuJoCo warnings: "
            f"{_warning_names(delta) or 'none'}; non-finite rows: {int(bad.sum())}); "
            f"first activation: {first}")
        err.rows = culprits  # type: ignore[attr-defined]
        raise err


def _first_hold(q_state: np.ndarray, run: np.ndarray, k0: int, hold: int, kmin: int
                ) -> tuple[np.ndarray, np.ndarray]:
    """Per row, the index in the chunk of the first step (overall step ``k0 + j + 1``) that
    ends ``hold`` quiet steps in a row at or after step ``kmin`` (-1: none), and the rows'
    quiet-run lengths after the chunk (``run``: the lengths before it)."""
    done_at = np.full(len(run), -1)
    run = run.copy()
    for j in range(q_state.shape[1]):
        run = np.where(q_state[:, j], run + 1, 0)
        k = k0 + j + 1
        hit = (done_at < 0) & (run >= hold) & (k >= kmin)
        done_at[hit] = j
    return done_at, run


class _MotionWindow:
    """The site's start and end position and path length over each of the last ``W`` chunks,
    per row: a row still moving at the cap is ``oscillating`` when its net displacement over
    the window is below :data:`OSCILLATION_RATIO` of its path, else ``moving``."""

    def __init__(self, n: int, W: int):
        self.W = W
        self.start = np.zeros((n, W, 3))
        self.end = np.zeros((n, W, 3))
        self.path = np.zeros((n, W))
        self.n_chunks = 0

    def record(self, active: np.ndarray, pos: np.ndarray, T: int) -> None:
        """One chunk's site positions ``pos`` ``(a, T, 3)`` of the rows ``active``."""
        c = self.n_chunks % self.W
        self.start[active, c] = pos[:, 0]
        self.end[active, c] = pos[:, -1]
        self.path[active, c] = (np.linalg.norm(np.diff(pos, axis=1), axis=2).sum(axis=1)
                                if T > 1 else 0.0)
        self.n_chunks += 1

    def oscillating(self, loc: np.ndarray) -> np.ndarray:
        """(len(loc),) bool over the chunks recorded so far (at most ``W``)."""
        used = min(self.n_chunks, self.W)
        first = (self.n_chunks - used) % self.W
        last = (self.n_chunks - 1) % self.W
        path = self.path[loc].sum(axis=1)
        disp = np.linalg.norm(self.end[loc, last] - self.start[loc, first], axis=1)
        return (path > 0) & (disp < OSCILLATION_RATIO * path)
