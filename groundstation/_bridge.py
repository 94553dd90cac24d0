"""Browser -> station messages over viser's own websocket (gamepad frames, keys).

Route 1 of docs/architecture.md, "Libraries" (measured ~1 ms p50): a custom viser message
type, sent from ``web_assets/gamepad.js`` with ``window.__viserMutable.sendMessage``, and a
handler registered on viser's websocket server, which knows the sending client. Both are
viser 1.1 internals (pinned in pyproject); the browser tests fail if they break.

Pitfalls handled here:

- viser resolves an incoming message type by name from a cached list of Message subclasses;
  a name unknown there raises in the connection's receive loop and drops that browser. The
  class is defined at import (before any server exists) and the cache is cleared after.
- The handler runs on viser's event loop: it must be quick and must never raise. Bad frames
  are counted and reported, one line per client, never propagated.
- A malformed message of one of viser's own types (garbage msgpack, a text frame, missing or
  extra fields, a string for a float) raises in viser's receive loop and closes that browser's
  websocket. :class:`MessageGuard` drops it first (see there).
"""

from __future__ import annotations

import dataclasses
import sys
import threading
from collections.abc import Callable

import msgspec
import viser
from viser import _messages
from viser.infra import WebsockClientConnection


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


class _BadInputLog:
    """Counts a browser's bad input and prints the first of each browser to stderr."""

    def __init__(self, what: str, after: str) -> None:
        self._what, self._after = what, after
        self.count = 0
        self.last_error: str | None = None
        self.by_client: dict[int, int] = {}
        self._lock = threading.Lock()

    def report(self, client_id: int, error: str) -> None:
        with self._lock:
            self.count += 1
            self.last_error = error[:300]
            first = client_id not in self.by_client
            self.by_client[client_id] = self.by_client.get(client_id, 0) + 1
        if first:
            print(
                f"ground station: dropped a bad {self._what} from browser {client_id}"
                f" ({self.last_error}); {self._after}",
                file=sys.stderr,
                flush=True,
            )


class InputBridge:
    """Delivers each browser's input frames to ``handler``; counts and reports bad ones."""

    def __init__(self, server: viser.ViserServer, handler: InputHandler) -> None:
        self._handler = handler
        self._log = _BadInputLog("input frame", "further ones are counted in the HUD")
        server._websock_server.register_handler(HopperInputMessage, self._on_message)

    @property
    def bad_frames(self) -> int:
        return self._log.count

    @property
    def last_error(self) -> str | None:
        return self._log.last_error

    def _on_message(self, client_id: int, message: HopperInputMessage) -> None:
        try:
            self._handler(client_id, message.data)  # the handler validates (not str, too)
        except Exception as exc:  # never let a browser's bytes reach viser's receive loop
            self.report(client_id, exc)

    def report(self, client_id: int, exc: Exception) -> None:
        """Count a bad frame; print the first error of each client to stderr."""
        self._log.report(client_id, f"{type(exc).__name__}: {exc}")


class MessageGuard:
    """Drops a browser's undecodable websocket messages before viser's receive loop sees them.

    viser 1.1 (``viser/infra/_infra.py``): each connection's ``_message_consumer`` loops on
    ``raw = await connection.recv()``, ``assert isinstance(raw, bytes)``,
    ``message_class.deserialize(raw)``; anything raised there ends the connection's handler
    and viser closes the websocket (1011), so one bad message cuts the browser off telemetry.

    The guard is per server instance, nothing module-global: a connect callback on the
    server's websocket server (``server._websock_server``, run on viser's event loop after
    the connection is stored in ``_live_connections`` and before its consumer starts)
    replaces that one connection's ``recv`` with a loop that decodes each message the same
    way viser will and returns only those that decode; a bad one is counted and reported
    (first one per browser on stderr) and the next is awaited. The cost is a second decode
    (measured 1.6 us for an input frame, 10 us for a camera message). ``msgspec`` is viser's
    own msgpack library. These are viser internals (viser is pinned in
    pyproject): ``tests/test_station_malformed.py`` fails if the hook stops working, and a
    missing attribute raises here, at station start, not silently later.

    Messages that decode but carry bad values (NaN, a wrong-typed GUI value) are not viser
    receive-loop errors: they reach viser's handlers, which run as separate tasks.
    """

    def __init__(self, server: viser.ViserServer) -> None:
        ws = server._websock_server
        self._live = ws._live_connections  # client id -> websockets ServerConnection
        self._decode = ws._message_class.deserialize
        self._log = _BadInputLog("message", "further ones are counted in its HUD")
        ws.on_client_connect(self._guard)

    @property
    def bad_messages(self) -> int:
        return self._log.count

    def dropped(self, client_id: int) -> int:
        """Messages dropped from this browser so far (its HUD shows them)."""
        return self._log.by_client.get(client_id, 0)

    @property
    def last_error(self) -> str | None:
        return self._log.last_error

    def _guard(self, client: WebsockClientConnection) -> None:
        client_id = client.client_id
        conn = self._live[client_id]
        recv = conn.recv

        async def checked_recv(*args, **kwargs):
            while True:
                raw = await recv(*args, **kwargs)
                try:
                    if not isinstance(raw, bytes):
                        raise TypeError("viser expects binary msgpack")
                    self._decode(raw)
                except Exception as exc:  # any decode error: drop it, keep the connection
                    self.report(client_id, exc, _type_name(raw))
                    continue
                return raw

        conn.recv = checked_recv

    def report(self, client_id: int, exc: Exception, kind: str = "") -> None:
        """Count a dropped message; print the first error of each client to stderr."""
        self._log.report(client_id, f"{kind}: {type(exc).__name__}: {exc}")


def _type_name(raw: object) -> str:
    """The message type a dropped message claims, for the report (never raises)."""
    if not isinstance(raw, bytes):
        return "text frame"
    try:
        mapping = msgspec.msgpack.decode(raw)
    except Exception:
        return "not msgpack"
    kind = mapping.get("type") if isinstance(mapping, dict) else None
    return kind[:80] if isinstance(kind, str) else "no message type"
