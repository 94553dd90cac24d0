"""Shared fixtures: ``demo``, ``lab``, ``procs`` here; the browser, rig and SimNode ones in
tests/fixtures.py, registered for every test below. The xdist groups of the test files."""

from __future__ import annotations

import inspect
from collections.abc import Iterator

import pytest

from tests.helpers import Demo, start_demo, stop_process_tree
from tests.lab import Procs
from tests.netns import Lab, make_lab, netns_unavailable

pytest_plugins = ["tests.fixtures"]

LONG_FIRST = (
    "test_experiments.py",
    "test_experiments_estimation.py",
    "test_soak.py",
    "test_flightlog_record.py",
    "test_bad_starts.py",
)
"""Files of a minute or more, started first, outside the browser group, on either worker:
the two experiment files (CPU: one worker each, the random walks and the chapter 3
estimation runs, a few minutes apiece) and those that wait on real time more than they use
the CPU (the soak's page is mostly idle)."""


BROWSER_NAMES = ("playwright", "launch_chromium", "open_page", "CHROMIUM")
"""A test file that names one of these drives a headless Chromium (tests/fixtures.py's)."""


BROWSER_FIXTURES = {"browser", "rig", "page"}
"""Fixtures that start a headless Chromium (tests/fixtures.py, tests/test_browser.py)."""


def _drives_a_browser(source: str) -> bool:
    return any(name in source for name in BROWSER_NAMES)


def _test_drives_a_browser(item: pytest.Item) -> bool:
    """This test itself starts a Chromium: through a browser fixture, a ``browser`` mark, or
    its own code naming one (lower case too: ``p.chromium.launch``)."""
    if BROWSER_FIXTURES & set(getattr(item, "fixturenames", ())):
        return True
    if item.get_closest_marker("browser"):
        return True
    function = getattr(item, "function", None)
    source = inspect.getsource(function) if function is not None else ""
    return _drives_a_browser(source) or "chromium" in source


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Groups for ``pytest -n 2 --dist loadgroup`` (pytest-xdist): each test file runs on one
    worker, so its module-scoped robots and stations start once; the tests that drive a
    headless Chromium share one group, so at most one software-rendered page runs at a time
    while the other worker runs the rest (two at once starve a 2-core machine). A file's
    tests that drive no browser form a group of their own beside it (their module-scoped
    fixtures then start once more, on the other worker), so that they do not wait in line
    behind the pages."""
    files = {item.path for item in items}
    uses_browser = {path for path in files if _drives_a_browser(path.read_text(encoding="utf-8"))}
    uses_browser |= {item.path for item in items if item.get_closest_marker("browser")}
    uses_browser |= {item.path for item in items if "browser" in item.fixturenames}
    for item in items:
        in_file = item.path in uses_browser and item.path.name not in LONG_FIRST
        if in_file and _test_drives_a_browser(item):
            group = "browser"
        elif in_file:
            group = f"{item.path.name} without a browser"
        else:
            group = item.path.name
        item.add_marker(pytest.mark.xdist_group(group))
    # the longest files start first, so that neither worker ends with one of them alone
    items.sort(key=lambda item: item.path.name not in LONG_FIRST)


@pytest.fixture
def demo() -> Iterator[Demo]:
    d = start_demo()
    try:
        yield d
    finally:
        stop_process_tree(d.proc)


@pytest.fixture
def lab() -> Iterator[Lab]:
    """A robot and an ops network namespace (tests/netns.py); skipped without root."""
    reason = netns_unavailable()
    if reason:
        pytest.skip(reason)
    with make_lab() as lab:
        yield lab


@pytest.fixture
def procs() -> Iterator[Procs]:
    """Processes a test starts (tests/lab.py), stopped however it ends."""
    p = Procs()
    try:
        yield p
    finally:
        p.stop()
