"""The station's shim for viser 1.1's message-buffer thread race (groundstation/_viser_race.py):
a set() from a foreign thread leaves the loop's waiters alone, and messages pushed from
threads still all reach a consumer on the loop, promptly."""

from __future__ import annotations

import asyncio
import sys
import threading
import time
from collections.abc import Iterator

import pytest
import viser
from viser._messages import RunJavascriptMessage
from viser.infra._async_message_buffer import AsyncMessageBuffer

from groundstation._viser_race import LoopSideEvent, install_event_shim
from tests.helpers import free_port


@pytest.fixture
def loop() -> Iterator[asyncio.AbstractEventLoop]:
    """An event loop running in its own thread, as viser's does."""
    lp = asyncio.new_event_loop()
    thread = threading.Thread(target=lp.run_forever, daemon=True)
    thread.start()
    try:
        yield lp
    finally:
        lp.call_soon_threadsafe(lp.stop)
        thread.join(5)
        lp.close()


def test_a_set_from_another_thread_leaves_the_waiters_to_the_loop(loop):
    event = LoopSideEvent(loop)
    waiter = asyncio.run_coroutine_threadsafe(event.wait(), loop)
    time.sleep(0.1)
    event.set()  # this thread: no loop runs here
    time.sleep(0.2)
    assert not waiter.done() and not event.is_set()
    loop.call_soon_threadsafe(event.set)  # what viser's push() does next
    assert waiter.result(timeout=2) is True
    assert event.is_set()


def test_pushes_from_two_threads_all_reach_the_loop_and_raise_nothing(loop):
    install_event_shim()
    buffer = AsyncMessageBuffer(loop, persistent_messages=False)
    assert isinstance(buffer.message_event, LoopSideEvent)
    per_thread = 4000
    received: list[str] = []

    async def consume() -> None:
        async for window in buffer.window_generator(client_id=0):
            received.extend(m.source for m in window)
            if received and received[-1] == "last":
                return

    consumer = asyncio.run_coroutine_threadsafe(consume(), loop)
    errors: list[BaseException] = []

    def produce(name: str) -> None:
        try:
            for i in range(per_thread):
                buffer.push(RunJavascriptMessage(source=f"{name}{i}"))
                if i % 50 == 0:
                    time.sleep(0.0005)  # let the loop wait again: a waiter comes and goes
        except BaseException as e:  # noqa: BLE001 - what a station thread would print
            errors.append(e)

    old = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)  # thread switches everywhere, as on a loaded machine
    try:
        threads = [threading.Thread(target=produce, args=(n,)) for n in "ab"]
        for t in threads:
            t.start()
        for t in threads:
            t.join(60)
    finally:
        sys.setswitchinterval(old)
    assert not errors, errors
    deadline = time.monotonic() + 5
    while len(received) < 2 * per_thread and time.monotonic() < deadline:
        time.sleep(0.01)
    assert sorted(received) == sorted(f"{n}{i}" for n in "ab" for i in range(per_thread))
    # The consumer has caught up and waits on the event: one more push from this thread
    # must wake it (only the loop-side set() can).
    time.sleep(0.2)
    pushed_at = time.monotonic()
    buffer.push(RunJavascriptMessage(source="last"))
    consumer.result(timeout=5)
    assert time.monotonic() - pushed_at < 1.0


def test_the_stations_viser_server_gets_the_shim():
    install_event_shim()
    install_event_shim()  # idempotent: a second station in the process wraps nothing twice
    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    try:
        assert isinstance(server._websock_server._broadcast_buffer.message_event, LoopSideEvent)
    finally:
        server.stop()
