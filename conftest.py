import os

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config, items):
    """Under pytest-xdist (``--dist loadgroup``, pyproject's addopts), the tests of a module that
    share a module- or class-scoped fixture go to one worker, so that fixture is built once, as in a
    serial run. Other tests are spread one by one."""
    if not config.pluginmanager.hasplugin("xdist"):
        return
    for item in items:
        if item.get_closest_marker("xdist_group"):
            continue
        defs = getattr(getattr(item, "_fixtureinfo", None), "name2fixturedefs", {})
        if any(d.scope in ("module", "class") for fds in defs.values() for d in fds):
            item.add_marker(pytest.mark.xdist_group(item.module.__name__ if item.module else item.nodeid))
