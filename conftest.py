import os

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")


def pytest_configure(config):
    """The per-user memo (pipeline/core/memo.py) of a test run is its own: a directory made for
    the run, shared by its xdist workers (they inherit the environment) and removed after it, so
    that what other checkouts and earlier runs memoised cannot reach a test (CI's home directory
    is not a fresh one). ``MOTORLAB_CACHE`` set by the caller is kept."""
    if hasattr(config, "workerinput"):
        return
    _compile_first_party()
    if "MOTORLAB_CACHE" in os.environ:
        return
    import tempfile

    config._motorlab_cache = tempfile.mkdtemp(prefix="motorlab-test-cache-")
    os.environ["MOTORLAB_CACHE"] = config._motorlab_cache


#: the first-party packages of the checkout (pyproject's packages)
FIRST_PARTY = ("motorlab", "pipeline", "stages", "plants", "learners", "controllers", "tasks")


def _compile_first_party() -> None:
    """With ``PYTHONDONTWRITEBYTECODE`` set (as on these machines), no process writes ``.pyc`` files,
    so every one of the suite's ~450 CLI subprocesses compiled the checkout's modules from source
    (about 0.3 s of CPU each). Byte-compiled once here, they are read as usual (the flag only stops
    writing); a stale one is recompiled in memory by Python as always. An installed wheel has its
    ``.pyc`` from pip already."""
    import sys

    if not sys.flags.dont_write_bytecode:
        return
    import compileall
    import re
    from pathlib import Path

    root = Path(__file__).resolve().parent
    for name in FIRST_PARTY:
        if (root / name).is_dir():
            # not the project scaffold's files (pipeline/templates/): `motorlab new` copies that tree
            compileall.compile_dir(root / name, quiet=1, workers=0, rx=re.compile(r"[/\\]templates[/\\]"))


def pytest_unconfigure(config):
    d = getattr(config, "_motorlab_cache", None)
    if d:
        import shutil

        shutil.rmtree(d, ignore_errors=True)
        os.environ.pop("MOTORLAB_CACHE", None)


#: modules whose every test asserts a speed (also marked ``slow``): marked ``timing`` here, which
#: .ci/run's slow step leaves out (``-m 'slow and not timing'``): wall clock is not a CI check
TIMING_MODULES = {"tests.controllers.test_benchmarks"}


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config, items):
    """Marks the tests of TIMING_MODULES ``timing`` (before ``-m`` deselects). Under pytest-xdist
    (``--dist loadgroup``, pyproject's addopts), the tests of a module that share a module- or
    class-scoped fixture go to one worker, so that fixture is built once, as in a serial run. Other
    tests are spread one by one."""
    for item in items:
        module = getattr(item, "module", None)
        if module is not None and module.__name__ in TIMING_MODULES:
            item.add_marker(pytest.mark.timing)
    if not config.pluginmanager.hasplugin("xdist"):
        return
    for item in items:
        if item.get_closest_marker("xdist_group"):
            continue
        defs = getattr(getattr(item, "_fixtureinfo", None), "name2fixturedefs", {})
        if any(d.scope in ("module", "class") for fds in defs.values() for d in fds):
            item.add_marker(pytest.mark.xdist_group(item.module.__name__ if item.module else item.nodeid))
