"""Shared fixtures."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from tests.helpers import Demo, start_demo, stop_process_tree
from tests.lab import Procs
from tests.netns import Lab, make_lab, netns_unavailable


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
