"""The ``hopper`` command: demo, sim, station, echo, pub, bench, experiment.

Every subcommand defaults to the embedded loopback setup (robot side listening on
``tcp/127.0.0.1:7447``), so it works against a running ``hopper demo`` with no flags.
"""

from __future__ import annotations

import argparse
import dataclasses
import signal
import sys
from collections.abc import Sequence

from robot_link import DEFAULT_ENDPOINT, DEFAULT_ROBOT, SessionError, Topics


class _HelpFormatter(argparse.HelpFormatter):
    """Every option's help ends with its default, unless it says it already."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        if (
            action.option_strings
            and "default" not in text
            and default is not None
            and default is not False
            and default != argparse.SUPPRESS
        ):
            text += f" (default {default})"
        return text


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args: object, **kwargs: object) -> None:
        kwargs.setdefault("formatter_class", _HelpFormatter)
        super().__init__(*args, **kwargs)


def _port(text: str) -> int:
    """An argparse type: a TCP port, 0 meaning any free one."""
    try:
        port = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a port number: {text!r}") from None
    if not 0 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"{port} is not a port (0-65535; 0: any free port)")
    return port


def _robot_id(text: str) -> str:
    """An argparse type: a robot id that is one Zenoh key chunk (the rule is Topics')."""
    try:
        Topics(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def _robot_count(text: str) -> int:
    """An argparse type: how many simulated robots (1 to 9)."""
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number of robots: {text!r}") from None
    if not 1 <= n <= 9:
        raise argparse.ArgumentTypeError(f"{n} robots: 1 to 9")
    return n


def _add_zenoh_options(p: argparse.ArgumentParser, *, robot_side: bool) -> None:
    g = p.add_argument_group("zenoh")
    if robot_side:
        g.add_argument(
            "--listen",
            metavar="ENDPOINT",
            help=f"endpoint to listen on (default {DEFAULT_ENDPOINT})",
        )
    g.add_argument(
        "--connect",
        metavar="ENDPOINT",
        help="endpoint to connect to" + ("" if robot_side else f" (default {DEFAULT_ENDPOINT})"),
    )
    g.add_argument(
        "--zenoh-config",
        metavar="FILE",
        help="a full Zenoh JSON5 config; --listen/--connect override its endpoints",
    )


def _add_sim_control_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--controller",
        choices=["dfphc", "raibert", "reference"],
        default="dfphc",
        help="velocity controller of the onboard stack; reference = the truth-fed Raibert "
        "controller (default dfphc)",
    )
    p.add_argument(
        "--estimation",
        choices=["mocap", "onboard"],
        default="mocap",
        help="mocap: motion capture streams the state (thesis ch. 2); onboard: SHOVE from "
        "the robot's own sensors (ch. 3) (default mocap)",
    )
    p.add_argument(
        "--sensors",
        choices=["realistic", "ideal"],
        default="realistic",
        help="simulated IMU and encoders: realistic, as imperfect as Salto-1P's (docs/robot.md), "
        "or ideal (white noise and a constant bias only) (default realistic)",
    )
    p.add_argument(
        "--estimator",
        choices=["ours", "thesis"],
        default="ours",
        help="onboard estimator: ours, or the thesis' SHOVE as published (default ours)",
    )


def _add_robot_option(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--robot",
        type=_robot_id,
        default=DEFAULT_ROBOT,
        help="robot id in the keys (default salto)",
    )


def _add_record_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("flight log")
    g.add_argument(
        "--record",
        metavar="DIR",
        default="logs",
        help="record the session to DIR/ROBOT-START.mcap (default logs)",
    )
    g.add_argument("--no-record", action="store_true", help="do not record a flight log")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="hopper", description="Hopper Ground Station: simulator, station and tools."
    )
    sub = parser.add_subparsers(
        dest="command", required=True, metavar="COMMAND", parser_class=_Parser
    )

    p = sub.add_parser("demo", help="start the simulator and the ground station together")
    p.add_argument(
        "--port", type=_port, default=8080, help="web page port; 0: any free one (default 8080)"
    )
    _add_robot_option(p)
    p.add_argument(
        "--robots",
        type=_robot_count,
        default=1,
        help="simulated robots: ROBOT, ROBOT2, ROBOT3... each its own hopper sim listening on "
        "the next port after --listen's; the station serves them all (default 1)",
    )
    p.add_argument("--scenario", default="flat", help="simulator scenario (default flat)")
    p.add_argument("--seed", type=int, default=0, help="simulator random seed")
    p.add_argument("--headless", action="store_true", help="do not open a browser")
    p.add_argument(
        "--listen",
        metavar="ENDPOINT",
        default="tcp/127.0.0.1:7447",
        help="Zenoh endpoint the simulator listens on and the station connects to "
        "(default tcp/127.0.0.1:7447)",
    )
    p.add_argument("--fast", action="store_true", help=argparse.SUPPRESS)
    _add_sim_control_options(p)
    _add_record_options(p)

    p = sub.add_parser("sim", help="run the simulated robot (robot side)")
    _add_robot_option(p)
    p.add_argument("--scenario", default="flat", help="terrain scenario (default flat)")
    p.add_argument("--seed", type=int, default=0, help="random seed (same seed, same run)")
    p.add_argument("--rate", type=float, default=200.0, help="state publish rate, Hz")
    p.add_argument("--fast", action="store_true", help="run as fast as possible, not real time")
    _add_sim_control_options(p)
    _add_zenoh_options(p, robot_side=True)

    p = sub.add_parser("station", help="run the ground station web page (operator side)")
    p.add_argument(
        "--robot",
        type=_robot_id,
        help="robot id in the keys (default: every robot the station sees, a page each with a "
        "robot picker, served on loopback)",
    )
    p.add_argument(
        "--port", type=_port, default=8080, help="web page port; 0: any free one (default 8080)"
    )
    p.add_argument("--host", default="127.0.0.1", help="address to serve on (default 127.0.0.1)")
    p.add_argument("--cert", metavar="PEM", help="TLS certificate: serve the page over https")
    p.add_argument("--key", metavar="PEM", help="TLS private key (with --cert)")
    p.add_argument(
        "--token",
        help="access token the page asks for (in its URL, as ?token=...); default: none on "
        "loopback, a new random one for any other --host",
    )
    p.add_argument(
        "--listen",
        metavar="ENDPOINT",
        help="also listen on this Zenoh endpoint (tools that want to see the station's commands)",
    )
    _add_record_options(p)
    _add_zenoh_options(p, robot_side=False)

    p = sub.add_parser("echo", help="print decoded messages of a key, one per line")
    p.add_argument("key", help="key expression, e.g. hopper/salto/state (wildcards allowed)")
    p.add_argument("--count", type=int, help="exit 0 after this many messages")
    p.add_argument(
        "--timeout",
        type=float,
        help="give up after S seconds: exit 1 unless --count was reached "
        "(without --count: exit 1 only if nothing arrived)",
    )
    p.add_argument("--json", action="store_true", help="one JSON object of fields per line")
    _add_zenoh_options(p, robot_side=False)

    p = sub.add_parser("pub", help="publish a message built from JSON")
    p.add_argument("key", help="key, e.g. hopper/salto/cmd/velocity")
    p.add_argument("json", help="message fields as JSON, e.g. '{\"vx\": 0.5}'")
    p.add_argument("--rate", type=float, help="publish repeatedly at this rate, Hz")
    p.add_argument("--duration", type=float, help="with --rate: stop after S seconds")
    p.add_argument(
        "--take",
        action="store_true",
        help="take the pilot lease over from whoever holds it (without: exit 3 if held)",
    )
    _add_zenoh_options(p, robot_side=False)
    p = sub.add_parser(
        "param",
        help="list, get, set, save, load or diff the robot's live parameters",
        description="The robot's tunable parameters (docs/parameters.md). Sets need the pilot "
        "lease (taken when free; --take: whoever holds it; exit 3 when another client holds "
        "it); each is answered by the value in force, clamped to its range or refused.",
    )
    psub = p.add_subparsers(dest="action", required=True, metavar="ACTION", parser_class=_Parser)
    a = psub.add_parser("list", help="every parameter with its value, unit and range")
    a.add_argument("--group", help="only this group (shove, brain)")
    a.add_argument("--changed", action="store_true", help="only those changed from default")
    a = psub.add_parser("get", help="one parameter")
    a.add_argument("name", help="e.g. shove.k_x")
    a = psub.add_parser("set", help="set one parameter; prints the value the robot applied")
    a.add_argument("name", help="e.g. shove.k_x")
    a.add_argument("value", help="a number in the parameter's unit (a switch: 0/1, true/false)")
    a = psub.add_parser("save", help="write every value to FILE (flat YAML: name: value)")
    a.add_argument("file", metavar="FILE", help="the parameter file to write")
    a = psub.add_parser("load", help="print the diff against FILE, then set what differs")
    a.add_argument("file", metavar="FILE", help="a parameter file (hopper param save writes one)")
    a.add_argument("--dry-run", action="store_true", help="print the diff only")
    a = psub.add_parser("diff", help="what differs between FILE and the robot")
    a.add_argument("file", metavar="FILE", help="a parameter file (hopper param save writes one)")
    for a in psub.choices.values():
        _add_robot_option(a)
        a.add_argument("--take", action="store_true", help="take the pilot lease over (set, load)")
        _add_zenoh_options(a, robot_side=False)

    p = sub.add_parser("record", help="record a robot's keys to an MCAP flight log")
    _add_robot_option(p)
    p.add_argument(
        "--out",
        metavar="FILE",
        help="MCAP file (default logs/ROBOT-START.mcap; with --repair: FILE.repaired.mcap)",
    )
    p.add_argument("--duration", type=float, help="stop after S seconds (default: Ctrl-C)")
    p.add_argument(
        "--repair",
        metavar="FILE",
        help="instead of recording: rewrite a log cut short (killed recorder) as a whole one",
    )
    p.add_argument(
        "--listen",
        metavar="ENDPOINT",
        help="also listen here: the robot side does not forward other peers' commands, so "
        "tools whose commands should be recorded connect here (or connect the recorder to "
        "the station's --listen)",
    )
    _add_zenoh_options(p, robot_side=False)

    p = sub.add_parser("replay", help="replay a flight log as a robot side (like hopper sim)")
    p.add_argument("file", metavar="FILE", help="an MCAP flight log")
    p.add_argument("--speed", type=float, default=1.0, help="playback speed factor")
    p.add_argument("--start", type=float, default=0.0, help="start S seconds into the log")
    p.add_argument(
        "--loop", action="store_true", help="start again at the end (without it: pause there)"
    )
    _add_zenoh_options(p, robot_side=True)

    p = sub.add_parser("report", help="write a flight log's review as one offline HTML page")
    p.add_argument(
        "file",
        metavar="FILE",
        nargs="+",
        help="an MCAP flight log; two or more: one page comparing the runs",
    )
    p.add_argument(
        "--out",
        metavar="HTML",
        help="output page (default FILE with .html; comparing: FIRST-compare.html)",
    )
    p.add_argument(
        "--align",
        choices=("hop", "time"),
        default="hop",
        help="comparing: per-hop series on touchdown number or log time (default hop)",
    )

    p = sub.add_parser("bench", help="print speed numbers beside same-run baselines")
    p.add_argument(
        "what",
        nargs="?",
        default="all",
        choices=[
            "all",
            "sim",
            "codec",
            "zenoh",
            "station",
            "link",
            "soak",
            "record",
            "safety",
            "params",
        ],  # fmt: skip
        help="which benchmark (default all: sim, codec, zenoh; station and soak need Chromium)",
    )
    p.add_argument("--minutes", type=float, default=30.0, help="soak: minutes to run (default 30)")
    p.add_argument(
        "--memtrace",
        action="store_true",
        help="soak: the station traces its heap (tracemalloc, slower); the report says what grew",
    )
    p.add_argument("--seconds", type=float, default=10.0, help="simulated seconds to time")
    p.add_argument(
        "--model",
        choices=["planar", "salto3d"],
        default="planar",
        help="sim: the planar pymunk robot (default) or the 3D MuJoCo one (needs the sim3d extra)",
    )
    p.add_argument(
        "--port", type=_port, default=7499, help="loopback port for the Zenoh bench (default 7499)"
    )
    p.add_argument("--json", action="store_true", help="one JSON object")

    p = sub.add_parser("xbee", help="the real robot over a serial XBee radio (robot side)")
    _add_robot_option(p)
    p.add_argument("--serial", required=True, metavar="PORT", help="serial port, e.g. /dev/ttyUSB0")
    p.add_argument("--baud", type=int, default=57600, help="line rate (default 57600)")
    p.add_argument(
        "--api-mode",
        choices=["1", "2", "transparent"],
        default="2",
        help="XBee API mode 1, escaped mode 2, or transparent (COBS) (default 2)",
    )
    p.add_argument("--dest", default="0xFFFE", help="16-bit destination address (default 0xFFFE)")
    p.add_argument(
        "--frames",
        choices=["16", "64"],
        default="16",
        help="16: legacy 802.15.4 0x01/0x81 frames (Series 1, least overhead); "
        "64: 0x10/0x90 frames (default 16)",
    )
    p.add_argument(
        "--protocol",
        choices=["hopper", "salto1p"],
        default="hopper",
        help="hopper: this project's firmware; salto1p: the original lab firmware",
    )
    p.add_argument(
        "--controller",
        choices=["dfphc", "raibert"],
        default="dfphc",
        help="velocity controller of the brain: deadbeat (thesis ch. 2) or Raibert",
    )
    _add_zenoh_options(p, robot_side=True)

    p = sub.add_parser("emulate", help="the simulated robot behind a serial line")
    where = p.add_mutually_exclusive_group(required=True)
    where.add_argument("--pty", action="store_true", help="create a pty; prints SERIAL PATH")
    where.add_argument("--serial", metavar="PORT", help="use a real serial port")
    _add_robot_option(p)
    p.add_argument("--baud", type=int, default=57600, help="paced line rate (default 57600)")
    p.add_argument(
        "--api-mode",
        choices=["1", "2", "transparent"],
        default="2",
        help="as for hopper xbee: XBee API mode 1, escaped mode 2, or transparent (COBS)",
    )
    p.add_argument("--frames", choices=["16", "64"], default="16", help="as for hopper xbee")
    p.add_argument("--scenario", default="flat", help="terrain scenario (default flat)")
    p.add_argument("--seed", type=int, default=0, help="random seed (same seed, same run)")
    p.add_argument("--loss", type=float, default=0.0, help="probability a frame is lost")
    p.add_argument(
        "--bitflip", type=float, default=0.0, help="probability a byte has a bit flipped"
    )
    p.add_argument("--latency", type=float, default=0.0, help="air latency, ms")
    p.add_argument(
        "--telemetry-hz",
        type=float,
        default=125.0,
        help="telemetry rate asked of the line (default 125; more saturates it)",
    )
    p.add_argument(
        "--listen",
        metavar="ENDPOINT",
        help="Zenoh endpoint for its Truth (default tcp/127.0.0.1:7448)",
    )
    p.add_argument("--connect", metavar="ENDPOINT", help="also connect to this endpoint")
    p.add_argument("--zenoh-config", metavar="FILE", help="a full Zenoh JSON5 config")

    p = sub.add_parser("router", help="a Zenoh router for stations and tools on other machines")
    p.add_argument(
        "--listen",
        metavar="ENDPOINT",
        action="append",
        help="endpoint to listen on, repeatable (default tcp/127.0.0.1:7446; e.g. "
        "tcp/0.0.0.0:7446 for other machines)",
    )
    p.add_argument(
        "--connect", metavar="ENDPOINT", action="append", help="also connect to this endpoint"
    )
    p.add_argument(
        "--zenoh-config",
        metavar="FILE",
        help="a full Zenoh JSON5 config (e.g. hopper secure init's router.json5); --listen and "
        "--connect override its endpoints",
    )

    p = sub.add_parser("secure", help="TLS certificates, passwords and access-control configs")
    ssub = p.add_subparsers(dest="secure", required=True, metavar="ACTION", parser_class=_Parser)
    e = ssub.add_parser(
        "init",
        help="write a CA, the router's certificate, users and Zenoh configs into DIR",
        description="Write into DIR: ca.pem, router-cert.pem, users.txt (robot, pilot, watcher "
        "with generated passwords), router.json5, robot.json5, pilot.json5, watcher.json5. "
        "Files with secrets are mode 600.",
    )
    e.add_argument("dir", metavar="DIR", help="folder for the files (created if missing)")
    e.add_argument(
        "--host",
        metavar="NAME/IP",
        action="append",
        help="a name or address of the robot host for the router's certificate, repeatable; "
        "the router listens on each IP (default localhost and 127.0.0.1)",
    )
    e.add_argument("--port", type=_port, default=7446, help="the router's TLS port")
    e.add_argument("--force", action="store_true", help="replace an existing setup in DIR")

    p = sub.add_parser("fit-dfphc", help="fit the deadbeat controller to simulated stances")
    p.add_argument("--out", metavar="FILE", help="coefficient file (default: the committed one)")
    p.add_argument("--processes", type=int, help="worker processes (default: one per core)")
    p.add_argument(
        "--rows",
        metavar="FILE.npy",
        help="the simulated stances: read from FILE if it exists (no simulation), else "
        "simulated and saved there",
    )
    p.add_argument(
        "--degree",
        type=int,
        default=5,
        help="polynomial degree (default 5; the thesis' Taylor series are of degree 3)",
    )

    p = sub.add_parser(
        "fit-raibert", help="measure the Raibert baseline's push and stance lookup tables"
    )
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--json", action="store_true", help="print one JSON object")

    # Light: no pymunk until an experiment runs.
    from sim2d.experiments import EXPERIMENTS, add_experiment_arguments, help_line

    p = sub.add_parser("experiment", help="reproduce a thesis figure headless, print JSON")
    esub = p.add_subparsers(dest="experiment", required=True, metavar="NAME", parser_class=_Parser)
    for name in EXPERIMENTS:
        e = esub.add_parser(name, help=help_line(name), description=help_line(name) + ".")
        add_experiment_arguments(e, name)
    return parser


def _install_sigterm_as_interrupt() -> None:
    """SIGTERM ends a process like Ctrl-C, so ``finally`` blocks close Zenoh sessions.

    Only the first stop request interrupts; later ones are ignored by the handler itself.
    Ctrl-C reaches a `hopper demo` child from the terminal and then again as its parent's
    SIGTERM, and a second interrupt inside the first one's cleanup (a lock being restored)
    ends in a traceback. (Switching to SIG_IGN instead would race with a signal already
    pending: "Signal 15 ignored due to race condition".)
    """
    interrupted = False

    def interrupt_once(signum: int, frame: object) -> None:
        nonlocal interrupted
        if not interrupted:
            interrupted = True
            raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, interrupt_once)
    # A shell starts background jobs with SIGINT ignored, and Python keeps that: restore
    # Ctrl-C so `kill -INT` stops a backgrounded `hopper demo` too.
    signal.signal(signal.SIGINT, interrupt_once)


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    _install_sigterm_as_interrupt()
    # Imports per command: `hopper pub` should not pay for viser or pymunk.
    try:
        if args.command == "demo":
            from hopper._demo import run_demo

            return run_demo(args)
        if args.command == "sim":
            from hopper._run import run_sim

            return run_sim(args)
        if args.command == "station":
            from hopper._run import run_station

            return run_station(args)
        if args.command == "bench":
            from hopper._run import run_bench

            return run_bench(args)
        if args.command == "record":
            from flightlog.record import run_record

            return run_record(args)
        if args.command == "replay":
            from flightlog.replay import ReplayOptions, run_replay

            return run_replay(_options(ReplayOptions, args))
        if args.command == "report":
            from flightlog.report import run_report

            return run_report(args)
        if args.command == "xbee":
            from robot_link.radio.adapter import XBeeOptions, run_xbee

            return run_xbee(_options(XBeeOptions, args))
        if args.command == "emulate":
            from sim2d.emulator import EmulateOptions, run_emulate

            return run_emulate(_options(EmulateOptions, args))
        if args.command == "fit-dfphc":
            from sim2d.fit_dfphc import FitDfphcOptions, run_fit_dfphc

            return run_fit_dfphc(_options(FitDfphcOptions, args))
        if args.command == "fit-raibert":
            from hopper._run import run_fit_raibert

            return run_fit_raibert(args)
        if args.command == "experiment":
            from hopper._run import run_experiment

            return run_experiment(args)
        if args.command == "echo":
            from hopper._tools import run_echo

            return run_echo(args)
        if args.command == "router":
            from robot_link.router import RouterOptions, run_router

            listen, connect = tuple(args.listen or ()), tuple(args.connect or ())
            return run_router(
                RouterOptions(listen=listen, connect=connect, zenoh_config=args.zenoh_config)
            )
        if args.command == "secure":
            from robot_link.secure import SecureInitOptions, run_secure

            options = _options(SecureInitOptions, args)
            return run_secure(dataclasses.replace(options, host=tuple(options.host or ()) or None))
        if args.command == "param":
            from hopper._params import run_param

            return run_param(args)
        if args.command == "pub":
            from hopper._tools import run_pub

            return run_pub(args)
    except KeyboardInterrupt:
        return 130
    except SessionError as exc:
        print(f"hopper {args.command}: error: {exc}", file=sys.stderr)
        return 2
    raise AssertionError(args.command)


def _options(cls: type, args: argparse.Namespace):
    """The typed options dataclass ``cls`` of a command, from its parsed flags: library entry
    points take these, never the ``argparse.Namespace``."""
    return cls(**{f.name: getattr(args, f.name) for f in dataclasses.fields(cls)})


if __name__ == "__main__":
    sys.exit(main())
