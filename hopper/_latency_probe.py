"""A robot-side stand-in for ``hopper bench station``: its own process subscribed to
``hopper/{robot}/cmd/velocity``, printing ``<seq> <Unix time, s>`` per VelocityCommand as it
arrives. In its own process so that the arrival times are not delayed by the bench's
browser driving (Playwright holds the bench's GIL for long stretches).

``python -m hopper._latency_probe ENDPOINT [ROBOT]``; prints ``ready`` once subscribed and
runs until stdin closes.
"""

from __future__ import annotations

import sys
import time

from robot_link import DecodeError, VelocityCommand, decode, open_session, zenoh_config


def main(argv: list[str]) -> None:
    endpoint, robot = argv[0], (argv[1] if len(argv) > 1 else "salto")

    def on_sample(sample) -> None:
        t = time.time()
        try:
            seq = decode(sample.payload.to_bytes(), VelocityCommand).seq
        except DecodeError as exc:
            print(f"bad {exc}", flush=True)
            return
        print(f"{seq} {t:.6f}", flush=True)

    with open_session(zenoh_config(connect=[endpoint])) as session:
        sub = session.declare_subscriber(f"hopper/{robot}/cmd/velocity", on_sample)
        print("ready", flush=True)
        sys.stdin.read()  # until the bench closes our stdin
        sub.undeclare()


if __name__ == "__main__":
    main(sys.argv[1:])
