"""``hopper echo`` and ``hopper pub``: the topic tools, like ``ros2 topic echo/pub``."""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import itertools
import json
import math
import queue
import sys
import time
from typing import Any

import zenoh

from robot_link import (
    Ack,
    Answered,
    DecodeError,
    FootholdPlan,
    LeaseGrant,
    LeaseRequest,
    MessageError,
    ModeCommand,
    ModeRequest,
    RobotState,
    VelocityCommand,
    decode,
    encode,
    from_json_dict,
    message_type_for_key,
    open_session,
    operator_side_config,
    to_json_dict,
)
from robot_link.lease_link import LeaseClient, pub_name
from robot_link.robot_side.supervisor import SafetyParams
from robot_link.secure import acl_refusal
from robot_link.topics import robot_of_key
from robot_link.zenoh_link import MODE_QOS

EXIT_BAD_INPUT = 2


def _session_config(args: argparse.Namespace) -> zenoh.Config:
    return operator_side_config(connect=args.connect, config_file=args.zenoh_config)


def _fail(command: str, message: str, code: int = EXIT_BAD_INPUT) -> int:
    print(f"hopper {command}: error: {message}", file=sys.stderr, flush=True)
    return code


def check_echo_key(key: str) -> None:
    """Raise :class:`MessageError` unless KEY can carry hopper messages: a known
    ``hopper/ROBOT/TOPIC`` (or ``.../info``), or a key expression with wildcards under
    ``hopper/``."""
    if key.endswith("/info") and key.count("/") == 2 and key.startswith("hopper/"):
        return
    if "*" in key:
        if not (key.startswith("hopper/") or key in ("**", "hopper/**")):
            raise MessageError(f"{key!r} matches no hopper key (they start with hopper/)")
        return
    message_type_for_key(key)


def _format_line(msg: Any, as_json: bool) -> str:
    fields = to_json_dict(msg)
    if as_json:
        return json.dumps(fields, separators=(", ", ": "))
    shown = " ".join(
        f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in fields.items()
    )
    return f"{type(msg).__name__} {shown}"


def run_echo(args: argparse.Namespace) -> int:
    """Subscribe to ``args.key`` and print each decoded message on its own line."""
    if args.count is not None and args.count < 1:
        return _fail("echo", "--count must be at least 1")
    try:
        check_echo_key(args.key)
    except MessageError as exc:
        return _fail("echo", str(exc))
    if args.key.endswith("/info"):
        return _echo_info(args)
    samples: queue.SimpleQueue[tuple[str, bytes]] = queue.SimpleQueue()
    received = 0
    bad = 0
    deadline = math.inf if args.timeout is None else time.monotonic() + args.timeout
    with open_session(_session_config(args)) as session:
        sub = session.declare_subscriber(
            args.key, lambda s: samples.put((str(s.key_expr), s.payload.to_bytes()))
        )
        try:
            while args.count is None or received < args.count:
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    break
                try:
                    key, payload = samples.get(timeout=min(remaining, 0.5))
                except queue.Empty:
                    continue
                try:
                    msg = decode(payload)
                except DecodeError as exc:
                    bad += 1
                    print(f"hopper echo: undecodable message on {key}: {exc}", file=sys.stderr)
                    continue
                print(_format_line(msg, args.json), flush=True)
                received += 1
        finally:
            sub.undeclare()
        hint = "" if received else _silence_hint(session, args.key)
    if args.count is not None and received < args.count:
        return _fail(
            "echo",
            f"timeout: {received} of {args.count} messages on {args.key} in {args.timeout} s"
            + hint,
            code=1,
        )
    if args.count is None and received == 0:
        return _fail("echo", f"timeout: nothing on {args.key} in {args.timeout} s{hint}", code=1)
    return 0


_QUIET_KEYS = {
    "ack": "it answers commands and lease requests there, and none was sent",
    "hop": "it sends one at each touchdown: is it hopping?",
    "link": "only a robot side behind a radio (`hopper xbee`) sends link statistics",
    "params/event": "it sends one when a parameter changes",
    "cmd": "commands come from stations and `hopper pub`, not from the robot side",
}
"""Keys a live robot side may rightly leave silent, and why (``hopper echo``'s hint)."""


def _robots_up(session: zenoh.Session, robot: str) -> list[str]:
    return sorted(
        str(r.ok.key_expr).split("/")[1]
        for r in session.liveliness().get(f"hopper/{robot}/alive", timeout=0.5)
        if r.ok is not None
    )


def _silence_hint(session: zenoh.Session, key: str) -> str:
    """Why nothing may have arrived: no robot side at all, none of that name (then the ones
    that are up, and the key for the first of them), or one that is up and rightly silent on
    this key, or up but silent."""
    parts = key.split("/")
    robot = parts[1] if len(parts) > 1 and parts[0] == "hopper" and parts[1] else "*"
    names = _robots_up(session, robot)
    if not names:
        others = _robots_up(session, "*") if robot != "*" else []
        if others:
            instead = "/".join(["hopper", others[0], *parts[2:]])
            return (
                f" (no robot side named {robot!r} is up; up: {', '.join(others)}: "
                f"e.g. hopper echo {instead})"
            )
        return " (no robot side is up: start one, e.g. `hopper demo` or `hopper sim`)"
    leaf = "/".join(parts[2:])
    why = _QUIET_KEYS.get(leaf) or _QUIET_KEYS.get(parts[2] if len(parts) > 2 else "")
    if why:
        return f" (robot side {', '.join(names)} is up; {why})"
    return f" (robot side {', '.join(names)} is up but sent nothing on this key: check its output)"


def _echo_info(args: argparse.Namespace) -> int:
    timeout = 5.0 if args.timeout is None else args.timeout
    with open_session(_session_config(args)) as session:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            for reply in session.get(args.key, timeout=max(0.1, deadline - time.monotonic())):
                if reply.ok is not None:
                    text = reply.ok.payload.to_bytes().decode()
                    print(text if args.json else json.dumps(json.loads(text), indent=2))
                    return 0
            time.sleep(0.2)  # not connected yet, or no queryable yet
    return _fail("echo", f"timeout: no answer from {args.key} in {timeout} s", code=1)


def _reject_constant(name: str) -> float:
    raise ValueError(f"{name} is not a finite number")


def parse_message(key: str, text: str, seq: int, defaults: dict[str, Any] | None = None) -> Any:
    """Build the message for ``key`` from JSON text; seq and send time filled when absent, and
    the fields of ``defaults`` the JSON does not give (e.g. the lease token and the sender).

    Raises :class:`MessageError` with a message that names what is wrong.
    """
    cls = message_type_for_key(key)
    data = _json_object(text, cls)
    if "seq" not in data:
        data["seq"] = seq
    if "t_sent" in _field_names(cls) and "t_sent" not in data:
        data["t_sent"] = time.time()
    for name, value in (defaults or {}).items():
        if name in _field_names(cls):
            data.setdefault(name, value)
    return from_json_dict(cls, data)


def _json_object(text: str, cls: type) -> dict[str, Any]:
    try:
        data = json.loads(text, parse_constant=_reject_constant)
    except ValueError as exc:
        raise MessageError(f"not valid JSON: {exc}") from None
    if not isinstance(data, dict):
        raise MessageError(f"expected a JSON object of {cls.__name__} fields")
    return data


def _field_names(cls: type) -> set[str]:
    return set(getattr(cls, "__dataclass_fields__", {}))


EXIT_PILOTED = 3
"""``hopper pub``: another client holds the robot's pilot lease (use --take)."""
EXIT_CONTROL_TAKEN = 4
"""``hopper pub --rate``: the lease was taken over (or lost) while it ran."""
LEASE_WAIT_S = 2.0
"""How long ``hopper pub`` waits for the robot's answer to its lease request, s."""


def _needs_lease(msg: Any) -> bool:
    """Velocity, foothold and mode commands need the pilot lease; E-stop does not."""
    if isinstance(msg, ModeCommand):
        return msg.mode is not ModeRequest.ESTOP
    return isinstance(msg, VelocityCommand | FootholdPlan)


def _get_lease(
    lease: LeaseClient, take: bool, *, command: str = "pub", config_file: str | None = None
) -> int | None:
    """Acquire (or with ``take``, take over) the lease; an exit code if that failed.
    ``config_file``: the Zenoh config of the session (its user names the access rights)."""
    ack = lease.take(LEASE_WAIT_S) if take else lease.acquire(LEASE_WAIT_S)
    if ack is None:
        key = lease.topics.cmd_lease
        why = acl_refusal(config_file, key, "query") or "is the robot side running?"
        return _fail(
            command,
            f"no answer to the lease request on {key} in {LEASE_WAIT_S:g} s ({why})",
            code=1,
        )
    if not ack.accepted:
        deadline = time.monotonic() + 1.0  # LeaseState comes at 2 Hz: it says since when
        while (lease.state is None or not lease.state.holder) and time.monotonic() < deadline:
            time.sleep(0.02)
        who = lease.holder_text() if lease.state and lease.state.holder else ack.reason
        return _fail(
            command, f"{lease.robot} is {who}: use --take to take control", code=EXIT_PILOTED
        )
    if ack.reason.startswith("control taken from"):
        print(f"hopper {command}: {ack.reason}", file=sys.stderr, flush=True)
    return None


def run_pub(args: argparse.Namespace) -> int:
    """Publish the message built from ``args.json`` once, or at ``--rate`` for ``--duration``.

    Commands that need the pilot lease (all but E-stop) take it first when it is free (with
    ``--take`` whoever holds it) and release it at the end; a lease held by another client is
    exit 3, a lease taken over during ``--rate`` exit 4."""
    if args.rate is not None and not (math.isfinite(args.rate) and args.rate > 0):
        return _fail("pub", "--rate must be a positive number of Hz")
    if args.duration is not None and args.rate is None:
        return _fail("pub", "--duration needs --rate")
    name = pub_name()
    try:
        msg = parse_message(args.key, args.json, seq=1)  # validate before connecting
        given = _json_object(args.json, type(msg))
    except MessageError as exc:
        return _fail("pub", str(exc))
    robot = robot_of_key(args.key)
    with open_session(_session_config(args)) as session:
        lease = None
        if _needs_lease(msg) and "lease" not in given:  # a token given in the JSON goes as is
            lease = LeaseClient(session, robot, name=name)
        try:
            got = _get_lease(lease, args.take, config_file=args.zenoh_config) if lease else None
            if got is not None:
                return got
            return _publish(session, args, lease, name)
        finally:
            if lease is not None:
                lease.close()  # releases the lease if it still holds it


def _publish(
    session: zenoh.Session, args: argparse.Namespace, lease: LeaseClient | None, name: str
) -> int:
    defaults: dict[str, Any] = {"sender": name, "client": name, "name": name}
    if lease is not None:
        defaults |= lease.credentials()
        defaults["client"] = lease.client_id
    msg = parse_message(args.key, args.json, seq=1, defaults=defaults)
    if isinstance(msg, VelocityCommand):
        _warn_clamps(session, args.key, msg)
    if (
        isinstance(msg, ModeCommand)
        and msg.mode is ModeRequest.CLEAR_ESTOP
        and "estop_epoch" not in _json_object(args.json, ModeCommand)
    ):
        epoch = _estop_epoch(session, args.key)
        if epoch is None:
            return _fail(
                "pub",
                f"no RobotState on {_robot_key(args.key, 'state')} in {ACK_WAIT_S:g} s: a clear "
                'names the E-stop latch it clears (give it: {"mode": "clear_estop", '
                '"estop_epoch": N})',
                code=1,
            )
        defaults["estop_epoch"] = epoch
        msg = parse_message(args.key, args.json, seq=1, defaults=defaults)
    if isinstance(msg, LeaseRequest):
        return _query_and_print_grant(session, args.key, msg)
    sign = lease.sign if lease is not None else (lambda m: m)
    msg = sign(msg)
    key = args.key
    if isinstance(msg, ModeCommand) and msg.mode is ModeRequest.ESTOP:
        key = _robot_key(key, "cmd/estop")  # the E-stop key, open to watchers too
    pub = session.declare_publisher(key, **MODE_QOS if isinstance(msg, ModeCommand) else {})
    deadline = time.monotonic() + 3.0
    while not pub.matching_status.matching and time.monotonic() < deadline:
        time.sleep(0.01)
    if not pub.matching_status.matching:
        print(f"hopper pub: warning: no subscriber for {key} (yet)", file=sys.stderr)
    if args.rate is None:
        if isinstance(msg, ModeCommand):
            return _put_and_print_ack(session, pub, args.key, msg, config_file=args.zenoh_config)
        pub.put(encode(msg))
        if isinstance(msg, VelocityCommand):
            print(
                "hopper pub: note: the robot hops in place 0.3 s after the last velocity "
                "command; use --rate 20 to keep it moving",
                file=sys.stderr,
            )
            time.sleep(0.3)  # keep the lease while the command is in force
        time.sleep(0.1)  # let the put leave before the session closes
        return 0
    period = 1.0 / args.rate
    end = math.inf if args.duration is None else time.monotonic() + args.duration
    start = time.monotonic()
    for n in itertools.count():
        if lease is not None and not lease.held:
            return _fail("pub", lease.lost or "lease lost", code=EXIT_CONTROL_TAKEN)
        now = time.monotonic()
        if now >= end:
            break
        pub.put(encode(sign(parse_message(args.key, args.json, seq=n + 1, defaults=defaults))))
        time.sleep(max(0.0, start + (n + 1) * period - time.monotonic()))
    time.sleep(0.05)
    return 0


ACK_WAIT_S = 2.0
"""How long ``hopper pub`` waits for the robot's Ack of a mode command, s."""
ESTOP_WAIT_S = 10.0
"""How long ``hopper pub`` keeps re-sending an unacknowledged E-stop, s."""
ESTOP_RESEND_S = 0.2
"""An unacknowledged E-stop goes out again this often, s."""


def _estop_epoch(session: zenoh.Session, key: str) -> int | None:
    """The E-stop epoch in the robot's newest RobotState (None if none came in time)."""
    states: queue.SimpleQueue[bytes] = queue.SimpleQueue()
    sub = session.declare_subscriber(
        _robot_key(key, "state"), lambda s: states.put(s.payload.to_bytes())
    )
    deadline = time.monotonic() + ACK_WAIT_S
    try:
        while (remaining := deadline - time.monotonic()) > 0:
            try:
                return decode(states.get(timeout=remaining), RobotState).estop_epoch
            except queue.Empty:
                return None
            except DecodeError:
                continue
        return None
    finally:
        sub.undeclare()


def _robot_key(key: str, suffix: str) -> str:
    """``hopper/ROBOT/SUFFIX`` for the robot of KEY (``hopper/ROBOT/...``)."""
    return "/".join(key.split("/")[:2] + [suffix])


def _query_and_print_grant(session: zenoh.Session, key: str, msg: LeaseRequest) -> int:
    """Ask the robot's lease desk (a query) and print its answer, the key left out: exit 0
    if accepted, 1 if refused or unanswered."""
    what = f"lease {msg.action.name.lower()}"
    for reply in session.get(key, payload=encode(msg), timeout=ACK_WAIT_S):
        if reply.ok is None:
            continue
        try:
            grant = decode(reply.ok.payload.to_bytes(), LeaseGrant)
        except DecodeError:
            continue
        verdict = "accepted" if grant.accepted else "refused"
        reason = f" ({grant.reason})" if grant.reason else ""
        print(f"Grant: {what} {verdict}, token {grant.lease}{reason}", flush=True)
        return 0 if grant.accepted else 1
    return _fail("pub", f"no answer to the {what} in {ACK_WAIT_S:g} s (is it running?)", code=1)


def _put_and_print_ack(
    session: zenoh.Session,
    pub: zenoh.Publisher,
    key: str,
    msg: ModeCommand,
    *,
    config_file: str | None = None,
) -> int:
    """Send a mode command and print the robot's answer: exit 0 if accepted, 1 if refused or
    unanswered (the command may still have arrived: the robot side may be down)."""
    acks: queue.SimpleQueue[bytes] = queue.SimpleQueue()
    sub = session.declare_subscriber(
        _robot_key(key, "ack"), lambda s: acks.put(s.payload.to_bytes())
    )
    answers, whom, what = Answered.MODE, msg.sender, msg.mode.name.lower()
    # An E-stop goes out again every ESTOP_RESEND_S until the robot acknowledges one (a put
    # can be lost while a session re-opens through a router); other commands go once.
    estop = isinstance(msg, ModeCommand) and msg.mode is ModeRequest.ESTOP
    wait_s = ESTOP_WAIT_S if estop else ACK_WAIT_S
    sent = {msg.seq}
    try:
        pub.put(encode(msg))
        deadline = time.monotonic() + wait_s
        next_send = time.monotonic() + ESTOP_RESEND_S
        while (remaining := deadline - time.monotonic()) > 0:
            if estop and time.monotonic() >= next_send:
                msg = dataclasses.replace(msg, seq=msg.seq + 1, t_sent=time.time())
                pub.put(encode(msg))
                sent.add(msg.seq)
                next_send = time.monotonic() + ESTOP_RESEND_S
            try:
                wait = min(remaining, ESTOP_RESEND_S) if estop else remaining
                ack = decode(acks.get(timeout=wait))
            except queue.Empty:
                continue
            except DecodeError:
                continue
            if (
                isinstance(ack, Ack)
                and ack.command_seq in sent
                and ack.answers is answers
                and ack.client == whom
            ):
                if estop and len(sent) > 1:
                    print(f"hopper pub: e-stop sent {len(sent)} times", file=sys.stderr)
                verdict = "accepted" if ack.accepted else "refused"
                reason = f" ({ack.reason})" if ack.reason else ""
                print(
                    f"Ack: {what} {verdict}, mode {ack.mode.name.lower()}{reason}",
                    flush=True,
                )
                return 0 if ack.accepted else 1
    finally:
        sub.undeclare()
    tries = f" ({len(sent)} sent)" if estop else ""
    why = acl_refusal(config_file, str(pub.key_expr), "put") or "is it running?"
    return _fail("pub", f"no Ack from the robot in {wait_s:g} s{tries} ({why})", code=1)


def _robot_limits(session: zenoh.Session, key: str) -> dict[str, float]:
    """The robot's command limits from its ``info`` (the defaults if it does not answer)."""
    limits = {"vx_max": SafetyParams.vx_max, "vz_min": SafetyParams.vz_min}
    limits["vz_max"] = SafetyParams.vz_max
    for reply in session.get(_robot_key(key, "info"), timeout=1.0):
        if reply.ok is not None:
            with contextlib.suppress(ValueError, KeyError, TypeError):  # an odd info: defaults
                limits |= json.loads(reply.ok.payload.to_bytes())["limits"]
            break
    return limits


def _warn_clamps(session: zenoh.Session, key: str, msg: VelocityCommand) -> None:
    """Say which values the robot will clamp to its limits (it clamps, and reports it)."""
    lim = _robot_limits(session, key)
    vx = min(max(msg.vx, -lim["vx_max"]), lim["vx_max"])
    vz = min(max(msg.vz, lim["vz_min"]), lim["vz_max"])
    for name, value, kept, allowed in (
        ("vx", msg.vx, vx, f"|vx| <= {lim['vx_max']:g} m/s"),
        ("vz", msg.vz, vz, f"{lim['vz_min']:g} <= vz <= {lim['vz_max']:g} m/s"),
    ):
        if kept != value:
            print(
                f"hopper pub: warning: {name} {value:g} m/s is outside the robot's limits "
                f"({allowed}): it will be clamped to {kept:g} m/s",
                file=sys.stderr,
                flush=True,
            )
