"""Files the browser gets from the ground station (scripts run in every page), as package data.

Data only: the station (``groundstation``) serves them, the benches and tests read them.
"""

from __future__ import annotations

from importlib import resources


def read_asset(name: str) -> str:
    """The text of ``web_assets/NAME``, e.g. ``read_asset("gamepad.js")``."""
    return resources.files(__name__).joinpath(name).read_text("utf-8")


__all__ = ["read_asset"]
