"""``hopper sim`` and ``hopper station``: the two halves, each with its own Zenoh session."""

from __future__ import annotations

import argparse
import sys

from robot_link import open_session, operator_side_config, robot_side_config


def run_sim(args: argparse.Namespace) -> int:
    """Run the simulated robot until Ctrl-C or SIGTERM."""
    # The simulation thread is busy pure Python: switch the GIL more often so Zenoh's
    # receive threads are not held up (../shared/notes/library_facts.md).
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


def run_station(args: argparse.Namespace) -> int:
    """Serve the ground station page until Ctrl-C or SIGTERM."""
    from groundstation import GroundStation

    cfg = operator_side_config(connect=args.connect, config_file=args.zenoh_config)
    with open_session(cfg) as session:
        station = GroundStation(session, robot=args.robot, host=args.host, port=args.port)
        try:
            print(f"Ground station: {station.url}", flush=True)
            station.run()
        finally:
            station.close()
    return 0
