"""Files the browser gets (``groundstation/web_assets``), shipped as package data."""

from __future__ import annotations

from importlib import resources

import viser
from viser import _messages


def read_asset(name: str) -> str:
    """The text of ``web_assets/NAME``."""
    return resources.files("groundstation").joinpath("web_assets", name).read_text("utf-8")


def run_page_script(server: viser.ViserServer, name: str) -> None:
    """Run ``web_assets/NAME`` in every page, present and future.

    Uses viser's RunJavascriptMessage (an internal of viser 1.1, pinned in pyproject; a
    real-browser test fails if it breaks). Server-level messages are replayed to each new
    client, so the script guards itself against running twice.
    """
    message = _messages.RunJavascriptMessage(source=read_asset(name))
    server.gui._websock_interface.queue_message(message)
