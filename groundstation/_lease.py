"""The pilot lease: one browser commands the robot at a time, the others watch.

The first browser to connect while nobody holds the lease gets it; another browser takes it
over only by an explicit action (``take``), and the previous pilot is told. The lease frees
when its holder disconnects; it then waits for an explicit take (a watcher does not suddenly
become the pilot without asking).
"""

from __future__ import annotations

import threading
from collections.abc import Callable

UNCHANGED = object()
"""What ``PilotLease._set`` returns when the holder did not change (client ids include 0)."""

LeaseListener = Callable[[int | None, int | None], None]
"""Called with (previous holder, new holder) after every change, outside the lock."""


class PilotLease:
    """Thread-safe holder of the pilot lease, by viser client id."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._holder: int | None = None
        self._listeners: list[LeaseListener] = []

    @property
    def holder(self) -> int | None:
        return self._holder

    def is_pilot(self, client_id: int) -> bool:
        return self._holder == client_id

    def on_change(self, listener: LeaseListener) -> None:
        self._listeners.append(listener)

    def _set(self, new: int | None, only_if: Callable[[int | None], bool]) -> object:
        """Set the holder if ``only_if(old)``; the previous holder, or UNCHANGED."""
        with self._lock:
            old = self._holder
            if old == new or not only_if(old):
                return UNCHANGED
            self._holder = new
        for listener in self._listeners:
            listener(old, new)
        return old

    def acquire_if_free(self, client_id: int) -> bool:
        """Grant the lease to ``client_id`` if nobody holds it; True if it now holds it."""
        self._set(client_id, lambda old: old is None)
        return self._holder == client_id

    def take(self, client_id: int) -> int | None:
        """Take the lease over (explicit operator action); return the previous holder."""
        old = self._set(client_id, lambda _: True)
        return None if old is UNCHANGED else old  # type: ignore[return-value]

    def release(self, client_id: int) -> bool:
        """Free the lease if ``client_id`` holds it (disconnect, or "give up control")."""
        return self._set(None, lambda old: old == client_id) is not UNCHANGED
