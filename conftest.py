import os

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")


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
