"""The flight log format (shared by record, replay and report): MCAP, one channel per key.

* **Channels**: one per Zenoh key; the topic is the full key (``hopper/salto/state``).
* **Schemas**: encoding ``jsonschema``; name = the message class name (``RobotState``); data =
  ``json.dumps(robot_link.json_schema(cls))``. The robot's description (the JSON queryable
  ``hopper/{robot}/info``) is recorded once, when it first answers, on channel
  ``hopper/{robot}/info`` with schema ``RobotInfo`` (a loose ``{"type": "object"}``).
* **Messages**: encoding ``json``; data = ``json.dumps(robot_link.to_json_dict(msg))``
  (compact separators). The MCAP ``sequence`` is the message's own ``seq``.
* **log_time** (ns): Unix time the recorder received the message (``time.time_ns()``); never
  decreasing in file order (a message received a few microseconds "earlier" on another Zenoh
  thread is stamped with the previous one's time), so file order is log-time order.
* **publish_time** (ns): the message's own time. Commands (``t_sent``, the sender's Unix time,
  s) -> Unix ns; robot messages (``t``: the robot clock, s since the robot-side process
  started; Unix s for LinkStats) -> ns of that clock. The info message: its log time.
* **Metadata** record ``hopper``: ``robot``, ``start_time`` (ISO 8601 UTC), ``recorder``
  (e.g. ``hopper record``), ``protocol_version`` (robot_link's), ``format_version``. A
  complete file also has ``hopper.end``: ``end_time``, ``messages``, ``dropped``, ``errors``.
* **Chunks**: zstd-compressed, closed at least once a second, so a killed recorder loses at
  most about a second; :func:`read_log` reads a file without summary (killed writer) up to its
  first damaged record.
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime as _dt
import json
import math
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO, Any

from mcap.data_stream import RecordBuilder
from mcap.reader import make_reader
from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from robot_link import (
    CATALOGUE,
    PROTOCOL_VERSION,
    from_json_dict,
    json_schema,
    message_type_for_key,
    to_json_dict,
)

FORMAT_VERSION = "1"
"""Bumped when the layout above changes in a way a reader must know about."""
METADATA_NAME = "hopper"
END_METADATA_NAME = "hopper.end"
PARAMS_METADATA_NAME = "hopper.params"
"""Metadata record of the robot's live parameters when the recording began (its
``params/list``): ``{name: repr(value)}`` and ``version``; changes are ParamChanged messages."""
LIST_METADATA_NAME = "hopper.params.list"
"""Metadata record of the robot's whole ``params/list`` object when the recording began (units,
ranges, meanings), as JSON text under ``"json"``; logs from before it have only the values."""
INFO_SCHEMA_NAME = "RobotInfo"
INFO_SCHEMA: dict[str, Any] = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": INFO_SCHEMA_NAME,
    "description": "The robot's description (hopper/{robot}/info): planar, limits, terrain.",
    "type": "object",
}
SCHEMA_ENCODING = "jsonschema"
MESSAGE_ENCODING = "json"
CHUNK_SECONDS = 1.0
"""A chunk is closed once its first message is this old (s): what a SIGKILL can lose."""
CHUNK_MAX_BYTES = 4 * 1024 * 1024
"""...or once it holds this many uncompressed bytes, whichever comes first."""


def info_key(robot: str) -> str:
    """The info channel of ROBOT: ``hopper/{robot}/info``."""
    return f"hopper/{robot}/info"


def is_info_key(key: str) -> bool:
    return key.startswith("hopper/") and key.endswith("/info") and key.count("/") == 2


def iso_utc(unix_ns: int) -> str:
    """``2025-01-31T12:00:00.123Z`` for a Unix time in ns."""
    t = _dt.datetime.fromtimestamp(unix_ns / 1e9, tz=_dt.UTC)
    return t.isoformat(timespec="milliseconds").replace("+00:00", "Z")


def publish_time_ns(msg: Any) -> int:
    """The message's own time in ns: ``t_sent`` (commands, Unix s) or ``t`` (robot clock, s);
    0 if it has neither or it is not finite."""
    t = getattr(msg, "t_sent", None)
    if t is None:
        t = getattr(msg, "t", None)
    if t is None or not math.isfinite(t) or t < 0:
        return 0
    return int(round(t * 1e9))


_ENCODER = json.JSONEncoder(separators=(",", ":"), allow_nan=False)


def dumps(data: Any) -> bytes:
    """The log's JSON text (compact, UTF-8): ``json.dumps`` with one encoder made once."""
    return _ENCODER.encode(data).encode()


@dataclasses.dataclass(frozen=True, slots=True)
class LogMessage:
    """One message read back from a log.

    ``key``: the Zenoh key (channel topic); ``log_time_ns``: Unix ns it was received;
    ``publish_time_ns``: its own time in ns (see the module doc); ``data``: its JSON form;
    ``schema_name``: the message class name (``RobotState``; ``RobotInfo`` for the info).
    """

    key: str
    log_time_ns: int
    publish_time_ns: int
    data: dict[str, Any]
    schema_name: str = ""

    @property
    def is_info(self) -> bool:
        return self.schema_name == INFO_SCHEMA_NAME or is_info_key(self.key)

    @property
    def topic(self) -> str:
        """The key after ``hopper/{robot}/``: ``state``, ``cmd/velocity``..."""
        parts = self.key.split("/", 2)
        return parts[2] if len(parts) == 3 else self.key

    def message(self) -> Any:
        """The robot_link message (``from_json_dict`` of the key's type); raises
        ``robot_link.MessageError`` for the info or a key no message travels on."""
        return from_json_dict(message_type_for_key(self.key), self.data)


class PackedChunkIndexes:
    """The chunk indexes an open log keeps for its summary, as their encoded records (~150
    bytes a chunk) in an unnamed temporary file, read back once when the summary is written.
    A log closes a chunk every second (``CHUNK_SECONDS``): mcap's ChunkIndex objects (~520
    bytes a chunk with their dicts, measured by ``hopper bench soak --memtrace``) made a
    station recording all day hold 1.7 MB more per hour, and the records in memory still
    ~0.5 MB an hour; on disk the station's memory no longer grows with the log's length.

    Replaces the list of mcap 1.6's Writer (a private attribute, ``_Writer__chunk_indices``:
    mcap is pinned; the recorder's tests read every log back through its chunk indexes).
    The Writer appends to it and, when it finishes, calls ``write(builder)`` on each item.
    The file is closed (and so removed) by :meth:`close`, or when this is collected.
    """

    def __init__(self) -> None:
        # closed by close() (LogWriter.finish) or when collected
        self._spill: IO[bytes] = tempfile.TemporaryFile(prefix="hopper-chunk-indexes-")  # noqa: SIM115
        self._count = 0
        self._nbytes = 0

    def append(self, index: Any) -> None:
        builder = RecordBuilder()
        index.write(builder)
        record = builder.end()
        self._spill.write(record)
        self._count += 1
        self._nbytes += len(record)

    def __len__(self) -> int:
        return self._count

    def __iter__(self) -> Iterator[PackedChunkIndexes]:
        if self._count:
            yield self  # all the records at once: write() below

    def write(self, builder: RecordBuilder) -> None:
        self._spill.seek(0)
        builder.write(self._spill.read(self._nbytes))
        self._spill.seek(0, 2)

    def close(self) -> None:
        self._spill.close()

    @property
    def nbytes(self) -> int:
        """Bytes of records kept (in the temporary file, not in memory)."""
        return self._nbytes


class LogWriter:
    """Writes the format above to a binary stream (a file opened ``"wb"``).

    ``metadata`` entries replace those of the ``hopper`` record (``hopper record --repair``
    keeps the original's). The caller decides when chunks close: :meth:`flush_due` says
    whether the open chunk's first message is older than ``chunk_seconds`` (by log time);
    :meth:`flush` closes it.
    Write errors (``OSError``) propagate; the stream is then not a complete log.
    """

    def __init__(
        self,
        stream: IO[bytes],
        *,
        robot: str,
        recorder: str,
        start_ns: int,
        compression: CompressionType = CompressionType.ZSTD,
        chunk_seconds: float = CHUNK_SECONDS,
        chunk_max_bytes: int = CHUNK_MAX_BYTES,
        metadata: dict[str, str] | None = None,
    ) -> None:
        self.stream = stream
        self.robot = robot
        self.chunk_seconds = chunk_seconds
        self._writer = Writer(stream, chunk_size=chunk_max_bytes, compression=compression)
        self.chunk_indexes = PackedChunkIndexes()
        """What the open log keeps in memory for its summary, one record a chunk."""
        if hasattr(self._writer, "_Writer__chunk_indices"):  # else mcap's own list (tested)
            self._writer._Writer__chunk_indices = self.chunk_indexes  # type: ignore[attr-defined]
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._chunk_first_ns: int | None = None
        self._last_log_ns = 0
        self.messages = 0
        """Messages added (some may still be in the open chunk, in memory)."""
        self.flushed_messages = 0
        """Messages in chunks pushed to the stream (after :meth:`flush` or :meth:`finish`)."""
        self.info_written = False
        self.finished = False
        self._writer.start(profile="", library="hopper flightlog")
        self._writer.add_metadata(
            METADATA_NAME,
            {
                "robot": robot,
                "start_time": iso_utc(start_ns),
                "recorder": recorder,
                "protocol_version": str(PROTOCOL_VERSION),
                "format_version": FORMAT_VERSION,
            }
            | (metadata or {}),
        )
        self.stream.flush()

    def _schema_id(self, name: str, schema: Callable[[], dict[str, Any]]) -> int:
        sid = self._schemas.get(name)
        if sid is None:
            sid = self._writer.register_schema(name, SCHEMA_ENCODING, dumps(schema()))
            self._schemas[name] = sid
        return sid

    def _channel_id(self, key: str, schema_name: str, schema: Callable[[], dict[str, Any]]) -> int:
        """KEY's channel, registered (with SCHEMA_NAME's schema, made by SCHEMA) if new."""
        cid = self._channels.get(key)
        if cid is None:
            sid = self._schema_id(schema_name, schema)
            cid = self._writer.register_channel(key, MESSAGE_ENCODING, sid)
            self._channels[key] = cid
        return cid

    def _add(self, cid: int, log_ns: int, data: bytes, publish_ns: int, seq: int) -> int:
        log_ns = max(log_ns, self._last_log_ns)  # file order = log-time order
        self._last_log_ns = log_ns
        if self._chunk_first_ns is None:
            self._chunk_first_ns = log_ns
        self._writer.add_message(cid, log_ns, data, publish_ns, seq & 0xFFFFFFFF)
        self.messages += 1
        return log_ns

    def write_message(self, key: str, msg: Any, log_ns: int) -> int:
        """Write robot_link message MSG received on KEY at LOG_NS (Unix ns); the log time
        used (see the module doc)."""
        cls = type(msg)
        cid = self._channels.get(key) or self._channel_id(
            key, cls.__name__, lambda: json_schema(cls)
        )
        data = dumps(to_json_dict(msg))
        return self._add(cid, log_ns, data, publish_time_ns(msg), getattr(msg, "seq", 0))

    def write_json(
        self, key: str, schema_name: str, data: dict[str, Any], log_ns: int, publish_ns: int
    ) -> int:
        """Write an already-converted JSON form (``hopper record --repair``, tests): the
        schema is the catalogue's class named SCHEMA_NAME (else KEY's), or the loose info
        schema for ``RobotInfo``. Times in Unix ns; the log time used is returned."""

        def schema() -> dict[str, Any]:
            if schema_name == INFO_SCHEMA_NAME:
                return INFO_SCHEMA
            by_name = {cls.__name__: cls for cls in CATALOGUE}
            return json_schema(by_name.get(schema_name) or message_type_for_key(key))

        cid = self._channel_id(key, schema_name, schema)
        seq = data.get("seq", 0) if isinstance(data.get("seq"), int) else 0
        return self._add(cid, log_ns, dumps(data), publish_ns, seq)

    def write_info(self, info: dict[str, Any], log_ns: int) -> None:
        """Write the robot's description once (later calls are ignored)."""
        if self.info_written:
            return
        cid = self._channel_id(info_key(self.robot), INFO_SCHEMA_NAME, lambda: INFO_SCHEMA)
        self._add(cid, log_ns, dumps(info), log_ns, 0)
        self.info_written = True

    def write_params(self, listing: dict[str, Any]) -> None:
        """Write the parameter set in force at the start (a ``params/list`` object) as the
        ``hopper.params`` metadata record (the values) and ``hopper.params.list`` (the whole
        object, as JSON text)."""
        values = {str(p["name"]): repr(float(p["value"])) for p in listing.get("params", [])}
        self._writer.add_metadata(
            PARAMS_METADATA_NAME, values | {"version": str(listing.get("version", 0))}
        )
        self._writer.add_metadata(LIST_METADATA_NAME, {"json": json.dumps(listing)})

    def flush_due(self, now_ns: int) -> bool:
        """True when the open chunk's first message is ``chunk_seconds`` old or more."""
        return (
            self._chunk_first_ns is not None
            and now_ns - self._chunk_first_ns >= self.chunk_seconds * 1e9
        )

    def flush(self) -> None:
        """Close the open chunk (if any) and push it to the OS: readable after a SIGKILL."""
        self._writer.flush()
        self._chunk_first_ns = None
        self.flushed_messages = self.messages

    def finish(
        self,
        *,
        end_ns: int,
        dropped: int = 0,
        lost: dict[str, int] | None = None,
        errors: str = "",
    ) -> None:
        """Write the end metadata, indexes and summary: a complete file. Does not close.
        ``lost``: messages that never reached the recorder, per key (``lost`` is their sum,
        ``lost_by_key`` the JSON object)."""
        lost = lost or {}
        self._writer.flush()
        self._writer.add_metadata(
            END_METADATA_NAME,
            {
                "end_time": iso_utc(end_ns),
                "messages": str(self.messages),
                "dropped": str(dropped),
                "lost": str(sum(lost.values())),
                "lost_by_key": json.dumps(lost, sort_keys=True),
                "errors": errors,
            },
        )
        self._writer.finish()
        self.chunk_indexes.close()
        self.stream.flush()
        self.flushed_messages = self.messages
        self.finished = True


# --------------------------------------------------------------------------- reading


def _is_complete(f: IO[bytes]) -> bool:
    """The file ends in a footer with a summary (a writer that finished)."""
    try:
        reader = make_reader(f)
        summary = reader.get_summary()
    except Exception:  # truncated: the "footer" is whatever bytes the kill left
        return False
    finally:
        f.seek(0)
    return summary is not None


def _stream_records(f: IO[bytes]) -> Iterator[Any]:
    """Records in file order, up to the first damaged or missing one."""
    with contextlib.suppress(Exception):  # EndOfFile, a cut chunk, bad zstd frame...
        yield from StreamReader(f).records


def _to_log_message(schema: Schema | None, channel: Channel, message: Message) -> LogMessage:
    data = json.loads(message.data)
    return LogMessage(
        key=channel.topic,
        log_time_ns=message.log_time,
        publish_time_ns=message.publish_time,
        data=data,
        schema_name=schema.name if schema is not None else "",
    )


def read_log(path: str | Path) -> Iterator[LogMessage]:
    """Every message of the log at PATH in log-time order, the info (``LogMessage.is_info``)
    included. A file cut short (killed recorder: no summary) is read up to its first
    damaged record."""
    with open(path, "rb") as f:
        if _is_complete(f):
            for schema, channel, message in make_reader(f).iter_messages(log_time_order=True):
                yield _to_log_message(schema, channel, message)
            return
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        for record in _stream_records(f):
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = record
            elif isinstance(record, Message):
                channel = channels.get(record.channel_id)
                if channel is None:
                    continue
                try:
                    yield _to_log_message(schemas.get(channel.schema_id), channel, record)
                except ValueError:  # a message whose JSON is cut: the damage starts here
                    return


def read_info(path: str | Path) -> dict[str, Any] | None:
    """The robot's description recorded in the log (None if it never answered)."""
    for msg in read_log(path):
        if msg.is_info:
            return msg.data
    return None


def read_metadata(path: str | Path) -> dict[str, dict[str, str]]:
    """The log's metadata records by name: ``hopper`` (robot, start_time, recorder,
    protocol_version, format_version) and, in a complete file, ``hopper.end``."""
    out: dict[str, dict[str, str]] = {}
    with open(path, "rb") as f:
        if _is_complete(f):
            for m in make_reader(f).iter_metadata():
                out[m.name] = dict(m.metadata)
            return out
        for record in _stream_records(f):
            if isinstance(record, Metadata):
                out[record.name] = dict(record.metadata)
    return out


MCAP_MAGIC = b"\x89MCAP0\r\n"


def is_mcap(path: str | Path) -> bool:
    """True when the file at PATH starts as an MCAP file (its magic bytes)."""
    with open(path, "rb") as f:
        return f.read(len(MCAP_MAGIC)) == MCAP_MAGIC


def is_complete(path: str | Path) -> bool:
    """True when the log at PATH was finished (has its summary and indexes)."""
    with open(path, "rb") as f:
        return _is_complete(f)
