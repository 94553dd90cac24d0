"""``hopper bench params``: a live parameter's set, answered and applied, against the link's
own command round trip in the same run (docs/parameters.md).

Against ``hopper sim`` on loopback: ``answer`` is ParamSet query -> ParamAnswer (the robot
side answers from its control loop, at most one tick later); ``applied`` is the set to the
ParamChanged event, hopping (it waits for the next flight phase: up to a stance, ~70 ms) and
standing (in force at once). The baseline, ``heartbeat``, is the same client's lease
heartbeat query -> LeaseGrant, the link's command round trip through the same inbox.
"""

from __future__ import annotations

import statistics
import time

from benches.safety import _loopback_sim, _wait_alive
from robot_link import LeaseAction, ModeRequest, open_session, operator_side_config
from robot_link.lease_link import LeaseClient
from robot_link.params_link import ParamWatch, set_param

SETS = 60
"""Sets per condition (alternating two values, so that each one changes something)."""
PAUSE_S = 0.05
"""Between two sets, s."""


def _quantiles(prefix: str, ms: list[float], asked: int) -> dict[str, float]:
    if len(ms) < 2:
        return {f"{prefix}_missing": float(asked - len(ms))}
    q = statistics.quantiles(ms, n=100, method="inclusive")
    return {
        f"{prefix}_p50_ms": statistics.median(ms),
        f"{prefix}_p95_ms": q[94],
        f"{prefix}_missing": float(asked - len(ms)),
    }


def _sets(session, lease: LeaseClient, watch: ParamWatch, seq0: int) -> tuple[list, list]:
    answers, applied = [], []
    for i in range(SETS):
        value = 0.25 if i % 2 == 0 else 0.5
        watch.events.clear()
        t0 = time.perf_counter()
        answer = set_param(session, lease, "shove.k_e", value, seq=seq0 + i)
        if answer is not None:
            answers.append((time.perf_counter() - t0) * 1000.0)
            if watch.wait_changed("shove.k_e", 2.0) is not None:
                applied.append((time.perf_counter() - t0) * 1000.0)
        time.sleep(PAUSE_S)
    return answers, applied


def _heartbeats(lease: LeaseClient) -> list[float]:
    ms = []
    for _ in range(SETS):
        t0 = time.perf_counter()
        if lease.ask(LeaseAction.HEARTBEAT, 1.0) is not None:
            ms.append((time.perf_counter() - t0) * 1000.0)
        time.sleep(PAUSE_S)
    return ms


def bench_params() -> dict[str, float]:
    """The figures (ms), hopping and standing, beside the heartbeat round trip."""
    from groundstation import RobotLink  # the station's own mode path

    out: dict[str, float] = {}
    with _loopback_sim() as ep, open_session(operator_side_config(connect=ep)) as s:
        _wait_alive(s)
        lease = LeaseClient(s, "salto", name="bench params")
        watch = ParamWatch(s, "salto")
        link = RobotLink(s, "salto")
        try:
            if lease.acquire() is None or not lease.held:
                raise RuntimeError("no lease from hopper sim")
            out |= _quantiles("heartbeat", _heartbeats(lease), SETS)
            answers, applied = _sets(s, lease, watch, 1)
            out |= _quantiles("hopping_answer", answers, SETS)
            out |= _quantiles("hopping_applied", applied, SETS)
            link.send_mode(ModeRequest.STAND, signer=lease.sign, **lease.credentials())
            time.sleep(1.5)  # standing
            answers, applied = _sets(s, lease, watch, 1 + SETS)
            out |= _quantiles("standing_answer", answers, SETS)
            out |= _quantiles("standing_applied", applied, SETS)
        finally:
            link.close()
            watch.close()
            lease.close()
    return out
