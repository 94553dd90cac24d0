"""Zenoh session helpers: loopback-only configs, sessions that always close, liveliness.

The robot-side process (simulator, XBee adapter) listens on ``tcp/127.0.0.1:7447``; the
station and the tools connect there. Multicast and gossip scouting are off, so nothing leaves
loopback unless a config file says so (docs/architecture.md, "Libraries").
"""

from __future__ import annotations

import contextlib
import json
import re
from collections.abc import Iterator
from pathlib import Path

import zenoh

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
"""Where the robot side listens by default."""

LEASE_MS = 1000
"""Transport lease: a peer that goes silent is declared gone (liveliness dropped) after 1 s."""


def zenoh_config(
    *,
    listen: list[str] | None = None,
    connect: list[str] | None = None,
    config_file: str | Path | None = None,
) -> zenoh.Config:
    """A peer-mode config on loopback.

    ``config_file`` (a full Zenoh JSON5 config) is the starting point when given; ``listen``
    and ``connect`` then replace its endpoints. Multicast scouting stays off unless the file
    mentions ``multicast`` itself; gossip likewise.
    """
    if config_file is not None:
        path = Path(config_file)
        text = path.read_text()
        cfg = zenoh.Config.from_file(str(path))
        if not re.search(r"\bmulticast\b", text):
            cfg.insert_json5("scouting/multicast/enabled", "false")
        if not re.search(r"\bgossip\b", text):
            cfg.insert_json5("scouting/gossip/enabled", "false")
        if not re.search(r"\blisten\b", text) and listen is None:
            listen = ["tcp/127.0.0.1:0"]
    else:
        cfg = zenoh.Config()
        cfg.insert_json5("mode", '"peer"')
        cfg.insert_json5("scouting/multicast/enabled", "false")
        cfg.insert_json5("scouting/gossip/enabled", "false")
        cfg.insert_json5("transport/link/tx/lease", str(LEASE_MS))
        # A peer listens on every interface unless told otherwise: pin it to loopback.
        if listen is None:
            listen = ["tcp/127.0.0.1:0"]
        if connect is None:
            connect = []
    if listen is not None:
        cfg.insert_json5("listen/endpoints", json.dumps(listen))
    if connect is not None:
        cfg.insert_json5("connect/endpoints", json.dumps(connect))
    return cfg


def _endpoints(endpoint: str | None) -> list[str] | None:
    """``"A"`` or ``"A,B"`` (several endpoints, e.g. a station connecting to a radio adapter
    and to the emulator's Truth) -> a list; None/empty -> None."""
    if not endpoint:
        return None
    return [e.strip() for e in endpoint.split(",") if e.strip()]


def robot_side_config(
    *, listen: str | None = None, connect: str | None = None, config_file: str | None = None
) -> zenoh.Config:
    """Config of a robot-side process: listens on ``listen`` (default 127.0.0.1:7447)."""
    if config_file is None:
        listen = listen or DEFAULT_ENDPOINT
    return zenoh_config(
        listen=_endpoints(listen), connect=_endpoints(connect), config_file=config_file
    )


def operator_side_config(
    *, connect: str | None = None, listen: str | None = None, config_file: str | None = None
) -> zenoh.Config:
    """Config of the station and the tools: connects to ``connect`` (default 127.0.0.1:7447)."""
    if config_file is None:
        connect = connect or DEFAULT_ENDPOINT
    return zenoh_config(
        listen=_endpoints(listen), connect=_endpoints(connect), config_file=config_file
    )


class SessionError(RuntimeError):
    """A Zenoh session could not be opened (endpoint busy, bad config...)."""


@contextlib.contextmanager
def open_session(cfg: zenoh.Config) -> Iterator[zenoh.Session]:
    """Open a session and close it however the block ends.

    A session left open at interpreter exit hangs the process (callback threads are not
    daemons), so every process in this project opens its sessions through here.
    """
    try:
        session = zenoh.open(cfg)
    except zenoh.ZError as exc:
        hint = ""
        if "Address already in use" in str(exc):
            hint = " (another hopper sim or demo is listening there: stop it or use --listen)"
        reason = str(exc).split(" at /")[0]  # drop the Rust source location
        raise SessionError(f"cannot open the Zenoh session: {reason}{hint}") from None
    try:
        yield session
    finally:
        session.close()
