"""Browser -> station messages over viser's own websocket (gamepad frames, keys).

Route 1 of ``../shared/notes/library_facts.md`` (measured ~1 ms p50): a custom viser message
type, sent from ``web_assets/gamepad.js`` with ``window.__viserMutable.sendMessage``, and a
handler registered on viser's websocket server, which knows the sending client. Both are
viser 1.1 internals (pinned in pyproject); the browser tests fail if they break.

Pitfalls handled here:

- viser resolves an incoming message type by name from a cached list of Message subclasses;
  a name unknown there raises in the connection's receive loop and drops that browser. The
  class is defined at import (before any server exists) and the cache is cleared after.
- The handler runs on viser's event loop: it must be quick and must never raise. Bad frames
  are counted and reported, one line per client, never propagated.
"""

from __future__ import annotations

import dataclasses
import sys
import threading
from collections.abc import Callable

import viser
from viser import _messages


@dataclasses.dataclass
class HopperInputMessage(_messages.Message, include_in_scene_serialization=False):
    """One input frame from gamepad.js: JSON text (validated by ``_gamepad.parse_frame``)."""

    data: str = ""

    @classmethod
    def _from_serializable_dict(cls, mapping: dict) -> dict:
        # viser's default looks every key up in the type hints: an unknown key would raise in
        # its receive loop and drop the browser. Keep "data" only, whatever else came.
        return {"data": mapping.get("data", "")}


# A server created earlier in this process may have cached the subclass list without us.
_messages.Message._subclass_from_type_string.cache_clear()

InputHandler = Callable[[int, object], None]
"""Called with (client id, frame JSON text as sent: any type) on viser's event loop; must
be quick and validate what it gets."""


class InputBridge:
    """Delivers each browser's input frames to ``handler``; counts and reports bad ones."""

    def __init__(self, server: viser.ViserServer, handler: InputHandler) -> None:
        self._handler = handler
        self.bad_frames = 0
        self.last_error: str | None = None
        self._reported: set[int] = set()
        self._lock = threading.Lock()
        server._websock_server.register_handler(HopperInputMessage, self._on_message)

    def _on_message(self, client_id: int, message: HopperInputMessage) -> None:
        try:
            self._handler(client_id, message.data)  # the handler validates (not str, too)
        except Exception as exc:  # never let a browser's bytes reach viser's receive loop
            self.report(client_id, exc)

    def report(self, client_id: int, exc: Exception) -> None:
        """Count a bad frame; print the first error of each client to stderr."""
        with self._lock:
            self.bad_frames += 1
            self.last_error = f"{type(exc).__name__}: {exc}"
            first = client_id not in self._reported
            self._reported.add(client_id)
        if first:
            print(
                f"ground station: dropped a bad input frame from browser {client_id}"
                f" ({self.last_error}); further ones are counted in the HUD",
                file=sys.stderr,
                flush=True,
            )
