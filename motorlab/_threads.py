"""One thread for the BLAS / OpenMP pools around work made of many small linear-algebra calls
(the face's banded Newton solves, the kriging MLE's small factorisations), shared by the domain
folders (plants/, learners/), which may not import each other.

Why: OpenBLAS parallelises even a small banded Cholesky, and on a two-core machine whose other
core is busy (a second stage worker, pytest-xdist, another user) its threads wait on each other:
the plain face's pose range took 19 s instead of 0.9 s for 60 poses once scikit-learn was
imported (measured with ``OPENBLAS_NUM_THREADS`` unset and set to 1). The results checked were
bit-identical with one thread and with two (that pose range; chapter 3's quick tables)."""
from __future__ import annotations

from typing import Any

_TPC: Any = None


def one_thread():
    """A context limiting every BLAS / OpenMP pool loaded so far to one thread (the controller
    that finds them is built once: scanning the loaded libraries costs milliseconds, entering
    the context microseconds)."""
    global _TPC
    if _TPC is None:
        from threadpoolctl import ThreadpoolController

        _TPC = ThreadpoolController()
    return _TPC.limit(limits=1)
