"""A hostile process for the safety tests: it connects to a robot's bus like any peer and
records every sample published under ``hopper/**`` (keys and raw bytes) to a JSON-lines file.
(The lease flood is the bench's: ``python -m benches.safety flood``.)

    python -m tests.adversary sniff --connect EP --seconds S --out FILE

It uses only what any process on the bus has: a Zenoh session (no secret, no test hook).
"""

from __future__ import annotations

import argparse
import json
import sys
import time

from robot_link import open_session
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


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tests.adversary")
    sub = parser.add_subparsers(dest="what", required=True)
    sniff = sub.add_parser("sniff")
    sniff.add_argument("--connect", required=True)
    sniff.add_argument("--seconds", type=float, required=True)
    sniff.add_argument("--out", required=True)
    args = parser.parse_args(argv)
    return _sniff(args)


if __name__ == "__main__":
    sys.exit(main())
