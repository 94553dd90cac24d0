"""Latency trace for ``hopper bench station``: off unless ``HOPPER_STATION_TRACE`` names a file.

Writes JSON lines: one per pilot input frame that carries a pad timestamp (``"frame"``: when
the station's handler got it and when the resulting VelocityCommand was put on Zenoh), and
a probe of viser's event loop (``"lag"``: how late a 5 ms timer fired there, ms), which is
where input frames wait when the loop is busy serialising scene and plot messages or the
GIL is held by another thread), and the garbage collector's pauses (``"gc"``, ms, those over
1 ms), which stop every thread.
"""

from __future__ import annotations

import asyncio
import gc
import json
import os
import threading
import time

import viser

ENV = "HOPPER_STATION_TRACE"
PROBE_S = 0.005


class StationTrace:
    """Appends trace lines to ``path`` (thread-safe); probes viser's event loop."""

    def __init__(self, path: str, server: viser.ViserServer) -> None:
        self._file = open(path, "a", buffering=1)  # noqa: SIM115 (closed in close())
        self._lock = threading.Lock()
        self._closed = False
        loop: asyncio.AbstractEventLoop = server._websock_server._background_event_loop
        self._loop = loop
        loop.call_soon_threadsafe(self._schedule)
        self._gc_start = 0.0
        gc.callbacks.append(self._on_gc)

    @classmethod
    def from_env(cls, server: viser.ViserServer) -> StationTrace | None:
        path = os.environ.get(ENV)
        return cls(path, server) if path else None

    def write(self, record: dict) -> None:
        with self._lock:
            if not self._closed:
                self._file.write(json.dumps(record) + "\n")

    def frame(self, record: dict) -> None:
        self.write({"kind": "frame", **record})

    def _schedule(self) -> None:
        if not self._closed:
            self._loop.call_later(PROBE_S, self._probe, time.perf_counter() + PROBE_S)

    def _probe(self, due: float) -> None:
        late = time.perf_counter() - due
        self.write({"kind": "lag", "t": time.time(), "ms": late * 1000.0})
        self._schedule()

    def _on_gc(self, phase: str, info: dict) -> None:
        now = time.perf_counter()
        if phase == "start":
            self._gc_start = now
        elif (now - self._gc_start) > 0.001:
            ms = (now - self._gc_start) * 1000.0
            self.write({"kind": "gc", "t": time.time(), "ms": ms, "gen": info["generation"]})

    def close(self) -> None:
        if self._on_gc in gc.callbacks:
            gc.callbacks.remove(self._on_gc)
        with self._lock:
            self._closed = True
            self._file.close()
