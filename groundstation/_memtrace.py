"""Memory trace for ``hopper bench soak --memtrace``: off unless ``HOPPER_STATION_MEMTRACE``
names a file.

Every ``HOPPER_STATION_MEMTRACE_S`` seconds (default 60) writes one JSON line: the Python
heap traced by ``tracemalloc`` (bytes), the number of persistent messages viser keeps to
replay to each new page, and the allocation sites that grew most since the first snapshot
(taken one period after start, so start-up allocations do not count), as
``{"site": "file:line", "kib": growth, "blocks": growth}``. ``HOPPER_STATION_MEMTRACE_FRAMES``
frames are kept per allocation (default 1; at 8 the station ran so slowly that the soak's
page did not get the lease within 60 s).
"""

from __future__ import annotations

import json
import os
import threading
import time
import tracemalloc

import viser

ENV = "HOPPER_STATION_MEMTRACE"
PERIOD_ENV = "HOPPER_STATION_MEMTRACE_S"
FRAMES_ENV = "HOPPER_STATION_MEMTRACE_FRAMES"
TOP_SITES = 12


def _site(stat: tracemalloc.StatisticDiff) -> str:
    # the innermost frame of ours (not of the standard library or a dependency) names it
    frames = list(stat.traceback)
    for f in reversed(frames):
        if "site-packages" not in f.filename and "/lib/python" not in f.filename:
            return f"{f.filename}:{f.lineno}"
    f = frames[-1]
    return f"{f.filename}:{f.lineno}"


class StationMemTrace:
    """Appends a memory line to ``path`` every ``period_s``; stops with ``close()``."""

    def __init__(
        self, path: str, server: viser.ViserServer, *, period_s: float, frames: int = 1
    ) -> None:
        self._path = path
        self._server = server
        self._period_s = period_s
        self._stop = threading.Event()
        tracemalloc.start(frames)
        self._t0 = time.monotonic()
        self._first: tracemalloc.Snapshot | None = None
        self._thread = threading.Thread(target=self._run, name="memtrace", daemon=True)
        self._thread.start()

    @classmethod
    def from_env(cls, server: viser.ViserServer) -> StationMemTrace | None:
        path = os.environ.get(ENV)
        if not path:
            return None
        return cls(
            path,
            server,
            period_s=float(os.environ.get(PERIOD_ENV, "60")),
            frames=int(os.environ.get(FRAMES_ENV, "1")),
        )

    def _persistent_messages(self) -> int:
        buffer = self._server._websock_server._broadcast_buffer
        return len(getattr(buffer, "message_from_id", ()))

    def _run(self) -> None:
        while not self._stop.wait(self._period_s):
            snap = tracemalloc.take_snapshot().filter_traces(
                [tracemalloc.Filter(False, tracemalloc.__file__)]
            )
            if self._first is None:
                self._first = snap
                continue
            stats = snap.compare_to(self._first, "traceback")[:TOP_SITES]
            record = {
                "t_s": round(time.monotonic() - self._t0, 1),
                "traced_kib": round(tracemalloc.get_traced_memory()[0] / 1024.0, 1),
                "viser_persistent_messages": self._persistent_messages(),
                "grew": [
                    {
                        "site": _site(s),
                        "kib": round(s.size_diff / 1024.0, 1),
                        "blocks": s.count_diff,
                    }
                    for s in stats
                ],
            }
            with open(self._path, "a") as f:
                f.write(json.dumps(record) + "\n")

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        tracemalloc.stop()
