"""Parallel runs (pytest-xdist, ``-n auto --dist loadgroup``, the README's test command).

Every test is put in the group of its module, so that one worker runs a whole module and
builds its module-scoped fixtures (built models, solved events) once.  A module that sets
``XDIST_SPLIT = True`` (its tests share nothing heavy) is left ungrouped, and its tests are
spread over the workers one by one.  Tests marked ``slow`` are run first.  Without xdist the
marks do nothing.

Tests marked ``long`` (minutes each) are skipped unless asked for: ``pytest -m long`` or
``MINTIME_LONG=1``.

Under xdist the workers already take every core: a fit's own worker processes
(:mod:`ocp.parallel`) are then one per test (``MINTIME_JOBS=1``, unless set), and the tests of
the parallel solves ask for two themselves.
"""

import os

import pytest

if os.environ.get("PYTEST_XDIST_WORKER"):
    os.environ.setdefault("MINTIME_JOBS", "1")


def pytest_collection_modifyitems(config, items):
    for item in items:
        module = item.module
        if module is not None and not getattr(module, "XDIST_SPLIT", False):
            item.add_marker(pytest.mark.xdist_group(module.__name__))
    # The slow tests (and with them their modules' groups) first: a worker that picks up a
    # two-minute test last would keep the run going alone at the end.
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)


@pytest.fixture(autouse=True)
def _long_only_when_asked(request):
    """Skip a ``long`` test unless ``-m`` names ``long`` or ``MINTIME_LONG=1``."""
    if request.node.get_closest_marker("long") and os.environ.get("MINTIME_LONG") != "1" \
            and "long" not in (request.config.option.markexpr or ""):
        pytest.skip("a long run: select it with -m long or MINTIME_LONG=1")
