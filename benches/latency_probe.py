"""Out-of-process helpers for ``hopper bench station``, so that their timing is not delayed
by the bench's browser driving (Playwright holds the bench's GIL for long stretches):

- ``python -m benches.latency_probe ENDPOINT [ROBOT]``: a robot-side stand-in subscribed to
  ``hopper/{robot}/cmd/velocity``, printing ``<seq> <Unix time, s>`` per VelocityCommand as
  it arrives;
- ``python -m benches.latency_probe --relay TARGET_PORT``: a byte-counting TCP relay in front
  of the station (one per browser: its bytes, exactly), printing its port, then
  ``bytes_to_client`` whenever a line arrives on stdin.

Both print ``ready`` (the relay: ``ready <port>``) once set up and run until stdin closes.
"""

from __future__ import annotations

import sys
import time

from robot_link import DecodeError, VelocityCommand, decode, open_session, zenoh_config


def probe(endpoint: str, robot: str) -> None:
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


def relay(target_port: int) -> None:
    from groundstation.tls import TlsRelay

    r = TlsRelay("127.0.0.1", 0, target_port, None, None)
    print(f"ready {r.port}", flush=True)
    try:
        for _ in sys.stdin:  # each line asks for the count
            print(r.bytes_to_client, flush=True)
    finally:
        r.close()


def main(argv: list[str]) -> None:
    if argv[0] == "--relay":
        relay(int(argv[1]))
    else:
        probe(argv[0], argv[1] if len(argv) > 1 else "salto")


if __name__ == "__main__":
    main(sys.argv[1:])
