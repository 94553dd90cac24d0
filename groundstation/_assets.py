"""Running the browser's files (the top-level ``web_assets`` package) in every page."""

from __future__ import annotations

import viser
from viser import _messages

from web_assets import read_asset


def run_page_script(server: viser.ViserServer, name: str) -> None:
    """Run ``web_assets/NAME`` in every page, present and future.

    Uses viser's RunJavascriptMessage (an internal of viser 1.1, pinned in pyproject; a
    real-browser test fails if it breaks). Server-level messages are replayed to each new
    client, so the script guards itself against running twice.
    """
    message = _messages.RunJavascriptMessage(source=read_asset(name))
    server.gui._websock_interface.queue_message(message)


def run_page_script_first(client: viser.ClientHandle, name: str) -> None:
    """Run ``web_assets/NAME`` in one browser before anything of its panel arrives.

    viser sends a new page the server's backlog and the page's own messages from two
    producers in parallel, so a server-level script can run after the panel is drawn (seen:
    "Link: ALIVE" shown while Esc did nothing yet). A page's own messages arrive in order:
    queued here, before the panel is built, the script runs before the panel's first control.
    """
    run_script(client, read_asset(name))


def run_script(target: viser.ViserServer | viser.ClientHandle, source: str) -> None:
    """Run JavaScript ``source`` in every page of a server (present and future: replayed to
    each new client, in order) or in one browser (a ClientHandle), by the same message."""
    target.gui._websock_interface.queue_message(_messages.RunJavascriptMessage(source=source))
