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
