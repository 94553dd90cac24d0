"""flightlog: every session's memory. Recording a robot's Zenoh keys to MCAP, replaying a log
as a robot side, and reviewing it as one offline HTML page.

Format: one MCAP channel per key (topic = the full key, e.g. ``hopper/salto/state``), a JSON
Schema per message type generated from robot_link's catalogue, JSON messages (the catalogue's
JSON form); log time = receive time, publish time = the message's own time.
"""

from flightlog._format import (
    FORMAT_VERSION,
    INFO_SCHEMA_NAME,
    LIST_METADATA_NAME,
    PARAMS_METADATA_NAME,
    LogMessage,
    LogWriter,
    info_key,
    is_complete,
    is_mcap,
    publish_time_ns,
    read_info,
    read_log,
    read_metadata,
)
from flightlog.record import Recorder, RecordStatus, default_log_path

__all__ = [
    "FORMAT_VERSION",
    "INFO_SCHEMA_NAME",
    "LIST_METADATA_NAME",
    "PARAMS_METADATA_NAME",
    "LogMessage",
    "LogWriter",
    "RecordStatus",
    "Recorder",
    "default_log_path",
    "info_key",
    "is_complete",
    "is_mcap",
    "publish_time_ns",
    "read_info",
    "read_log",
    "read_metadata",
]
