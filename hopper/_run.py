"""``hopper sim``, ``hopper station`` (the two halves, each with its own Zenoh session) and
``hopper experiment``."""

from __future__ import annotations

import argparse
import errno
import json
import math
import socket
import sys
from typing import TYPE_CHECKING

from robot_link import DEFAULT_ROBOT, open_session, operator_side_config, robot_side_config

if TYPE_CHECKING:
    import zenoh

    from flightlog import Recorder


def run_sim(args: argparse.Namespace) -> int:
    """Run the simulated robot until Ctrl-C or SIGTERM."""
    # The simulation thread is busy pure Python: switch the GIL more often so Zenoh's
    # receive threads are not held up (docs/architecture.md, "Libraries").
    sys.setswitchinterval(0.0005)
    from sim2d import SCENARIOS
    from sim2d.node import NodeOptions, SimNode

    if args.scenario not in SCENARIOS:
        known = ", ".join(sorted(SCENARIOS))
        print(
            f"hopper sim: error: unknown scenario {args.scenario!r}; known: {known}",
            file=sys.stderr,
        )
        return 2

    options = NodeOptions(
        robot=args.robot,
        scenario=args.scenario,
        seed=args.seed,
        rate_hz=args.rate,
        realtime=not args.fast,
        controller=args.controller,
        estimation=args.estimation,
        sensors=args.sensors,
        estimator=args.estimator,
    )
    cfg = robot_side_config(listen=args.listen, connect=args.connect, config_file=args.zenoh_config)
    with open_session(cfg) as session:
        node = SimNode(session, options)
        print(
            f"Simulator: robot {args.robot!r}, scenario {args.scenario!r}, "
            f"listening on {args.listen or 'tcp/127.0.0.1:7447'}",
            flush=True,
        )
        try:
            node.run()
        finally:
            node.close()
    return 0


def web_port_problem(host: str, port: int) -> str | None:
    """Why the station could not serve on HOST:PORT (None if it can): checked before viser
    starts, because viser would quietly serve on the next port instead."""
    if port == 0:
        return None
    with socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET) as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind((host, port))
        except OSError as exc:
            if exc.errno == errno.EADDRINUSE:
                return f"port {port} is in use (another station?); choose --port, or --port 0"
            return f"cannot serve on {host}:{port}: {exc.strerror or exc}"
    return None


def _start_recorder(args: argparse.Namespace, session: zenoh.Session) -> Recorder | None:
    """The station's flight recorder on its own session (None with --no-record): a log per
    session in --record DIR. Its trouble is a HUD line and a stderr line, never an exit."""
    if getattr(args, "no_record", True):
        return None
    from flightlog import Recorder, default_log_path
    from flightlog.record import ignore_file_size_signal

    ignore_file_size_signal()  # a file-size limit must not kill the station
    path = default_log_path(args.robot, args.record)
    recorder = Recorder(session, path, robot=args.robot, name="hopper station")
    if recorder.status().writing:
        print(f"Flight log: {path}", flush=True)
    return recorder


def run_station(args: argparse.Namespace) -> int:
    """Serve the ground station page until Ctrl-C or SIGTERM.

    ``--host`` other than loopback prints a warning (the page commands the robot) and gates
    the page with an access token (``--token``, default a new one), printed in the URL;
    ``--cert/--key`` serve it over TLS. Both go through a relay in front of viser
    (groundstation/tls.py: viser has no TLS and no HTTP route API).
    """
    from groundstation import GroundStation, return_freed_memory
    from groundstation.tls import TlsRelay, exposure_warning, is_loopback, new_token, page_url

    return_freed_memory()  # a station runs for hours: see groundstation/_malloc.py

    if bool(args.cert) != bool(args.key):
        print("hopper station: error: --cert and --key go together", file=sys.stderr)
        return 2
    tls = bool(args.cert)
    token = getattr(args, "token", None) or (None if is_loopback(args.host) else new_token())
    door = tls or token is not None  # the relay in front of viser
    problem = web_port_problem(args.host, args.port)
    if problem:
        print(f"hopper station: error: {problem}", file=sys.stderr)
        return 2
    warning = exposure_warning(args.host, tls)
    if warning:
        print(warning, file=sys.stderr, flush=True)
    cfg = operator_side_config(
        connect=args.connect, listen=args.listen, config_file=args.zenoh_config
    )
    with open_session(cfg) as session:
        if args.robot is None and _loopback_only(args):
            return _run_fleet(args, session)  # every robot it sees, a page each
        args.robot = args.robot or DEFAULT_ROBOT  # beyond loopback: one robot, one door
        # With TLS or a token viser itself stays on loopback (any free port); the relay is
        # the door.
        host, port = ("127.0.0.1", 0) if door else (args.host, args.port)
        station = GroundStation(session, robot=args.robot, host=host, port=port)
        relay = recorder = None
        try:
            if not door and port != 0 and station.server.get_port() != port:
                # viser quietly takes the next free port: a second station there would be a
                # second pilot of the same robot, which nobody asked for.
                msg = f"port {port} is in use (another station?); choose --port, or --port 0"
                print(f"hopper station: error: {msg}", file=sys.stderr)
                return 2
            url = station.url
            if door:
                try:
                    relay = TlsRelay(
                        args.host,
                        args.port,
                        station.server.get_port(),
                        args.cert,
                        args.key,
                        token=token,
                    )
                except (OSError, ValueError) as exc:
                    what = "TLS" if tls else f"on {args.host}:{args.port}"
                    print(f"hopper station: error: cannot serve {what}: {exc}", file=sys.stderr)
                    return 2
                url = page_url(args.host, relay.port, tls=tls, token=token)
            recorder = _start_recorder(args, session)
            if recorder is not None:
                station.recording = recorder.status
            print(f"Ground station: {url}", flush=True)
            station.run()
        finally:
            if recorder is not None:
                recorder.close()  # finishes the log: indexes and summary
            if relay is not None:
                relay.close()
            station.close()
    return 0


def _loopback_only(args: argparse.Namespace) -> bool:
    """The page stays on this machine, without TLS or a page token (the fleet's condition)."""
    from groundstation.tls import is_loopback

    return not args.cert and not getattr(args, "token", None) and is_loopback(args.host)


def _run_fleet(args: argparse.Namespace, session: zenoh.Session) -> int:
    """``hopper station`` without ``--robot``: a page (a GroundStation, its own viser server)
    for every robot it sees, the first (salto if it is up) on ``--port``, each next one on a
    free port, all with a robot picker. Loopback only for now (the TLS relay and the page
    token guard one page): beyond it ``hopper station`` serves one robot, salto by default."""
    from groundstation import GroundStation
    from groundstation.fleet import Fleet, Served, discover_robots

    def serve(robot: str, port: int) -> Served | None:
        station = GroundStation(session, robot=robot, host=args.host, port=port)
        if port != 0 and station.server.get_port() != port:
            station.close()
            msg = f"port {port} is in use (another station?); choose --port, or --port 0"
            print(f"hopper station: error: {msg}", file=sys.stderr)
            return None
        recorder = _start_recorder(argparse.Namespace(**{**vars(args), "robot": robot}), session)
        if recorder is not None:
            station.recording = recorder.status

        def close() -> None:
            if recorder is not None:
                recorder.close()
            station.close()

        return Served(robot, station, station.server.get_port(), station.url, close)

    robots = discover_robots(session, timeout_s=1.5, prefer=DEFAULT_ROBOT)
    primary = DEFAULT_ROBOT if DEFAULT_ROBOT in robots or not robots else robots[0]
    fleet = Fleet(session, serve)
    try:
        first = fleet.add(primary, args.port)
        if first is None:
            return 2
        print(f"Ground station: {first.url}", flush=True)
        fleet.run()
    finally:
        fleet.close()
    return 0


def json_safe(value: object) -> object:
    """VALUE ready for JSON: floats rounded to 6 decimals (no ``5.7250000000000005``),
    NaN/inf as null, through lists and dicts."""
    if isinstance(value, float):
        return round(value, 6) if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    return value


def run_experiment(args: argparse.Namespace) -> int:
    """Run one experiment: progress on stderr; on stdout only the result (one JSON line with
    --json, the Markdown table with ``all --markdown``, else one line per key)."""
    import sim3d.experiments  # noqa: F401 - registers hop-in-place --model salto3d
    from sim2d.experiments import EXPERIMENTS, OptionError

    entry = EXPERIMENTS[args.experiment]
    options = entry.options(args)
    try:
        result = entry.run(options)
    except OptionError as exc:
        print(f"hopper experiment {args.experiment}: error: {exc}", file=sys.stderr)
        return 2
    table = result.pop("markdown", None)
    if getattr(args, "markdown", False) and table is not None:
        print(table, flush=True)
    elif options.json or options.seeds is not None:  # over seeds: always the one object
        print(json.dumps(json_safe(result)), flush=True)
    else:
        for key, value in result.items():
            print(f"{key:24s} {json_safe(value)}")
    return 0


def run_fit_raibert(args: argparse.Namespace) -> int:
    """``hopper fit-raibert``: the two lookup tables (JSON with --json)."""
    from sim2d.fit_raibert import format_tables, measure_tables

    res = measure_tables(args.seed)
    print(json.dumps(json_safe(res)) if args.json else format_tables(res), flush=True)
    return 0


def run_bench(args: argparse.Namespace) -> int:
    """``hopper bench``: one JSON object with --json, else one aligned line per number."""
    if args.what == "soak":  # minute-by-minute rows, not one number per key
        from benches.soak import bench_soak, format_soak

        report = bench_soak(minutes=args.minutes, memtrace=args.memtrace)
        print(json.dumps(report) if args.json else format_soak(report))
        return 0
    from benches import run_benches
    from sim3d import MujocoMissing

    try:
        results = run_benches(args.what, seconds=args.seconds, port=args.port, model=args.model)
    except MujocoMissing as exc:
        print(f"hopper bench: error: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps({k: round(v, 2) for k, v in results.items()}))
    else:
        for key, value in results.items():
            print(f"{key:32s} {value:10.1f}")
    return 0
