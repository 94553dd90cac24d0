"""A fault-injecting TCP proxy for tests: added latency and jitter, stalls, cut and restore.

``tc netem`` is not available on our machines, so faults come from user space. The proxy
accepts on ``listen`` and relays each connection to ``target``; both directions pass through
the same faults. TCP keeps order, so jitter delays each chunk by ``latency + U(0, jitter)``
but never lets one overtake the previous one (a late chunk holds the ones behind it, as a
real congested link does).

API (reusable by any test; all methods are thread-safe)::

    proxy = FaultProxy(("10.213.2.1", 0), ("10.213.1.2", 7446))   # listen, target
    proxy.port                      # the port it listens on
    proxy.set_delay(latency_ms=50, jitter_ms=200)   # from the next chunk on
    proxy.stall(seconds=2.0)        # hold every byte (both ways) for 2 s, links stay open
    proxy.stall()                   # hold until resume(); proxy.resume()
    proxy.cut()                     # close every relayed connection, refuse new ones
    proxy.restore()                 # accept again (clients reconnect by themselves)
    proxy.connections               # connections accepted so far (int)
    proxy.close()                   # stop everything (also a context manager)

Listen on loopback or on an address of a test's own network namespace (tests/netns.py),
never on every interface.
"""

from __future__ import annotations

import contextlib
import random
import socket
import threading
import time
from collections import deque


class FaultProxy:
    """See the module docstring."""

    def __init__(self, listen: tuple[str, int], target: tuple[str, int], seed: int = 0) -> None:
        self.target = target
        self._lock = threading.Condition()
        self._latency = 0.0
        self._jitter = 0.0
        self._stalled_until = 0.0
        self._stalled_forever = False
        self._cut = False
        self._closed = False
        self._random = random.Random(seed)
        self._sockets: set[socket.socket] = set()
        self.connections = 0
        self._server = socket.create_server(listen)
        self._server.settimeout(0.2)
        self.port: int = self._server.getsockname()[1]
        self._threads: list[threading.Thread] = []
        self._spawn(self._accept_loop, "proxy-accept")

    # -- controls -------------------------------------------------------------------------

    def set_delay(self, latency_ms: float = 0.0, jitter_ms: float = 0.0) -> None:
        """Each chunk from now on waits ``latency_ms + uniform(0, jitter_ms)`` (kept in order)."""
        with self._lock:
            self._latency = latency_ms / 1000.0
            self._jitter = jitter_ms / 1000.0

    def stall(self, seconds: float | None = None) -> None:
        """Hold all bytes in both directions for SECONDS (None: until :meth:`resume`); the
        connections stay open, the bytes are delivered afterwards."""
        with self._lock:
            if seconds is None:
                self._stalled_forever = True
            else:
                self._stalled_until = max(self._stalled_until, time.monotonic() + seconds)
            self._lock.notify_all()

    def resume(self) -> None:
        """End a stall now."""
        with self._lock:
            self._stalled_forever = False
            self._stalled_until = 0.0
            self._lock.notify_all()

    def cut(self) -> None:
        """Close every relayed connection (both ends see it end) and refuse new ones until
        :meth:`restore`."""
        with self._lock:
            self._cut = True
            socks = list(self._sockets)
            self._lock.notify_all()
        for s in socks:
            with contextlib.suppress(OSError):
                s.shutdown(socket.SHUT_RDWR)
            with contextlib.suppress(OSError):
                s.close()

    def restore(self) -> None:
        """Accept connections again after :meth:`cut`."""
        with self._lock:
            self._cut = False

    def close(self) -> None:
        """Stop accepting, close every connection, join the threads."""
        with self._lock:
            self._closed = True
            self._lock.notify_all()
        self.cut()
        with contextlib.suppress(OSError):
            self._server.close()
        for t in self._threads:
            t.join(timeout=2.0)

    def __enter__(self) -> FaultProxy:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- relaying -------------------------------------------------------------------------

    def _spawn(self, target: object, name: str, *args: object) -> None:
        t = threading.Thread(target=target, args=args, name=name, daemon=True)
        t.start()
        self._threads.append(t)

    def _accept_loop(self) -> None:
        while not self._closed:
            try:
                client, _ = self._server.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            with self._lock:
                refuse = self._cut or self._closed
            if refuse:
                client.close()
                continue
            try:
                upstream = socket.create_connection(self.target, timeout=5.0)
            except OSError:
                client.close()
                continue
            for s in (client, upstream):
                s.settimeout(None)
                s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            with self._lock:
                self._sockets.update((client, upstream))
                self.connections += 1
            self._direction(client, upstream)
            self._direction(upstream, client)

    def _direction(self, src: socket.socket, dst: socket.socket) -> None:
        """One reader (stamps each chunk with its delivery time) and one writer (waits for
        it, and for any stall) per direction."""
        queue: deque[tuple[float, bytes]] = deque()
        cv = threading.Condition()
        done = threading.Event()

        def read() -> None:
            last = 0.0
            try:
                while data := src.recv(65536):
                    with self._lock:
                        delay = self._latency + self._random.uniform(0.0, self._jitter)
                    last = max(last, time.monotonic() + delay)
                    with cv:
                        queue.append((last, data))
                        cv.notify()
            except OSError:
                pass
            finally:
                done.set()
                with cv:
                    cv.notify()

        def write() -> None:
            try:
                while True:
                    with cv:
                        while not queue and not done.is_set():
                            cv.wait(0.2)
                        if not queue:
                            break
                        at, data = queue.popleft()
                    self._wait_until(at)
                    if self._closed:
                        break
                    dst.sendall(data)
            except OSError:
                pass
            finally:
                with contextlib.suppress(OSError):
                    dst.shutdown(socket.SHUT_WR)
                with self._lock:
                    self._sockets.discard(src)

        self._spawn(read, "proxy-read")
        self._spawn(write, "proxy-write")

    def _wait_until(self, at: float) -> None:
        with self._lock:
            while not self._closed:
                now = time.monotonic()
                hold = max(at, self._stalled_until)
                if self._stalled_forever:
                    self._lock.wait(0.1)
                elif now < hold:
                    self._lock.wait(hold - now)
                else:
                    return


class Lines:
    """Collects a process's stdout lines with their arrival time (``time.monotonic()``) in
    a thread, so a test can wait for and time what a ``hopper echo --json`` prints::

        lines = Lines(proc)
        lines.wait_for(lambda line: '"mode": "hop"' in line, timeout=20)  # -> line or None
        lines.items                 # [(t, line), ...] so far (a copy)
        lines.count_since(t0)       # lines that arrived after monotonic time t0
    """

    def __init__(self, proc: object) -> None:
        self._items: list[tuple[float, str]] = []
        self._cv = threading.Condition()
        self._stream = proc.stdout  # type: ignore[attr-defined]
        self._thread = threading.Thread(target=self._read, daemon=True, name="lines")
        self._thread.start()

    def _read(self) -> None:
        for line in self._stream:
            with self._cv:
                self._items.append((time.monotonic(), line.rstrip("\n")))
                self._cv.notify_all()

    @property
    def items(self) -> list[tuple[float, str]]:
        with self._cv:
            return list(self._items)

    def count_since(self, t0: float) -> int:
        with self._cv:
            return sum(1 for t, _ in self._items if t > t0)

    def wait_for(self, match: object, timeout: float, since: float = 0.0) -> str | None:
        """The first line after monotonic time SINCE for which MATCH(line) is true, waiting
        up to TIMEOUT seconds; None if none came."""
        deadline = time.monotonic() + timeout
        with self._cv:
            while True:
                for t, line in self._items:
                    if t > since and match(line):  # type: ignore[operator]
                        return line
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    return None
                self._cv.wait(remaining)
