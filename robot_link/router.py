"""``hopper router``: a Zenoh router from the eclipse-zenoh package itself, for many machines.

The robot-side host runs the robot side (``hopper sim`` or ``hopper xbee``) and this router;
the robot side connects to the router (``--connect tcp/127.0.0.1:7446``), and stations and
tools on other machines connect to the router too. A Python session opened in ``router`` mode
relays between its clients and peers (no plugins, no storage); scouting stays off, so it
answers only on the endpoints it is given. The robot side keeps running while the router
restarts and reconnects by itself (a peer retries its ``connect`` endpoints; so do clients).
"""

from __future__ import annotations

import json
import re
import sys
import threading
from dataclasses import dataclass
from pathlib import Path

import zenoh

from robot_link.zenoh_link import (
    LEASE_MS,
    ROUTER_ENDPOINT,
    SessionError,
    _endpoints,
    endpoint_host,
    open_session,
)


def router_config(
    *, listen: list[str] | None = None, connect: list[str] | None = None, config_file: str | None
) -> zenoh.Config:
    """A router-mode config: ``config_file`` (a full Zenoh JSON5 config, e.g. the one
    ``hopper secure init`` writes) as the base when given, ``listen``/``connect`` replacing
    its endpoints. Multicast and gossip scouting stay off unless the file mentions them; the
    listen endpoint defaults to ``ROUTER_ENDPOINT`` (loopback)."""
    if config_file is not None:
        text = Path(config_file).read_text()
        cfg = zenoh.Config.from_file(str(config_file))
        if not re.search(r"\bmulticast\b", text):
            cfg.insert_json5("scouting/multicast/enabled", "false")
        if not re.search(r"\bgossip\b", text):
            cfg.insert_json5("scouting/gossip/enabled", "false")
        if not re.search(r"\blease\b", text):
            cfg.insert_json5("transport/link/tx/lease", str(LEASE_MS))
        if listen is None and not re.search(r"\blisten\b", text):
            listen = [ROUTER_ENDPOINT]
    else:
        cfg = zenoh.Config()
        cfg.insert_json5("scouting/multicast/enabled", "false")
        # gossip: the router tells the peers on this machine about each other (they then
        # connect directly: a router relays for clients, not from one peer to another)
        cfg.insert_json5("scouting/gossip/enabled", "true")
        cfg.insert_json5("transport/link/tx/lease", str(LEASE_MS))
        listen = listen or [ROUTER_ENDPOINT]
        connect = connect or []
    cfg.insert_json5("mode", '"router"')
    if listen is not None:
        cfg.insert_json5("listen/endpoints", json.dumps(listen))
    if connect is not None:
        cfg.insert_json5("connect/endpoints", json.dumps(connect))
    return cfg


def _warning(endpoints: list[str], cfg: zenoh.Config) -> str | None:
    """Plain TCP beyond loopback: anyone on that network can command the robot."""
    from robot_link.zenoh_link import _is_loopback

    open_ones = [
        e for e in endpoints if not e.startswith("tls/") and not _is_loopback(endpoint_host(e))
    ]
    if not open_ones:
        return None
    return (
        f"WARNING: the router listens on {', '.join(open_ones)} without TLS or passwords: "
        "anyone who reaches it can command the robot. `hopper secure init DIR` writes a "
        "TLS + password + access-control setup (then --zenoh-config DIR/router.json5)."
    )


@dataclass(frozen=True, kw_only=True)
class RouterOptions:
    """How ``hopper router`` runs (the command line builds it from its flags)."""

    listen: tuple[str, ...] = ()
    """Listen endpoints (each may hold several, comma-separated); default ROUTER_ENDPOINT."""
    connect: tuple[str, ...] = ()
    """Endpoints of other routers to connect to."""
    zenoh_config: str | None = None
    """A full Zenoh JSON5 config file (``hopper secure init``'s router.json5)."""


def run_router(options: RouterOptions) -> int:
    """Run the router until Ctrl-C or SIGTERM (exit 0, no traceback)."""
    listen = _endpoints(",".join(options.listen)) if options.listen else None
    connect = _endpoints(",".join(options.connect)) if options.connect else None
    try:
        cfg = router_config(listen=listen, connect=connect, config_file=options.zenoh_config)
    except (OSError, zenoh.ZError) as exc:
        reason = str(exc).split(" at /")[0]
        print(f"hopper router: error: bad --zenoh-config: {reason}", file=sys.stderr)
        return 2
    endpoints = json.loads(cfg.get_json("listen/endpoints"))
    if isinstance(endpoints, dict):  # a per-mode map in the file
        endpoints = endpoints.get("router", [])
    stop = threading.Event()
    try:
        with open_session(cfg) as session:
            warning = _warning(endpoints, cfg)
            if warning:
                print(warning, file=sys.stderr, flush=True)
            secure = " (TLS)" if all(e.startswith("tls/") for e in endpoints) else ""
            print(f"Router: listening on {', '.join(endpoints)}{secure}", flush=True)
            if connect:
                print(f"Router: connecting to {', '.join(connect)}", flush=True)
            print(
                f"Connect to it: hopper sim/station/echo --connect {endpoints[0]}"
                if not secure
                else "Connect to it: --zenoh-config with robot.json5, pilot.json5, watcher.json5",
                flush=True,
            )
            del session
            try:
                while not stop.wait(3600):
                    pass
            except KeyboardInterrupt:
                pass
    except SessionError as exc:
        print(f"hopper router: error: {exc}", file=sys.stderr)
        return 2
    print("Router: stopped", flush=True)
    return 0
