"""Shared fixtures."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from tests.helpers import Demo, start_demo, stop_process_tree


@pytest.fixture
def demo() -> Iterator[Demo]:
    d = start_demo()
    try:
        yield d
    finally:
        stop_process_tree(d.proc)
