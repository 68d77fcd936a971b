"""Sample designs in activation space, and the thesis's reaching test targets.

Stage functions (see :mod:`motorlab.stages.common` for the contract): pure, keyword-only, seeded by an
explicit ``numpy.random.Generator``; no I/O, no global RNG.

:func:`sample` draws an ``(n, dim)`` design in the box ``[lower, upper]`` (activation space,
unitless; usually ``[0, 1]^m``). Every kind is built in the unit cube and mapped affinely onto
the box, so distances used by ``maximin_lhs`` are in box-normalised units. Kinds:

``grid``
    Regular grid, vertices included (axis values ``linspace(0, 1, levels_j)``), returned in
    sampling order = :func:`itertools.product` order (the last axis changes fastest), so
    consecutive rows are neighbours in activation space -- :func:`test_targets` relies on that.
    Per-axis counts: ``levels`` (an int for every axis, or one int per axis), or, if omitted,
    ``ceil(n ** (1 / dim))`` on every axis. When the grid has more than ``n`` points, ``subset``
    says which ``n`` are kept, always in product order: ``"first"`` keeps the first ``n`` (a
    truncated sweep: the top of the first axis is missing), ``"even"`` keeps ``n`` evenly spaced
    product-order indices (``round(linspace(0, size - 1, n))``: the whole box stays covered and
    consecutive rows are at most two grid steps apart).

    Thesis (§4.2): 39,000 samples "from a uniform grid" over 6 muscles. 39,000 is not a
    6th power and the thesis gives no levels; with ``n = 39000`` and no ``levels`` we use
    6 levels per axis (0, 0.2, …, 1; 6^6 = 46,656 points) and keep 39,000 of them
    (``subset: even`` by default). A complete grid of about that size is ``levels:
    [6, 6, 6, 6, 6, 5]`` with ``n = 38880``.
``uniform``
    Independent uniform random points (simple random sample).
``stratified``
    One uniform random point in each of ``n`` cells of a grid of ``levels`` (as for ``grid``,
    default ``ceil(n ** (1 / dim))`` per axis) equal cells. If the grid has more than ``n``
    cells, ``n`` distinct cells are drawn at random; rows follow the cells' product order.
``lhs``
    Plain random Latin hypercube: each column an independent random permutation of the ``n``
    strata (the design of :class:`scipy.stats.qmc.LatinHypercube`, drawn from ``rng``).
``maximin_lhs``
    Maximin Latin hypercube (thesis ch. 3: 350 points in the 7-D activation space, "generated
    with the maximin criterion", Joseph & Hung 2008). Best of ``n_starts`` random LHS by minimum
    pairwise distance (what MATLAB's ``lhsdesign(..., 'criterion', 'maximin')`` does, with
    ``n_starts = 5``), then ``n_iter`` greedy coordinate swaps within a column (Morris &
    Mitchell 1995): a swap keeps the Latin property and is accepted when it lowers the
    Morris–Mitchell criterion ``phi_p = (sum_{i<j} d_ij^-p)^(1/p)`` with ``p = 50``, a smooth
    surrogate of ``-min d_ij`` that also counts how many pairs sit at the minimum. One row of
    each tried swap is the row with the largest share of ``phi_p`` (an end of the closest
    pair). Costs O(n * dim) per swap and O(n^2) memory.

For ``lhs`` and ``maximin_lhs``, ``centered`` puts the points at the centres of their cells
(values ``(k + 0.5) / n``) instead of uniformly inside them (the default, like MATLAB's
``'smooth', 'on'`` and scipy's ``scramble=True``).

Design ranges
------------------------
Every kind takes ``low`` / ``high``: the box in actuator control units, a number (every
actuator) or one number per actuator; ``high`` may also be ``"auto"``. ``null`` (the default)
means the plant's own default (``plant.design_low`` / ``plant.design_high`` where the plant has
them), else the actuators' ``ctrlrange``. The pipelines resolve them once, in the cached
``design_range`` stage (:func:`ranges`), which also runs the ``auto`` search
(:func:`auto_high`; ``auto_target``, default 0.2, is the largest fraction of pilot samples
allowed at a joint limit, ``auto_pilot`` the pilot size). The design stage still draws in the
unit box (so its key does not depend on the plant); the simulate stage maps it onto the
resolved box (its ``bounds`` input: ``low + U (high - low)``, with the default box exactly the
old mapping onto the ctrlrange), and chapter 5's identification designs (AVM and gains
locations) draw in the same box. Plan time checks the values against the plant (length = number
of actuators, ``ctrl_low <= low < high <= ctrl_high``) without simulating: :func:`check_range`.
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from numbers import Integral, Real
from typing import Literal

import numpy as np
from scipy.spatial.distance import pdist
from sklearn.base import BaseEstimator

from motorlab._sklearn import Interval, StrOptions
from motorlab.plants.ranges import _range_values, _show, check_range  # noqa: F401 (re-exported)

Kind = Literal["grid", "uniform", "stratified", "lhs", "maximin_lhs"]
KINDS: tuple[str, ...] = ("grid", "uniform", "stratified", "lhs", "maximin_lhs")

#: Options that only some kinds read; passing one to another kind is an error (it would do nothing).
_OPTIONS_OF: dict[str, frozenset[str]] = {
    "grid": frozenset({"levels", "subset"}),
    "uniform": frozenset(),
    "stratified": frozenset({"levels"}),
    "lhs": frozenset({"centered"}),
    "maximin_lhs": frozenset({"centered", "n_starts", "n_iter"}),
}
#: Options every kind takes (the design range, see the module docstring).
_RANGE_OPTIONS = frozenset({"low", "high", "auto_target", "auto_pilot"})

_MAXIMIN_P = 50.0       # Morris–Mitchell exponent: large enough to act like maximin
_MAXIMIN_MAX_N = 20_000  # the swap search keeps an (n, n) matrix


# -- validation ---------------------------------------------------------------------------------
def _check_int(name: str, value, low: int, high: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, Integral):
        raise TypeError(f"{name} must be an integer, got {value!r} ({type(value).__name__})")
    value = int(value)
    if value < low or (high is not None and value > high):
        rng_txt = f">= {low}" if high is None else f"in [{low}, {high}]"
        raise ValueError(f"{name} must be {rng_txt}, got {value}")
    return value


def _check_rng(rng) -> np.random.Generator:
    if not isinstance(rng, np.random.Generator):
        raise TypeError(
            f"rng must be a numpy.random.Generator (e.g. numpy.random.default_rng(seed)), "
            f"got {type(rng).__name__}")
    return rng


def _check_bounds(lower, upper, dim: int) -> tuple[np.ndarray, np.ndarray]:
    lo = np.asarray(lower, dtype=float)
    hi = np.asarray(upper, dtype=float)
    try:
        lo = np.broadcast_to(lo, (dim,)).copy()
        hi = np.broadcast_to(hi, (dim,)).copy()
    except ValueError:
        raise ValueError(
            f"lower and upper must be scalars or have {dim} entries (dim), got shapes "
            f"{np.shape(lower)} and {np.shape(upper)}") from None
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        raise ValueError("lower and upper must be finite")
    if np.any(hi <= lo):
        bad = np.flatnonzero(hi <= lo).tolist()
        raise ValueError(f"upper must exceed lower on every axis; fails on axes {bad}")
    return lo, hi


def _grid_levels(n: int, dim: int, levels) -> tuple[int, ...]:
    """Per-axis counts: the given ``levels`` (int or one per axis) or ceil(n^(1/dim))."""
    if levels is None:
        per_axis = max(1, round(n ** (1.0 / dim)))
        while per_axis ** dim < n:  # robust integer ceil of the dim-th root
            per_axis += 1
        while per_axis > 1 and (per_axis - 1) ** dim >= n:
            per_axis -= 1
        return (per_axis,) * dim
    if isinstance(levels, Integral) and not isinstance(levels, bool):
        levels = [levels] * dim
    if not isinstance(levels, Sequence) or isinstance(levels, str) or len(levels) != dim:
        raise ValueError(f"levels must be an int or a list of {dim} ints (one per axis), "
                         f"got {levels!r}")
    out = tuple(_check_int(f"levels[{j}]", v, 1) for j, v in enumerate(levels))
    size = math.prod(out)
    if size < n:
        raise ValueError(f"a grid with levels {list(out)} has {size} points, fewer than n={n}")
    return out


def _product_rows(levels: tuple[int, ...], flat: np.ndarray) -> np.ndarray:
    """Grid multi-indices (len(flat), dim) of product-order positions ``flat``."""
    return np.stack(np.unravel_index(flat, levels), axis=1)


# -- kinds (all in the unit cube) ----------------------------------------------------------------
def _grid(n: int, dim: int, levels, subset: str) -> np.ndarray:
    lv = _grid_levels(n, dim, levels)
    size = math.prod(lv)
    if subset == "first":
        flat = np.arange(n)
    elif subset == "even":
        flat = np.round(np.linspace(0, size - 1, n)).astype(np.int64) if n > 1 else np.zeros(1, np.int64)
    else:
        raise ValueError(f"subset must be one of ['first', 'even'], got {subset!r}")
    idx = _product_rows(lv, flat)
    denom = np.maximum(np.asarray(lv) - 1, 1)
    # a single level sits in the middle of the axis
    return np.where(np.asarray(lv) > 1, idx / denom, 0.5)


def _stratified(n: int, dim: int, rng: np.random.Generator, levels) -> np.ndarray:
    lv = _grid_levels(n, dim, levels)
    size = math.prod(lv)
    flat = np.arange(n) if size == n else np.sort(rng.choice(size, size=n, replace=False))
    idx = _product_rows(lv, flat)
    return (idx + rng.random((n, dim))) / np.asarray(lv)


def _lhs(n: int, dim: int, rng: np.random.Generator, centered: bool) -> np.ndarray:
    perms = rng.permuted(np.tile(np.arange(n), (dim, 1)), axis=1).T  # (n, dim)
    jitter = 0.5 if centered else rng.random((n, dim))
    return (perms + jitter) / n


def _maximin_lhs(n: int, dim: int, rng: np.random.Generator, centered: bool, n_starts: int,
                 n_iter: int) -> np.ndarray:
    if n > _MAXIMIN_MAX_N:
        raise ValueError(f"maximin_lhs keeps an (n, n) distance matrix; n={n} exceeds "
                         f"{_MAXIMIN_MAX_N} -- use kind 'lhs' for designs this large")
    starts = [_lhs(n, dim, rng, centered) for _ in range(n_starts)]
    if n < 3 or n_iter == 0:
        return max(starts, key=lambda x: pdist(x).min() if n > 1 else 0.0)
    X = max(starts, key=lambda x: pdist(x).min()).copy()

    p = _MAXIMIN_P
    D = np.sqrt(((X[:, None, :] - X[None, :, :]) ** 2).sum(-1))
    scale = D[np.triu_indices(n, 1)].min()
    # E[i, j] = (d_ij / scale)^-p, 0 on the diagonal; row sums = each row's share of phi_p^p.
    with np.errstate(divide="ignore", over="ignore"):
        E = (D / scale) ** -p
    np.fill_diagonal(E, 0.0)
    E = np.minimum(E, 1e300)
    share = E.sum(axis=1)
    # Half of the tries move the worst row (greedy on the bottleneck), half a random row (so
    # the search does not stall on a row that no swap can improve).
    worst = rng.random(n_iter) < 0.5
    firsts = rng.integers(0, n, size=n_iter)
    others = rng.integers(0, n - 1, size=n_iter)
    cols = rng.integers(0, dim, size=n_iter)
    for t in range(n_iter):
        i = int(np.argmax(share)) if worst[t] else int(firsts[t])
        j = int(others[t])
        j += j >= i  # any row but i
        c = int(cols[t])
        xi, xj = X[i].copy(), X[j].copy()
        xi[c], xj[c] = X[j, c], X[i, c]
        di = np.sqrt(((X - xi) ** 2).sum(axis=1))
        dj = np.sqrt(((X - xj) ** 2).sum(axis=1))
        di[j] = dj[i] = D[i, j]  # the pair's own distance does not change under the swap
        di[i] = dj[j] = np.inf
        with np.errstate(divide="ignore", over="ignore"):
            ei = np.minimum((di / scale) ** -p, 1e300)
            ej = np.minimum((dj / scale) ** -p, 1e300)
        ei[i] = ej[j] = 0.0
        # change of sum_{k<l} E_kl: only rows i and j change (their shared entry E_ij does not)
        delta = (ei.sum() - E[i].sum()) + (ej.sum() - E[j].sum())
        if delta < 0.0:
            share += (ei - E[i]) + (ej - E[j])
            share[i] = ei.sum()
            share[j] = ej.sum()
            X[i, c], X[j, c] = xi[c], xj[c]
            di[i] = dj[j] = 0.0
            D[i, :] = D[:, i] = di
            D[j, :] = D[:, j] = dj
            E[i, :] = E[:, i] = ei
            E[j, :] = E[:, j] = ej
    return X


# -- stage functions -------------------------------------------------------------------------------
class Design(BaseEstimator):
    """The ``design`` group's contract (``conf/design/*.yaml``: ``_target_`` this class, ``kind``
    and its options; a pipeline's ``sample`` stage takes the option spread into its keywords,
    ``with: ["${design}", {n: …}]``, the ``design_range`` stage its options), as the other
    component kinds have it: the constructor stores the parameters, constraints are
    ``_parameter_constraints`` (scikit-learn's), checked here and by ``motorlab.pipeline.config.schema`` at
    compose time; :meth:`sample` draws with :func:`sample`. Options a kind does not read are an
    error (``_OPTIONS_OF``)."""

    _check_at_plan_ = True   # pipeline.schema builds it at plan time (the kind/option rule)
    _parameter_constraints = {
        "kind": [StrOptions(set(KINDS))],
        "levels": [Interval(Integral, 1, None, closed="left"), "array-like", None],
        "subset": [StrOptions({"first", "even"}), None],
        "centered": ["boolean", None],
        "n_starts": [Interval(Integral, 1, None, closed="left"), None],
        "n_iter": [Interval(Integral, 0, None, closed="left"), None],
        "low": [Real, "array-like", None],
        "high": [Real, "array-like", StrOptions({"auto"}), None],
        "auto_target": [Interval(Real, 0.0, 1.0, closed="neither"), None],
        "auto_pilot": [Interval(Integral, 2, None, closed="left"), None],
    }

    def __init__(self, *, kind: Kind = "uniform", levels=None, subset=None, centered=None,
                 n_starts=None, n_iter=None, low=None, high=None, auto_target=None,
                 auto_pilot=None):
        self.kind = kind
        self.levels = levels
        self.subset = subset
        self.centered = centered
        self.n_starts = n_starts
        self.n_iter = n_iter
        self.low = low
        self.high = high
        self.auto_target = auto_target
        self.auto_pilot = auto_pilot

    def check_params(self) -> "Design":
        """The constraints, the range values and the kind/option rule (on use, and at plan time:
        ``_check_at_plan_``); returns self."""
        if self.kind not in KINDS:
            raise ValueError(f"unknown design kind {self.kind!r}; allowed kinds: {list(KINDS)}")
        self._validate_params()
        _range_values(self.low, self.high)   # numbers (or "auto" for high); the plant checks the rest
        given = {k for k, v in self.get_params().items()
                 if k != "kind" and v is not None and k not in _RANGE_OPTIONS}
        unused = sorted(given - _OPTIONS_OF[self.kind])
        if unused:
            raise ValueError(f"design kind {self.kind!r} does not take option(s) {unused}; it takes "
                             f"{sorted(_OPTIONS_OF[self.kind]) or 'none'}")
        return self

    def sample(self, *, n: int, dim: int, rng: np.random.Generator, lower=0.0, upper=1.0) -> np.ndarray:
        """An ``(n, dim)`` design in ``[lower, upper]`` (:func:`sample`)."""
        self.check_params()
        n = _check_int("n", n, 1)
        dim = _check_int("dim", dim, 1)
        rng = _check_rng(rng)
        lo, hi = _check_bounds(lower, upper, dim)
        kind, levels, centered = self.kind, self.levels, self.centered
        if kind == "grid":
            U = _grid(n, dim, levels, "even" if self.subset is None else self.subset)
        elif kind == "uniform":
            U = rng.random((n, dim))
        elif kind == "stratified":
            U = _stratified(n, dim, rng, levels)
        elif kind == "lhs":
            U = _lhs(n, dim, rng, bool(centered))
        else:
            U = _maximin_lhs(n, dim, rng, bool(centered),
                             _check_int("n_starts", 5 if self.n_starts is None else self.n_starts, 1),
                             _check_int("n_iter", 20 * n if self.n_iter is None else self.n_iter, 0))
        return np.clip(lo + (hi - lo) * U, lo, hi)


def sample(*, kind: Kind, n: int, dim: int, rng: np.random.Generator,
           lower: float | Sequence[float] = 0.0, upper: float | Sequence[float] = 1.0,
           levels: int | Sequence[int] | None = None,
           subset: Literal["first", "even"] | None = None,
           centered: bool | None = None,
           n_starts: int | None = None,
           n_iter: int | None = None,
           low: float | Sequence[float] | None = None,
           high: float | Sequence[float] | str | None = None,
           auto_target: float | None = None,
           auto_pilot: int | None = None) -> np.ndarray:
    """Draw an ``(n, dim)`` sample design in the box ``[lower, upper]`` (see module docstring).

    Parameters
    ----------
    kind : {"grid", "uniform", "stratified", "lhs", "maximin_lhs"}
    n : int >= 1 -- number of points (rows).
    dim : int >= 1 -- number of inputs (e.g. muscles).
    rng : numpy.random.Generator -- the only source of randomness (``grid`` draws nothing).
    lower, upper : float or (dim,) floats -- box bounds, ``upper > lower`` on every axis.
    levels : int or (dim,) ints, optional -- ``grid`` / ``stratified``: points (cells) per axis;
        default ``ceil(n ** (1/dim))`` per axis. The grid must have at least ``n`` points.
    subset : {"first", "even"}, optional -- ``grid``: which ``n`` points of a larger grid to
        keep, in product order (default ``"even"``).
    centered : bool, optional -- ``lhs`` / ``maximin_lhs``: points at cell centres (default False).
    n_starts : int >= 1, optional -- ``maximin_lhs``: random LHS drawn, best kept (default 5).
    n_iter : int >= 0, optional -- ``maximin_lhs``: coordinate swaps tried (default ``20 * n``).
    low, high, auto_target, auto_pilot -- the design range options (module docstring): checked
        here, applied by the pipelines' ``design_range`` stage (:func:`ranges`) and the simulate
        stage, not here: the design itself stays in ``[lower, upper]`` (the unit box in the
        pipelines), so it does not depend on the plant.

    Returns
    -------
    (n, dim) float array, rows in sampling order, every entry in ``[lower, upper]``.

    Raises
    ------
    ValueError -- unknown ``kind``, non-positive ``n``/``dim``, bad bounds, an option that the
        kind does not read, a grid smaller than ``n``.
    TypeError -- non-integer counts, ``rng`` not a Generator.
    """
    return Design(kind=kind, levels=levels, subset=subset, centered=centered, n_starts=n_starts,
                  n_iter=n_iter, low=low, high=high, auto_target=auto_target,
                  auto_pilot=auto_pilot).sample(n=n, dim=dim, rng=rng, lower=lower, upper=upper)


# -- design ranges ----------------------------------------------------------------------
AUTO_TARGET = 0.2   #: design.auto_target default: at most 20 % of the pilot at a joint limit
AUTO_PILOT = 64     #: design.auto_pilot default: pilot samples per bisection step


def ranges(*, plant, design: dict | None = None, rng: np.random.Generator) -> dict:
    """The ``design_range`` stage: the box every design of the pipeline draws in.

    ``design``: the ``design`` group's options (``kind`` and its options, ``low``, ``high``,
    ``auto_target``, ``auto_pilot``: ``${motorlab_params:${design}}``, the option without its
    ``_target_``). ``low`` / ``high`` ``None``: the plant's ``design_low`` /
    ``design_high`` when it has them, else the actuators' ctrlrange. ``high="auto"``: the
    largest per-actuator upper bounds found by :func:`auto_high` on a pilot of ``auto_pilot``
    points of the same design kind and options.

    Returns a dict: ``low``, ``high`` (m,) in control units, ``ctrl_low``, ``ctrl_high`` (m,),
    and ``info`` (JSON: ``actuators``, ``auto`` (bool), and for ``auto`` the ``target``, the
    pilot size, the number of pilot evaluations, the at-limit fraction of the chosen box).
    """
    design = dict(design or {})
    low, high = design.get("low"), design.get("high")
    names = tuple(plant.muscles)
    clo, chi = (np.asarray(b, dtype=float) for b in plant.activation_bounds())
    keys = ["design.low", "design.high"]
    if low is None and getattr(plant, "design_low", None) is not None:
        low, keys[0] = plant.design_low, "plant.design_low"
    if high is None and getattr(plant, "design_high", None) is not None:
        high, keys[1] = plant.design_high, "plant.design_high"
    lo, hi = check_range(low, high, actuators=names, ctrl_low=clo, ctrl_high=chi, keys=tuple(keys))
    info: dict = {"actuators": list(names), "auto": False}
    if isinstance(hi, str):
        n_pilot = AUTO_PILOT if design.get("auto_pilot") is None else int(design["auto_pilot"])
        target = AUTO_TARGET if design.get("auto_target") is None else float(design["auto_target"])
        kind_opts = {k: v for k, v in design.items() if k not in _RANGE_OPTIONS and not k.startswith("_")}
        if "kind" in kind_opts:
            if kind_opts["kind"] == "grid" and kind_opts.get("levels") is not None:
                kind_opts["levels"] = None   # the pilot is a small grid of its own
            if kind_opts["kind"] == "stratified":
                kind_opts["levels"] = None
            pilot = sample(**kind_opts, n=n_pilot, dim=len(names), rng=rng)
        else:
            pilot = None
        res = auto_high(plant=plant, low=lo, target=target, n_pilot=n_pilot, rng=rng, pilot=pilot)
        hi = res.pop("high")
        info.update(auto=True, **res)
    return {"low": lo, "high": np.asarray(hi, dtype=float), "ctrl_low": clo, "ctrl_high": chi,
            "info": info}


def _pilot_fraction(plant, U: np.ndarray) -> float:
    """Fraction of the settled pilot activations ``U`` whose state rests on a joint limit (as the
    diagnose stage counts it; 1 when none settles)."""
    eq, states = plant.settle_states(U)
    ok = np.asarray(eq.converged, dtype=bool)
    if not ok.any():
        return 1.0
    return float(np.mean(np.asarray(plant.limit_mask(states), dtype=bool)[ok]))


def auto_high(*, plant, low, target: float = AUTO_TARGET, n_pilot: int = AUTO_PILOT,
              rng: np.random.Generator, scale_steps: int = 6, axis_steps: int = 4,
              pilot: np.ndarray | None = None) -> dict:
    """``design.high: auto``: the largest per-actuator upper bounds whose pilot samples keep the
    fraction at a joint limit at most ``target``.

    A pilot ``P`` in the unit cube (``pilot``: the design kind's own ``n_pilot`` points, given
    by :func:`ranges`; else a Latin hypercube of ``n_pilot`` points) is fixed; a box
    ``[low, h]`` is scored by settling ``low + P (h - low)`` and counting the settled samples
    whose state rests on a joint limit (the plant's ``limit_mask``), as a fraction of the
    settled ones. The search, assuming the fraction grows with ``h``:

    1. the full ctrlrange; if it passes, it is kept (nothing to do);
    2. bisection (``scale_steps``) on a common scale ``s`` in ``(0, 1]``: ``h = low + s
       (ctrl_high - low)``, keeping the largest passing ``s``;
    3. per actuator in order, bisection (``axis_steps``) of its own bound between the common
       scale's value and its ctrlrange end, the others fixed: the bounds grow where the
       actuator does not push the model onto a limit.

    Cost: at most ``1 + scale_steps + m * axis_steps`` pilot settles (``n_pilot`` rows each).
    If even the smallest tried scale fails, that box is returned and ``reached`` is False.
    Returns dict: ``high`` (m,), ``target``, ``pilot``, ``evaluations``, ``at_limit`` (the
    chosen box's pilot fraction), ``reached`` (bool).
    """
    from motorlab.plants.base import has_ability

    if not has_ability(plant, "joint_limits"):
        raise ValueError(f"design.high: auto needs a plant that reports joint limits (MJCF plants); "
                         f"{type(plant).__name__} does not")
    clo, chi = (np.asarray(b, dtype=float) for b in plant.activation_bounds())
    lo = np.asarray(low, dtype=float)
    m = lo.size
    P = _lhs(int(n_pilot), m, rng, centered=False) if pilot is None else np.asarray(pilot, dtype=float)
    n_pilot = len(P)
    evals = 0

    def frac(h: np.ndarray) -> float:
        nonlocal evals
        evals += 1
        return _pilot_fraction(plant, lo + P * (h - lo))

    f = frac(chi)
    if f <= target:
        return {"high": chi.copy(), "target": float(target), "pilot": int(n_pilot),
                "evaluations": evals, "at_limit": f, "reached": True}
    a, fa, reached = _common_scale(frac, lo, chi, target, scale_steps)
    h, f_best = _grow_each_axis(frac, lo + a * (chi - lo), fa, chi, target, axis_steps if reached else 0)
    return {"high": h, "target": float(target), "pilot": int(n_pilot), "evaluations": evals,
            "at_limit": float(f_best), "reached": bool(reached)}


def _common_scale(frac, lo: np.ndarray, chi: np.ndarray, target: float, steps: int
                  ) -> tuple[float, float, bool]:
    """Step 2 of :func:`auto_high`: bisection on one scale ``s`` of ``[lo, chi]``; (the largest
    passing scale — the smallest tried when none passed —, its fraction, whether one passed)."""
    a, b, fa = 0.0, 1.0, None    # largest passing / smallest failing scale
    for _ in range(steps):
        s = 0.5 * (a + b)
        fs = frac(lo + s * (chi - lo))
        if fs <= target:
            a, fa = s, fs
        else:
            b = s
    if fa is None:   # nothing passed: the smallest scale tried
        return b, frac(lo + b * (chi - lo)), False
    return a, fa, True


def _grow_each_axis(frac, h: np.ndarray, f_best: float, chi: np.ndarray, target: float,
                    steps: int) -> tuple[np.ndarray, float]:
    """Step 3 of :func:`auto_high`: per actuator in order, bisection of its bound between ``h``
    and its ctrlrange end, the others fixed; (the bounds, the last passing fraction)."""
    for j in range(len(h)):
        ok, bad = h[j], chi[j]
        for _ in range(steps):
            trial = h.copy()
            trial[j] = 0.5 * (ok + bad)
            ft = frac(trial)
            if ft <= target:
                ok, f_best = trial[j], ft
            else:
                bad = trial[j]
        h[j] = ok
    return h, f_best


def test_targets(*, q, n: int, rng: np.random.Generator, window: int = 4,
                 replace: bool = False) -> dict[str, np.ndarray]:
    """Reaching test targets as in the thesis (§4.2).

    Each target is the mean of a random training configuration and the ``window - 1``
    configurations that follow it in sampling order (thesis: the three that follow, 500 targets).
    Consecutive design points are close in activation space (grid order), so the mean is likely
    reachable even though the configuration space is not convex.

    Parameters
    ----------
    q : (N, d) array -- training configurations in sampling order (e.g. fingertip positions, m).
    n : int >= 1 -- number of targets.
    rng : numpy.random.Generator
    window : int >= 1 -- configurations averaged per target (thesis: 4).
    replace : bool -- draw start indices with replacement (default False: distinct starts, which
        needs ``n <= N - window + 1``).

    Returns
    -------
    dict with ``"q"``: (n, d) float targets (units of ``q``) and ``"start"``: (n,) int64 start
    indices ``i`` (target = ``q[i : i + window].mean(0)``, ``i + window - 1 < N``), in draw order.
    """
    q = np.asarray(q, dtype=float)
    if q.ndim != 2:
        raise ValueError(f"q must be a 2-D (N, d) array of configurations, got shape {q.shape}")
    if not np.all(np.isfinite(q)):
        raise ValueError("q contains NaN or Inf; drop failed samples first")
    n = _check_int("n", n, 1)
    window = _check_int("window", window, 1)
    rng = _check_rng(rng)
    n_starts = q.shape[0] - window + 1
    if n_starts < 1:
        raise ValueError(f"q has {q.shape[0]} rows; need at least window={window}")
    if not replace and n > n_starts:
        raise ValueError(f"cannot draw n={n} distinct start indices from {n_starts} "
                         f"(N={q.shape[0]}, window={window}); pass replace=True or lower n")
    start = rng.choice(n_starts, size=n, replace=bool(replace)).astype(np.int64)
    targets = q[start[:, None] + np.arange(window)].mean(axis=1)
    return {"q": targets, "start": start}


test_targets.__test__ = False  # its name starts with "test_": tell pytest it is not a test


__all__ = ["KINDS", "Kind", "sample", "test_targets", "ranges", "auto_high", "check_range"]
