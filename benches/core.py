"""The quick benches: the simulator's closed loop against pymunk alone, the codec, and Zenoh
across two sessions against one session (each number beside its same-run floor)."""

from __future__ import annotations

import statistics
import threading
import time

import zenoh

from robot_link import RobotState, decode, encode, open_session, zenoh_config
from sim2d import Simulation


def bench_sim(seconds: float) -> dict[str, float]:
    """Real-time factors: the closed loop (physics 2 kHz, the onboard stack's firmware at
    1 kHz reading the simulated sensors, its brain), the truth-fed reference controller, and
    pymunk alone stepping an identical world (the floor)."""
    from robot_link.onboard import OnboardController

    def timed(sim) -> float:
        sim.step(0.5)  # past the first touchdown
        t0 = time.perf_counter()
        sim.step(seconds)
        return seconds / (time.perf_counter() - t0)

    closed_loop = timed(Simulation(seed=0, controller=OnboardController()))
    reference = timed(Simulation(seed=0))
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
        "reference_realtime_factor": reference,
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
    # a VelocityCommand's size with a 20-byte sender name (version 4, type 10)
    payload = b"\x03\x0a" + bytes(33 + 20)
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
