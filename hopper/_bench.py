"""``hopper bench``: speed numbers against a baseline measured in the same run.

* ``sim``: the headless closed loop (physics 2 kHz, firmware 1 kHz with sensors and the
  controller) vs pymunk stepping the same world alone (the floor), as multiples of real time
  on one core, and their ratio;
* codec: encode + decode of one RobotState;
* Zenoh: command latency between two sessions over loopback TCP (the station -> robot path)
  vs the same put delivered within one session (the Zenoh floor).
"""

from __future__ import annotations

import argparse
import json
import statistics
import threading
import time

import zenoh

from robot_link import RobotState, decode, encode, open_session, zenoh_config
from sim2d import Simulation


def bench_sim(seconds: float) -> dict[str, float]:
    """Real-time factors: the closed loop, and pymunk alone on an identical world."""
    sim = Simulation(seed=0)
    sim.step(0.5)  # past the first touchdown
    t0 = time.perf_counter()
    sim.step(seconds)
    closed_loop = seconds / (time.perf_counter() - t0)

    bare = Simulation(seed=0)
    bare.step(0.5)
    dt = bare.params.dt
    n = round(seconds / dt)
    t0 = time.perf_counter()
    for _ in range(n):
        bare.space.step(dt)
    physics_only = seconds / (time.perf_counter() - t0)
    return {
        "realtime_factor": closed_loop,
        "floor_realtime_factor": physics_only,
        "ratio": closed_loop / physics_only,
    }


def bench_codec(n: int = 20000) -> dict[str, float]:
    msg = RobotState(seq=1, t=1.0, x=0.1, z=0.5, pitch=0.01, vx=0.5, vz=-1.0, leg_length=0.2)
    t0 = time.perf_counter()
    for _ in range(n):
        decode(encode(msg))
    return {"codec_state_round_trip_us": (time.perf_counter() - t0) / n * 1e6}


def _latencies(pub_session: zenoh.Session, sub_session: zenoh.Session, n: int) -> list[float]:
    """One-way put -> callback latency, µs, both ends timed on this process's clock."""
    got = threading.Event()
    arrival = [0.0]

    def on_sample(_: zenoh.Sample) -> None:
        arrival[0] = time.perf_counter()
        got.set()

    key = "hopper/bench/cmd/velocity"
    sub = sub_session.declare_subscriber(key, on_sample)
    pub = pub_session.declare_publisher(key)
    deadline = time.monotonic() + 3.0
    while not pub.matching_status.matching and time.monotonic() < deadline:
        time.sleep(0.01)
    payload = b"\x01\x0a" + bytes(28)  # a VelocityCommand's size
    out = []
    for _ in range(n):
        got.clear()
        sent = time.perf_counter()
        pub.put(payload)
        if got.wait(1.0):
            out.append((arrival[0] - sent) * 1e6)
        time.sleep(0.001)
    sub.undeclare()
    pub.undeclare()
    return out


def bench_zenoh(n: int = 500, port: int = 7499) -> dict[str, float]:
    endpoint = f"tcp/127.0.0.1:{port}"
    with (
        open_session(zenoh_config(listen=[endpoint])) as robot,
        open_session(zenoh_config(connect=[endpoint])) as station,
    ):
        time.sleep(0.5)
        across = _latencies(station, robot, n)
        within = _latencies(robot, robot, n)
    if not across or not within:
        raise RuntimeError("no sample delivered: is the bench port in use?")
    return {
        "zenoh_cmd_latency_p50_us": statistics.median(across),
        "zenoh_cmd_latency_p99_us": statistics.quantiles(across, n=100)[98],
        "zenoh_same_session_p50_us": statistics.median(within),
    }


def run_bench(args: argparse.Namespace) -> int:
    results: dict[str, float] = {}
    if args.what in ("all", "sim"):
        results |= bench_sim(args.seconds)
    if args.what in ("all", "codec"):
        results |= bench_codec()
    if args.what in ("all", "zenoh"):
        results |= bench_zenoh(port=args.port)
    if args.json:
        print(json.dumps({k: round(v, 2) for k, v in results.items()}))
    else:
        for key, value in results.items():
            print(f"{key:32s} {value:10.1f}")
    return 0
