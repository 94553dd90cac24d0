"""A hostile process for the safety tests: it connects to a robot's bus like any peer and
records every sample published under ``hopper/**`` (keys and raw bytes) to a JSON-lines file,
or floods a key.

    python -m tests.adversary sniff --connect EP --seconds S --out FILE
    python -m tests.adversary flood-lease --connect EP --seconds S --rate HZ [--robot R]

It uses only what any process on the bus has: a Zenoh session (no secret, no test hook).
"""

from __future__ import annotations

import argparse
import json
import sys
import time

from robot_link import LeaseAction, LeaseRequest, Topics, encode, open_session
from robot_link.zenoh_link import zenoh_config


def _sniff(args: argparse.Namespace) -> int:
    with open_session(zenoh_config(connect=[args.connect])) as session, open(args.out, "w") as out:
        seen = []

        def keep(sample) -> None:
            seen.append((str(sample.key_expr), sample.payload.to_bytes().hex()))

        sub = session.declare_subscriber("hopper/**", keep)
        print("SNIFFING", flush=True)
        time.sleep(args.seconds)
        sub.undeclare()
        for key, data in list(seen):
            out.write(json.dumps({"key": key, "hex": data}) + "\n")
    print(f"recorded {len(seen)} samples", flush=True)
    return 0


def _flood_lease(args: argparse.Namespace) -> int:
    """Lease requests as fast as ``rate`` allows: acquire queries from made-up clients
    (nobody waits for the replies)."""
    key = Topics(args.robot).cmd_lease
    with open_session(zenoh_config(connect=[args.connect])) as session:
        print("FLOODING", flush=True)
        end = time.monotonic() + args.seconds
        period = 1.0 / args.rate
        n = 0
        start = time.monotonic()
        while time.monotonic() < end:
            req = LeaseRequest(
                seq=n, t_sent=time.time(), action=LeaseAction.ACQUIRE, client=f"flood {n}"
            )
            session.get(key, payload=encode(req), timeout=0.05)
            n += 1
            ahead = start + n * period - time.monotonic()
            if ahead > 0:
                time.sleep(ahead)
    print(f"sent {n} lease requests in {args.seconds:g} s", flush=True)
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tests.adversary")
    sub = parser.add_subparsers(dest="what", required=True)
    sniff = sub.add_parser("sniff")
    sniff.add_argument("--connect", required=True)
    sniff.add_argument("--seconds", type=float, required=True)
    sniff.add_argument("--out", required=True)
    flood = sub.add_parser("flood-lease")
    flood.add_argument("--connect", required=True)
    flood.add_argument("--seconds", type=float, required=True)
    flood.add_argument("--rate", type=float, default=10_000.0)
    flood.add_argument("--robot", default="salto")
    args = parser.parse_args(argv)
    return _sniff(args) if args.what == "sniff" else _flood_lease(args)


if __name__ == "__main__":
    sys.exit(main())
