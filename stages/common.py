"""Small helpers shared by stage functions (no I/O, no Hydra).

Stage-function contract (the engine in ``pipeline/`` relies on it):

* keyword-only parameters; upstream outputs and config values arrive by name, config subtrees
  with a ``_target_`` already instantiated (a plant, an estimator, a controller);
* optional ``rng: numpy.random.Generator`` (derived by the engine from the root seed and the
  stage name) and ``progress`` (a factory ``progress(total=..., desc=...)`` returning a
  context-manager bar with ``.update(n)``; :func:`null_progress` when called directly);
* the return value is one of: a ``pandas.DataFrame``; a numeric/bool ``numpy.ndarray``; or a
  ``dict`` whose values are numeric/bool arrays, DataFrames, JSON-able scalars/lists/dicts,
  ``bytes`` (PNG, SVG or MCAP, recognised by magic), or fitted scikit-learn-compatible
  estimators (stored with skops, never pickle). Upstream stages receive exactly that value back.
* no file I/O, no global RNG, no Hydra/OmegaConf imports.
"""
from __future__ import annotations

import io
from contextlib import contextmanager
from typing import Iterator

import numpy as np


class _NullBar:
    def update(self, n: int = 1) -> None:
        pass

    def set_postfix_str(self, s: str) -> None:
        pass


@contextmanager
def null_progress(total: int | None = None, desc: str = "") -> Iterator[_NullBar]:
    """A progress factory that shows nothing (the default when a stage is called directly)."""
    yield _NullBar()


def fig_to_png(fig, dpi: int = 110) -> bytes:
    """Render a matplotlib figure to PNG bytes and close it."""
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    return buf.getvalue()


def workspace_figure(q: np.ndarray, at_limit: np.ndarray | None = None, *,
                     title: str = "Equilibrium fingertip positions") -> bytes:
    """PNG bytes of a 3-D scatter of configurations ``q`` (n, 3) in metres, drawn in cm (like
    thesis Fig. 4.3). ``at_limit`` (n,) bool marks samples that end at a joint limit."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    q = np.asarray(q, dtype=float) * 100.0
    fig = plt.figure(figsize=(6.0, 5.0))
    ax = fig.add_subplot(111, projection="3d")
    if at_limit is None:
        ax.scatter(q[:, 0], q[:, 1], q[:, 2], s=2, alpha=0.5, c="tab:blue", linewidths=0)
    else:
        at_limit = np.asarray(at_limit, dtype=bool)
        ax.scatter(q[~at_limit, 0], q[~at_limit, 1], q[~at_limit, 2], s=2, alpha=0.5,
                   c="tab:blue", linewidths=0, label=f"free ({int((~at_limit).sum())})")
        ax.scatter(q[at_limit, 0], q[at_limit, 1], q[at_limit, 2], s=2, alpha=0.6,
                   c="tab:red", linewidths=0, label=f"at a joint limit ({int(at_limit.sum())})")
        ax.legend(loc="upper left", fontsize=8, markerscale=4)
    span = np.ptp(q, axis=0) if len(q) else np.ones(3)
    ax.set_box_aspect(np.maximum(span, 0.25 * max(span.max(), 1e-9)))  # true proportions
    ax.set_xlabel("x (cm)")
    ax.set_ylabel("y (cm)")
    ax.set_zlabel("z (cm)")
    ax.set_title(title, fontsize=10)
    return fig_to_png(fig)
