"""A tiny linear plant with closed-form equilibria, AVM and inverse: the oracle of the tests.

Dynamics (unit mass, per configuration axis)::

    q'' = -K (q - q0) - D q' + B u,      u in [0, 1]^m

discretised exactly (zero-order hold on u) with step ``timestep``. The equilibrium under a
constant activation is ``q_eq = q0 + K^{-1} B u`` (closed form), so a learner's inverse can be
checked against :meth:`ToyPlant.inverse`. Because the discretisation is exact, one controller
step of length ``h`` changes the velocity by ``(Ad_h @ x + Bd_h @ u)`` — also closed form
(:meth:`true_avm`).
"""
from __future__ import annotations

from numbers import Integral, Real
from pathlib import Path

import numpy as np
from scipy.linalg import expm
from scipy.optimize import lsq_linear
from sklearn.base import BaseEstimator

from motorlab._component import BuiltOnFirstUse
from motorlab._sklearn import Interval
from motorlab.plants.base import Equilibria, UnstableSimulation


def _default_B(dim: int, n_muscles: int) -> np.ndarray:
    # Antagonistic pairs along each axis, with a little cross-coupling so nothing is diagonal.
    B = np.zeros((dim, n_muscles))
    for j in range(n_muscles):
        axis = (j // 2) % dim
        B[axis, j] = 1.0 if j % 2 == 0 else -1.0
        B[(axis + 1) % dim, j] += 0.15 * (1 if j % 3 else -1)
    return B


class ToyPlant(BuiltOnFirstUse, BaseEstimator):
    """Linear mass-spring-damper plant (see module docstring).

    Parameters
    ----------
    dim : int — configuration dimension (2 or 3).
    n_muscles : int — number of actuators (>= dim).
    stiffness, damping : float — K = stiffness·I (1/s²), D = damping·I (1/s).
    gain : float — scale of B (m/s² per unit activation).
    timestep : float — integration step (s).
    settle_tol : float — settled when |q'| < settle_tol (m/s).
    max_time : float — settling cap (s).
    nan_above : float or None — failure injection for tests: a NaN state when u[0] > nan_above.
    """

    # scikit-learn's constraint system: checked by BaseEstimator._validate_params here and by
    # pipeline.schema at compose time (the same code).
    _parameter_constraints = {
        "dim": [Interval(Integral, 1, 6, closed="both")],
        "n_muscles": [Interval(Integral, 1, 32, closed="both")],
        "stiffness": [Interval(Real, 1e-6, 1e6, closed="both")],
        "damping": [Interval(Real, 0.0, 1e6, closed="both")],
        "gain": [Interval(Real, 1e-9, 1e6, closed="both")],
        "timestep": [Interval(Real, 1e-6, 1.0, closed="both")],
        "settle_tol": [Interval(Real, 0.0, 1e3, closed="both")],
        "max_time": [Interval(Real, 1e-6, 1e4, closed="both")],
        "nan_above": [Interval(Real, 0.0, 1.0, closed="both"), None],
    }

    def __init__(self, *, dim: int = 3, n_muscles: int = 6, stiffness: float = 400.0,
                 damping: float = 40.0, gain: float = 20.0, timestep: float = 0.001,
                 settle_tol: float = 1e-5, max_time: float = 2.0,
                 nan_above: float | None = None):
        self.dim = dim
        self.n_muscles = n_muscles
        self.stiffness = stiffness
        self.damping = damping
        self.gain = gain
        self.timestep = timestep
        self.settle_tol = settle_tol
        self.max_time = max_time
        self.nan_above = nan_above

    def _build(self) -> None:
        """Check the parameters and set up the model (on first use; see :mod:`motorlab._component`)."""
        self._validate_params()
        dim, n_muscles, gain = self.dim, self.n_muscles, self.gain
        self.muscles = tuple(f"m{i}" for i in range(n_muscles))
        self.config_names = ("x", "y", "z", "w", "v", "s")[:dim]
        self.B = gain * _default_B(dim, n_muscles)
        self.K = self.stiffness * np.eye(dim)
        self.D = self.damping * np.eye(dim)
        self.q0 = np.zeros(dim)
        self._disc: dict[float, tuple[np.ndarray, np.ndarray]] = {}
        self.reset()

    # -- linear algebra ---------------------------------------------------------------------
    def _discrete(self, h: float) -> tuple[np.ndarray, np.ndarray]:
        """Exact ZOH discretisation for step h: x+ = Ad x + Bd u + cd (x = [q - q0, q'])."""
        if h not in self._disc:
            d, m = self.dim, self.n_muscles
            A = np.block([[np.zeros((d, d)), np.eye(d)], [-self.K, -self.D]])
            Bc = np.vstack([np.zeros((d, m)), self.B])
            M = np.zeros((2 * d + m, 2 * d + m))
            M[: 2 * d, : 2 * d] = A
            M[: 2 * d, 2 * d:] = Bc
            E = expm(M * h)
            self._disc[h] = (E[: 2 * d, : 2 * d], E[: 2 * d, 2 * d:])
        return self._disc[h]

    def equilibrium(self, u: np.ndarray) -> np.ndarray:
        """Closed-form equilibrium configuration(s) for activation(s) u (…, m) → (…, dim)."""
        return self.q0 + np.asarray(u) @ np.linalg.solve(self.K, self.B).T

    def inverse(self, q: np.ndarray) -> np.ndarray:
        """Least-squares activation in [0,1]^m whose equilibrium is closest to q (one target)."""
        G = np.linalg.solve(self.K, self.B)
        return lsq_linear(G, np.asarray(q) - self.q0, bounds=(0.0, 1.0), method="bvls").x

    def true_avm(self, h: float) -> np.ndarray:
        """Exact activation→velocity-change matrix for one controller step h (dim × m)."""
        _, Bd = self._discrete(h)
        return Bd[self.dim:, :]

    # -- protocol ------------------------------------------------------------------------------
    def activation_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return np.zeros(self.n_muscles), np.ones(self.n_muscles)

    def reset(self) -> None:
        self._x = np.zeros(2 * self.dim)
        self._x[: self.dim] = 0.0

    def get_state(self) -> np.ndarray:
        return self._x.copy()

    def set_state(self, state: np.ndarray) -> None:
        self.check_params()   # build first: the build's reset() must not overwrite this state
        state = np.asarray(state, dtype=float)
        if state.shape != (2 * self.dim,):
            raise ValueError(f"toy state must have shape ({2 * self.dim},), got {state.shape}")
        self._x = state.copy()

    def config(self) -> np.ndarray:
        return self.q0 + self._x[: self.dim]

    def config_velocity(self) -> np.ndarray:
        return self._x[self.dim:].copy()

    def _check(self, u: np.ndarray) -> np.ndarray:
        u = np.asarray(u, dtype=float)
        if u.shape[-1] != self.n_muscles:
            raise ValueError(f"activation must have {self.n_muscles} entries, got {u.shape[-1]}")
        return u

    def step(self, u: np.ndarray, duration: float) -> None:
        u = self._check(u)
        n = max(1, int(round(duration / self.timestep)))
        Ad, Bd = self._discrete(self.timestep)
        uc = np.clip(u, 0.0, 1.0)
        for _ in range(n):
            self._x = Ad @ self._x + Bd @ uc
        if self.nan_above is not None and u[0] > self.nan_above:
            self._x = self._x * np.nan
        if not np.all(np.isfinite(self._x)):
            raise UnstableSimulation(f"toy plant state is not finite after u={u.tolist()}")

    def settle(self, u: np.ndarray) -> tuple[np.ndarray, bool, int]:
        eq = self.settle_batch(np.asarray(u, dtype=float)[None, :])
        return eq.q[0], bool(eq.converged[0]), int(eq.steps[0])

    def settle_batch(self, U: np.ndarray, progress=None) -> Equilibria:
        """Simulate every row of U from rest until |q'| < settle_tol (or max_time)."""
        U = np.clip(self._check(np.atleast_2d(U)), 0.0, 1.0)
        n = U.shape[0]
        Ad, Bd = self._discrete(self.timestep)
        X = np.zeros((n, 2 * self.dim))
        steps = np.zeros(n, dtype=np.int64)
        done = np.zeros(n, dtype=bool)
        cap = int(round(self.max_time / self.timestep))
        BU = U @ Bd.T
        for k in range(1, cap + 1):
            active = ~done
            X[active] = X[active] @ Ad.T + BU[active]
            steps[active] = k
            speed = np.linalg.norm(X[:, self.dim:], axis=1)
            done |= (speed < self.settle_tol) & (k > 10)
            if done.all():
                break
        if self.nan_above is not None:
            X[U[:, 0] > self.nan_above] = np.nan
        if progress is not None:
            progress(n)
        return Equilibria(q=self.q0 + X[:, : self.dim], converged=done.copy(), steps=steps)

    def model_files(self) -> list[Path]:
        return []

    def check_control_step(self, dt: float, what: str = "control step") -> None:
        """ValueError unless ``dt`` is a whole number of this model's timestep (plan time too)."""
        from motorlab.plants.base import check_control_step

        check_control_step(self, dt, what)

    def check_design_range(self, low, high, *, keys: tuple[str, str] = ("design.low", "design.high"),
                           name: str | None = None) -> None:
        """``low`` / ``high`` against this plant's activation bounds (``plan`` calls it)."""
        from motorlab.plants.ranges import check_plant_range

        check_plant_range(self, low, high, keys=keys, name=name)
