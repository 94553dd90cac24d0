"""The quick benches: the simulator's closed loop against pymunk alone, the codec, and Zenoh
across two sessions against one session (each number beside its same-run floor)."""

from __future__ import annotations

import statistics
import threading
import time
from collections.abc import Callable

import zenoh

from robot_link import RobotState, decode, encode, open_session, zenoh_config
from sim2d import Simulation


def _best_factors(
    runs: dict[str, Callable[[], None]], seconds: float, repeat: int
) -> dict[str, tuple[float, float]]:
    """The best of ``repeat`` timings of each ``run()`` (``seconds`` simulated) as real-time
    factors: (wall clock, this process's CPU time). The best, as timeit takes: on a shared
    machine a slower run measures the neighbours. The runs take turns (each round times every
    run once), so that when the machine's speed changes during the bench (this project's
    virtual machines run at two speeds, 1.5x apart, from minute to minute) each number sees
    both."""
    best = {name: (0.0, 0.0) for name in runs}
    for _ in range(repeat):
        for name, run in runs.items():
            w0, c0 = time.perf_counter(), time.process_time()
            run()
            w1, c1 = time.perf_counter(), time.process_time()
            wall, cpu = best[name]
            best[name] = (max(wall, seconds / (w1 - w0)), max(cpu, seconds / max(c1 - c0, 1e-9)))
    return best


def bench_sim(seconds: float, *, repeat: int = 3) -> dict[str, float]:
    """Real-time factors: the closed loop (physics 2 kHz, the onboard stack's firmware at
    1 kHz reading the simulated sensors, its brain), the truth-fed reference controller, and
    pymunk alone stepping an identical world (the floor), by the wall clock; the closed loop
    and the floor also in CPU time (on one core, whatever else the machine runs), beside the
    same closed loop on the Python physics loop (the baseline of the compiled one), and two
    lower floors in CPU time: the simulator's 2 kHz physics with the controller's commands
    frozen (no 1 kHz tick: the leg model and its pymunk reads and writes) and chipmunk's step
    without pymunk's Python wrapper. ``compiled_loop`` is 1 when the closed loop ran the
    compiled physics loop, 0 when this machine could not build it."""
    from dataclasses import replace

    from pymunk._chipmunk import lib as cp

    from onboard import OnboardController
    from sim2d import SimParams

    def loop(sim):
        sim.step(0.5)  # past the first touchdown
        return lambda: sim.step(seconds)

    onboard = Simulation(seed=0, controller=OnboardController())
    in_python = Simulation(seed=0, controller=OnboardController(), physics_loop="python")
    p = SimParams()
    n = round(seconds / p.dt)
    frozen = Simulation(replace(p, control_every=10**9), seed=0)  # ticks once, at step 0
    bare = Simulation(seed=0)
    bare.step(0.5)
    space, dt = bare.space, p.dt

    def pymunk_alone() -> None:
        for _ in range(n):
            space.step(dt)

    def chipmunk_alone() -> None:
        step, handle = cp.cpSpaceStep, space._space
        for _ in range(n):
            step(handle, dt)

    f = _best_factors(
        {
            "closed_loop": loop(onboard),
            "python_loop": loop(in_python),
            "reference": loop(Simulation(seed=0)),
            "physics": loop(frozen),
            "floor": pymunk_alone,
            "chipmunk": chipmunk_alone,
        },
        seconds,
        repeat,
    )
    closed_loop, python_loop, reference = f["closed_loop"], f["python_loop"], f["reference"]
    physics, floor, chipmunk = f["physics"], f["floor"], f["chipmunk"]
    return {
        "realtime_factor": closed_loop[0],
        "reference_realtime_factor": reference[0],
        "floor_realtime_factor": floor[0],
        "ratio": closed_loop[0] / floor[0],
        "cpu_realtime_factor": closed_loop[1],
        "cpu_floor_realtime_factor": floor[1],
        "python_loop_realtime_factor": python_loop[1],
        "compiled_loop": 1.0 if onboard.physics_loop == "c" else 0.0,
        "physics_realtime_factor": physics[1],
        "chipmunk_realtime_factor": chipmunk[1],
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
    # a VelocityCommand's size with a 20-byte sender name (version 6, type 10)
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
