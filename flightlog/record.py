"""The flight recorder: every key of one robot to an MCAP log (format: ``flightlog._format``).

It must never cost the robot anything: Zenoh callbacks only append the raw bytes and the
receive time to a bounded queue (a full queue drops and counts); a writer thread of its own
decodes, converts to JSON and writes, closing a compressed chunk at least once a second (a
SIGKILL loses about a second). Trouble (a full queue, a full disk, a file-size limit, a
folder it cannot write) stops nothing live: it shows in :class:`RecordStatus` (the station's
HUD) and as one stderr line per new problem.

``hopper record`` (:func:`run_record`) runs one on its own session; ``hopper station`` and
``hopper demo`` run one on the station's session unless ``--no-record``.
"""

from __future__ import annotations

import argparse
import collections
import contextlib
import dataclasses
import errno
import json
import signal
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

import zenoh

from flightlog._format import (
    INFO_SCHEMA_NAME,
    LogWriter,
    info_key,
    is_complete,
    is_mcap,
    read_log,
    read_metadata,
)
from flightlog._seq_gaps import Gap, SeqGaps
from robot_link import (
    DecodeError,
    MessageError,
    decode,
    message_type_for_key,
    open_session,
    operator_side_config,
)
from robot_link.params_link import list_params

QUEUE_MAX = 20_000
"""Messages waiting for the writer thread (about 40 s of the live demo) before drops."""
WAKE_S = 0.1
"""The writer thread drains the queue this often (s)."""
INFO_RETRY_S = 0.25
"""How often the robot's info is asked for until it answers (s): often, since a recording may
be short and the robot side may come up after the recorder (a get with no peer yet returns at
once, so asking costs nothing)."""
DROP_QUIET_S = 10.0
"""Drops after this long without any are a new problem (a new stderr line), s."""
_INFO = "\0info"
_PARAMS = "\0params"
"""Queue marker of the info reply (no Zenoh key starts with NUL)."""


def default_log_path(robot: str, folder: str | Path = "logs", start: float | None = None) -> Path:
    """``{folder}/{robot}-{YYYYmmdd-HHMMSS}.mcap`` (local time of START, Unix s; now by
    default); ``-2``, ``-3``... appended if that file exists."""
    stamp = time.strftime("%Y%m%d-%H%M%S", time.localtime(start))
    base = Path(folder) / f"{robot}-{stamp}"
    path = base.with_suffix(".mcap")
    n = 2
    while path.exists():
        path = Path(f"{base}-{n}.mcap")
        n += 1
    return path


def ignore_file_size_signal() -> None:
    """Make a file-size limit an EFBIG write error instead of SIGXFSZ killing the process
    (main thread only; the station must outlive its recorder's trouble)."""
    if hasattr(signal, "SIGXFSZ") and threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)


def describe_os_error(exc: OSError) -> str:
    """``disk full (ENOSPC)``, ``file size limit reached (EFBIG)``, else strerror (NAME)."""
    name = errno.errorcode.get(exc.errno or 0, "")
    if exc.errno == errno.ENOSPC:
        text = "disk full"
    elif exc.errno == errno.EFBIG:
        text = "file size limit reached"
    else:
        text = (exc.strerror or str(exc)).lower()
    return f"{text} ({name})" if name else text


@dataclasses.dataclass(frozen=True)
class RecordStatus:
    """A snapshot of a recorder, for the HUD and progress lines.

    ``file``: the log's path; ``bytes_written``: bytes pushed to the file (B);
    ``messages_written``: messages in it (the info included; those of the chunk still open, up
    to a second's worth, are not counted yet); ``dropped``: messages lost to a full queue;
    ``lost``: messages the robot side numbered that never reached the recorder (jumps of their
    ``seq``: ``flightlog._seq_gaps``); ``bad``: payloads that did not decode; ``last_error``:
    the latest problem (None while all is well); ``writing``: still recording (False after a
    write or open error, or once closed); ``info``: the robot's description is in the log;
    ``failed``: the recording ended on an error (open or write); ``problem``: that error in a
    few words, for
    the HUD (``stopped: disk full (ENOSPC)``).
    """

    file: str
    bytes_written: int = 0
    messages_written: int = 0
    dropped: int = 0
    lost: int = 0
    bad: int = 0
    last_error: str | None = None
    writing: bool = True
    info: bool = False
    failed: bool = False
    problem: str | None = None

    @property
    def size(self) -> str:
        """The bytes written for people: ``850 B``, ``34 kB``, ``1.2 MB``, ``2.05 GB``."""
        return format_size(self.bytes_written)

    def text(self) -> str:
        """One line: ``logs/salto-....mcap: 1234 messages, 1.2 MB, 0 dropped`` (the problem
        itself is said once, when it happens)."""
        line = f"{self.file}: {self.messages_written} messages, {self.size}, {self.dropped} dropped"
        if self.lost:
            line += f", {self.lost} never arrived"
        if self.bad:
            line += f", {self.bad} undecodable"
        if self.failed:
            line += " (ended early, see above)"
        return line


def format_size(n_bytes: int) -> str:
    """``850 B``, ``34 kB``, ``1.2 MB``, ``2.05 GB`` (powers of 1000)."""
    if n_bytes < 1000:
        return f"{n_bytes} B"
    if n_bytes < 1_000_000:
        return f"{n_bytes / 1e3:.0f} kB"
    if n_bytes < 1_000_000_000:
        return f"{n_bytes / 1e6:.1f} MB"
    return f"{n_bytes / 1e9:.2f} GB"


def _stderr_reporter(prefix: str) -> Callable[[str], None]:
    def report(text: str) -> None:
        print(f"{prefix}: {text}", file=sys.stderr, flush=True)

    return report


class Recorder:
    """Records ``hopper/{robot}/**`` and the robot's info (once) to PATH on SESSION.

    ``name`` goes into the log's metadata (``recorder``) and starts the stderr lines;
    ``report`` receives each new problem as one line (default: stderr); ``queue_max``: messages
    waiting for the writer before drops; ``chunk_seconds``: how old (s) a chunk's first
    message gets before the chunk is closed and pushed to the file. The constructor never
    raises for file trouble: an unwritable folder is a status and a line, and nothing is
    subscribed. ``close()`` finishes the file (indexes, summary).
    """

    def __init__(
        self,
        session: zenoh.Session,
        path: str | Path,
        *,
        robot: str = "salto",
        name: str = "hopper record",
        report: Callable[[str], None] | None = None,
        queue_max: int = QUEUE_MAX,
        chunk_seconds: float = 1.0,
    ) -> None:
        self.session = session
        self.path = Path(path)
        self.robot = robot
        self.name = name
        self._report = report or _stderr_reporter(name)
        self._queue: collections.deque[tuple[str, bytes, int]] = collections.deque()
        self._queue_max = queue_max
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._status = RecordStatus(file=str(self.path))
        self._dropped = 0
        self.received = 0
        """Zenoh samples that arrived (the dropped ones included)."""
        self._last_drop = -1e9
        self._bad_keys: set[str] = set()
        self._gaps = SeqGaps()
        self._new_gaps: list[Gap] = []  # the first gap of each key, for the writer to say
        self._gap_keys: set[str] = set()
        self._types: dict[str, type | None] = {}
        self._file: IO[bytes] | None = None
        self._writer: LogWriter | None = None
        self._sub: Any = None
        self._info_thread: threading.Thread | None = None
        self._thread: threading.Thread | None = None
        self.start_ns = time.time_ns()
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._file = open(self.path, "wb")  # noqa: SIM115 - closed by the writer thread
            self._writer = LogWriter(
                self._file,
                robot=robot,
                recorder=name,
                start_ns=self.start_ns,
                chunk_seconds=chunk_seconds,
            )
        except OSError as exc:
            where = self.path.parent if not self.path.parent.is_dir() else self.path
            why = describe_os_error(exc)
            self._fail(f"cannot write {where}: {why}; not recording", f"cannot write: {why}")
            self._close_file()
            return
        self._update(bytes_written=self._tell())
        self._thread = threading.Thread(target=self._run, name="flightlog-writer", daemon=True)
        self._thread.start()
        self._sub = session.declare_subscriber(f"hopper/{robot}/**", self._on_sample)
        self._info_thread = threading.Thread(target=self._ask_info, name="flightlog-info")
        self._info_thread.daemon = True
        self._info_thread.start()

    # -- status ---------------------------------------------------------------------------

    def status(self) -> RecordStatus:
        """The current snapshot (cheap; any thread)."""
        with self._lock:
            return dataclasses.replace(self._status, dropped=self._dropped, lost=self._gaps.missing)

    def _update(self, **changes: Any) -> None:
        with self._lock:
            self._status = dataclasses.replace(self._status, **changes)

    def _fail(self, problem: str, short: str) -> None:
        """A problem that ends the recording: status (SHORT for the HUD), one line."""
        self._update(last_error=problem, problem=short, writing=False, failed=True)
        self._report(problem)

    def _warn(self, problem: str) -> None:
        """A problem the recording goes on with: status, one line."""
        self._update(last_error=problem)
        self._report(problem)

    # -- Zenoh side: enqueue only ---------------------------------------------------------

    def _on_sample(self, sample: zenoh.Sample) -> None:
        self.enqueue(str(sample.key_expr), sample.payload.to_bytes(), time.time_ns())

    @property
    def pending(self) -> int:
        """Messages queued, not yet taken by the writer thread."""
        return len(self._queue)

    def enqueue(self, key: str, payload: bytes, receive_ns: int) -> bool:
        """What a Zenoh callback does: queue the encoded PAYLOAD received on KEY at RECEIVE_NS
        (Unix ns) for the writer thread; False (and one more dropped) if the queue is full.
        Public for the benches, which feed the writer without Zenoh."""
        self.received += 1
        gap = self._gaps.observe(key, payload)
        if gap is not None and key not in self._gap_keys:
            self._gap_keys.add(key)
            self._new_gaps.append(gap)
        if len(self._queue) >= self._queue_max:
            self._dropped += 1
            return False
        self._queue.append((key, payload, receive_ns))
        return True

    def _ask_info(self) -> None:
        key = info_key(self.robot)
        while not self._stop.is_set():
            try:
                for reply in self.session.get(key, timeout=1.0):
                    if reply.ok is not None:
                        self._queue.append((_INFO, reply.ok.payload.to_bytes(), time.time_ns()))
                        self._ask_params()
                        return
            except Exception:  # session closing under us
                return
            self._stop.wait(INFO_RETRY_S)

    def _ask_params(self) -> None:
        """The live parameters in force at the start, if the robot has any (a replay or the
        reference controller has none: nothing is written)."""
        listing = list_params(self.session, self.robot, timeout=1.0)
        if listing is not None:
            self._queue.append((_PARAMS, json.dumps(listing).encode(), time.time_ns()))

    # -- writer thread --------------------------------------------------------------------

    def _run(self) -> None:
        try:
            self._record()
        except Exception as exc:  # a bug here must be said, not end the thread silently
            self._fail(f"recorder stopped: {exc!r}; the robot is not affected", "stopped: a bug")
            self._writer = None
            self._close_file()
            self._undeclare()

    def _record(self) -> None:
        reported_drops = 0
        while True:
            stopping = self._stop.wait(WAKE_S)
            if not self._drain():
                break
            while self._new_gaps:
                gap = self._new_gaps.pop(0)
                self._warn(
                    f"{gap.text()}: lost before the recorder (later gaps on that key are "
                    "counted, not said); recording goes on"
                )
            dropped = self._dropped
            if dropped > reported_drops:
                now = time.monotonic()
                if now - self._last_drop > DROP_QUIET_S:
                    self._warn(
                        f"recorder queue full: {dropped} messages dropped so far (the writer "
                        "or the disk is too slow); recording goes on"
                    )
                self._last_drop = now
                reported_drops = dropped
            if stopping:
                break
        self._finish()

    def _drain(self) -> bool:
        """Write what is queued; False once writing failed (the file is given up)."""
        writer = self._writer
        if writer is None:
            self._queue.clear()
            return False
        written = writer.flushed_messages
        try:
            while self._queue:
                key, payload, ns = self._queue.popleft()
                try:
                    self._write_one(writer, key, payload, ns)
                except OSError:
                    raise
                except Exception as exc:  # one odd message must not end the recording
                    self._bad(key, repr(exc))
            if writer.flush_due(time.time_ns()):
                writer.flush()
        except OSError as exc:
            self._write_failed(exc)
            return False
        if writer.flushed_messages != written:
            self._update(
                messages_written=writer.flushed_messages,
                bytes_written=self._tell(),
                info=writer.info_written,
            )
        return True

    def _write_one(self, writer: LogWriter, key: str, payload: bytes, ns: int) -> None:
        if key == _PARAMS:
            writer.write_params(json.loads(payload))
            return
        if key == _INFO:
            try:
                info = json.loads(payload)
            except ValueError:
                info = None
            if not isinstance(info, dict):
                self._bad(info_key(self.robot), "the robot's info is not a JSON object")
                return
            writer.write_info(info, ns)
            return
        if key not in self._types:
            try:
                self._types[key] = message_type_for_key(key)
            except MessageError:
                self._types[key] = None  # not a catalogue topic: take what the bytes say
        try:
            msg = decode(payload, self._types[key])
        except DecodeError as exc:
            self._bad(key, str(exc))
            return
        writer.write_message(key, msg, ns)

    def _bad(self, key: str, why: str) -> None:
        with self._lock:
            self._status = dataclasses.replace(self._status, bad=self._status.bad + 1)
        if key not in self._bad_keys:  # one line per key
            self._bad_keys.add(key)
            self._report(f"undecodable message on {key} not recorded ({why})")

    def _tell(self) -> int:
        try:
            return self._file.tell() if self._file is not None else 0
        except (OSError, ValueError):
            return self._status.bytes_written

    def _write_failed(self, exc: OSError) -> None:
        size = format_size(self._status.bytes_written)
        why = describe_os_error(exc)
        self._fail(
            f"recording {self.path} stopped: {why} after {size}; "
            f"the robot is not affected; what was written reads back "
            f"(hopper record --repair {self.path} makes it a whole file)",
            f"stopped: {why}",
        )
        self._writer = None
        self._close_file()
        self._undeclare()

    def _finish(self) -> None:
        writer = self._writer
        if writer is not None:
            try:
                while self._queue:
                    key, payload, ns = self._queue.popleft()
                    self._write_one(writer, key, payload, ns)
                writer.finish(
                    end_ns=time.time_ns(),
                    dropped=self._dropped,
                    lost=dict(self._gaps.by_key),
                    errors=self._status.last_error or "",
                )
                self._update(
                    messages_written=writer.flushed_messages,
                    bytes_written=self._tell(),
                    info=writer.info_written,
                )
            except OSError as exc:
                self._write_failed(exc)
        self._writer = None
        self._close_file()
        self._update(writing=False)

    def _close_file(self) -> None:
        if self._file is not None:
            with contextlib.suppress(OSError):
                self._file.close()
            self._file = None

    def _undeclare(self) -> None:
        sub, self._sub = self._sub, None
        if sub is not None:
            with contextlib.suppress(Exception):
                sub.undeclare()

    def close(self, timeout_s: float = 10.0) -> RecordStatus:
        """Stop recording and finish the file; the final status."""
        self._undeclare()
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout_s)
        if self._info_thread is not None:
            self._info_thread.join(2.0)
        return self.status()

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# --------------------------------------------------------------------------- hopper record


def repair(src: str | Path, dst: str | Path) -> int:
    """Rewrite the log SRC (possibly cut short) as a complete log DST: every message that
    reads back, same keys, times and metadata. The number of messages written."""
    meta = read_metadata(src).get("hopper", {})
    robot = meta.get("robot", "salto")
    recorder = meta.get("recorder", "unknown")
    start_ns = 0
    with contextlib.suppress(ValueError, OverflowError):
        import datetime as _dt

        text = meta.get("start_time", "").replace("Z", "+00:00")
        start_ns = int(_dt.datetime.fromisoformat(text).timestamp() * 1e9)
    count = 0
    last_ns = start_ns
    dst = Path(dst)
    dst.parent.mkdir(parents=True, exist_ok=True)
    with open(dst, "wb") as f:
        writer = LogWriter(
            f,
            robot=robot,
            recorder=recorder,
            start_ns=start_ns or time.time_ns(),
            metadata={**meta, "repaired_from": str(src)},
        )
        for msg in read_log(src):
            if msg.schema_name == INFO_SCHEMA_NAME:
                writer.write_info(msg.data, msg.log_time_ns)
            else:
                writer.write_json(
                    msg.key, msg.schema_name, msg.data, msg.log_time_ns, msg.publish_time_ns
                )
            count += 1
            last_ns = msg.log_time_ns
            if writer.flush_due(msg.log_time_ns):
                writer.flush()
        writer.finish(end_ns=last_ns or time.time_ns(), errors="repaired: cut short")
    return count


def _run_repair(args: argparse.Namespace) -> int:
    src = Path(args.repair)
    if not src.is_file():
        print(f"hopper record: error: no log at {src}", file=sys.stderr)
        return 2
    if not is_mcap(src):
        print(f"hopper record: error: {src} is not an MCAP flight log", file=sys.stderr)
        return 2
    dst = Path(args.out) if args.out else src.with_name(src.stem + ".repaired.mcap")
    if dst.resolve() == src.resolve():
        print("hopper record: error: --out must differ from the file repaired", file=sys.stderr)
        return 2
    was_complete = is_complete(src)
    try:
        count = repair(src, dst)
    except OSError as exc:
        why = describe_os_error(exc)
        print(f"hopper record: error: cannot write {dst}: {why}", file=sys.stderr)
        return 1
    note = " (it was complete already)" if was_complete else ""
    print(f"Recovered {count} messages from {src}{note} into {dst}", flush=True)
    return 0


PROGRESS_S = 5.0
"""``hopper record`` prints its status this often (s)."""


def run_record(args: argparse.Namespace) -> int:
    """``hopper record``: record until --duration or Ctrl-C, then finish the file (exit 0);
    exit 1 if the file could not be written. ``--repair FILE``: rewrite a log cut short."""
    if args.repair:
        return _run_repair(args)
    if args.duration is not None and args.duration <= 0:
        print("hopper record: error: --duration must be > 0", file=sys.stderr)
        return 2
    ignore_file_size_signal()
    path = Path(args.out) if args.out else default_log_path(args.robot)
    cfg = operator_side_config(
        connect=args.connect, listen=getattr(args, "listen", None), config_file=args.zenoh_config
    )
    with open_session(cfg) as session:
        recorder = Recorder(session, path, robot=args.robot, name="hopper record")
        if not recorder.status().writing:
            recorder.close()
            return 1
        print(f"Recording: {path}", flush=True)
        print(f"hopper record: recording hopper/{args.robot}/** to {path}", file=sys.stderr)
        start = time.monotonic()
        end = start + args.duration if args.duration is not None else None
        next_progress = start + PROGRESS_S
        try:
            while end is None or time.monotonic() < end:
                now = time.monotonic()
                wake = min(next_progress, end) if end is not None else next_progress
                time.sleep(max(0.0, min(0.5, wake - now)))
                if time.monotonic() >= next_progress:
                    next_progress += PROGRESS_S
                    print(f"hopper record: {recorder.status().text()}", file=sys.stderr)
                if not recorder.status().writing:
                    break
        except KeyboardInterrupt:
            pass
        status = recorder.close()
    nothing = ""
    if status.messages_written == 0 and not status.failed:
        nothing = f" (nothing arrived on hopper/{args.robot}/**: is the robot side up?)"
    print(f"hopper record: finished {status.text()}{nothing}", file=sys.stderr, flush=True)
    return 1 if status.failed else 0


__all__ = [
    "RecordStatus",
    "Recorder",
    "default_log_path",
    "describe_os_error",
    "format_size",
    "ignore_file_size_signal",
    "repair",
    "run_record",
]
