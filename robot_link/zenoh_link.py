"""Zenoh session helpers: loopback-only configs, sessions that always close, liveliness.

The robot-side process (simulator, XBee adapter) listens on ``tcp/127.0.0.1:7447``; the
station and the tools connect there. Multicast and gossip scouting are off, so nothing leaves
loopback unless a config file says so (docs/architecture.md, "Libraries").
"""

from __future__ import annotations

import contextlib
import ipaddress
import json
import re
from collections.abc import Iterator
from pathlib import Path

import zenoh

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
"""Where the robot side listens by default."""

ROUTER_ENDPOINT = "tcp/127.0.0.1:7446"
"""Where ``hopper router`` listens by default (robot_link/router.py)."""

LEASE_MS = 1000
"""Transport lease: a peer that goes silent is declared gone (liveliness dropped) after 1 s."""

MODE_QOS: dict = {
    "priority": zenoh.Priority.REAL_TIME,
    "express": True,
    "congestion_control": zenoh.CongestionControl.BLOCK,
}
"""Publisher options of E-stop and mode commands and of their Acks (docs/safety.md,
invariant 4): Zenoh's highest priority, sent at once rather than batched, and never dropped
by a congested queue (a put waits instead)."""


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
        # Gossip only among this machine's own sessions: two peers that reach each other only
        # through a router never hear each other (eclipse-zenoh 1.10), so peers connected to
        # loopback endpoints (the robot side and the tools beside a `hopper router` on the
        # robot host) learn each other's loopback endpoints from the router and connect
        # directly; a peer connected beyond this machine never gossips (another host's
        # 127.0.0.1 is not ours).
        local = bool(connect) and all(_is_loopback(endpoint_host(e)) for e in connect)
        cfg.insert_json5("scouting/gossip/enabled", "true" if local else "false")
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


def endpoint_host(endpoint: str) -> str:
    """The host of a Zenoh endpoint: ``tcp/10.0.0.2:7446`` -> ``10.0.0.2``,
    ``tls/[::1]:7446`` -> ``::1``, ``tls/localhost:7446#iface=lo`` -> ``localhost``."""
    address = endpoint.split("/", 1)[-1].split("?")[0].split("#")[0]
    host = address.rsplit(":", 1)[0] if ":" in address else address
    return host.strip("[]")


def _is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def operator_side_config(
    *, connect: str | None = None, listen: str | None = None, config_file: str | None = None
) -> zenoh.Config:
    """Config of the station and the tools: connects to ``connect`` (default 127.0.0.1:7447).

    One ``connect`` endpoint beyond this machine (not loopback) and no ``listen`` make a Zenoh
    *client*: across machines the operator side joins the robot host's ``hopper router``,
    and a router relays between clients and peers but not from one peer to another (checked
    with eclipse-zenoh 1.10: two peers connected only through a router never hear each other,
    gossip on or off). A client must reach its endpoint when it opens, so an unreachable
    robot host is a :class:`SessionError` at once instead of silence. On loopback, or with
    several endpoints (a radio adapter and the emulator's Truth), it stays a peer.
    """
    if config_file is None:
        connect = connect or DEFAULT_ENDPOINT
        endpoints = _endpoints(connect) or []
        if listen is None and len(endpoints) == 1 and not _is_loopback(endpoint_host(endpoints[0])):
            cfg = zenoh_config(connect=endpoints, listen=[])
            cfg.insert_json5("mode", '"client"')
            return cfg
    return zenoh_config(
        listen=_endpoints(listen), connect=_endpoints(connect), config_file=config_file
    )


def _named(reason: str) -> str:
    """``Unable to connect to any of [Single(tcp/a:1)]!`` -> ``tcp/a:1``."""
    text = reason.removeprefix("Unable to connect to any of").strip(" !.")
    text = re.sub(r"Single\((.*?)\)", r"\1", text.split("]")[0] + "]")
    return text.strip("[] ") or reason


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
        reason = str(exc).split(" at /")[0].strip()  # drop the Rust source location
        if "Address already in use" in str(exc):
            hint = " (another hopper sim or demo is listening there: stop it or use --listen)"
        elif "Unable to connect" in str(exc):
            from robot_link.secure import explain_refusal

            why = explain_refusal(cfg) or (
                f"{_named(reason)} accepted "
                "no Zenoh session (is hopper router, or the robot side, running there and "
                "reachable from here?)"
            )
            raise SessionError(f"cannot connect: {why}") from None
        raise SessionError(f"cannot open the Zenoh session: {reason}{hint}") from None
    try:
        yield session
    finally:
        session.close()
