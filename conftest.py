import os

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")


def pytest_configure(config):
    """The checkout's modules byte-compiled (tests.helpers.compile_checkout), and the per-user
    memo (pipeline/core/memo.py) of a test run its own: a directory made for
    the run, shared by its xdist workers (they inherit the environment) and removed after it, so
    that what other checkouts and earlier runs memoised cannot reach a test (CI's home directory
    is not a fresh one). ``MOTORLAB_CACHE`` set by the caller is kept."""
    if hasattr(config, "workerinput"):
        return
    from tests.helpers import compile_checkout

    compile_checkout()
    if "MOTORLAB_CACHE" in os.environ:
        return
    import tempfile

    config._motorlab_cache = tempfile.mkdtemp(prefix="motorlab-test-cache-")
    os.environ["MOTORLAB_CACHE"] = config._motorlab_cache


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
