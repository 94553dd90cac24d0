"""A shim for a thread race in viser 1.1's message buffer.

The station calls viser's API from its own threads (the update loop, Zenoh callbacks), as
viser allows. Each call ends in ``AsyncMessageBuffer.push``, which calls
``asyncio.Event.set()`` on the buffer's ``message_event`` right there, in the caller's
thread, and then once more on viser's event loop (``loop.call_soon_threadsafe``). The first
call walks the event's list of waiting futures while the loop's thread may be adding or
removing one: a 30-minute soak once printed ``RuntimeError: deque mutated during iteration``
from the station's update loop, and a stress of a bare ``asyncio.Event`` (two threads
setting it, three loop tasks waiting with a timeout, ``sys.setswitchinterval(1e-6)``) raises
it twice in 15 s. It also completes the loop's futures from a foreign thread, which asyncio
does not allow.

The shim gives every buffer a ``message_event`` whose ``set()`` does nothing outside its
loop's thread. Nothing is lost: every push, ``atomic_end`` and ``set_done`` also schedules
``set()`` on the loop, which wakes the waiters there, and viser reads the event nowhere
else (its window generator awaits it on the loop).
"""

from __future__ import annotations

import asyncio

from viser.infra._async_message_buffer import AsyncMessageBuffer

__all__ = ["LoopSideEvent", "install_event_shim"]


class LoopSideEvent(asyncio.Event):
    """An ``asyncio.Event`` that only its own loop's thread can set; a ``set()`` from any
    other thread is ignored (it must also schedule one on the loop, as viser does)."""

    def __init__(self, loop: asyncio.AbstractEventLoop) -> None:
        super().__init__()
        self._owner = loop

    def set(self) -> None:
        try:
            running = asyncio.get_running_loop()
        except RuntimeError:  # no loop runs in this thread
            return
        if running is self._owner:
            super().set()


def install_event_shim() -> None:
    """Give every ``AsyncMessageBuffer`` made from now on a :class:`LoopSideEvent`
    (idempotent)."""
    if getattr(AsyncMessageBuffer.__init__, "_hopper_shim", False):
        return
    original = AsyncMessageBuffer.__init__

    def __init__(self: AsyncMessageBuffer, *args, **kwargs) -> None:
        original(self, *args, **kwargs)
        self.message_event = LoopSideEvent(self.event_loop)

    __init__._hopper_shim = True  # type: ignore[attr-defined]
    AsyncMessageBuffer.__init__ = __init__  # type: ignore[method-assign]
