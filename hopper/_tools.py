"""``hopper echo`` and ``hopper pub``: the topic tools, like ``ros2 topic echo/pub``."""

from __future__ import annotations

import argparse
import itertools
import json
import math
import queue
import sys
import time
from typing import Any

import zenoh

from robot_link import (
    DecodeError,
    MessageError,
    decode,
    encode,
    from_json_dict,
    message_type_for_key,
    open_session,
    operator_side_config,
    to_json_dict,
)

EXIT_BAD_INPUT = 2


def _session_config(args: argparse.Namespace) -> zenoh.Config:
    return operator_side_config(connect=args.connect, config_file=args.zenoh_config)


def _fail(message: str, code: int = EXIT_BAD_INPUT) -> int:
    print(f"hopper: error: {message}", file=sys.stderr, flush=True)
    return code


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
        return _fail("--count must be at least 1")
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
    if args.count is not None and received < args.count:
        return _fail(
            f"timeout: {received} of {args.count} messages on {args.key} in {args.timeout} s"
            + ("" if received else " (is the robot side running? try `hopper demo`)"),
            code=1,
        )
    if args.count is None and received == 0:
        return _fail(f"timeout: nothing on {args.key} in {args.timeout} s", code=1)
    return 0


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
    return _fail(f"timeout: no answer from {args.key} in {timeout} s", code=1)


def _reject_constant(name: str) -> float:
    raise ValueError(f"{name} is not a finite number")


def parse_message(key: str, text: str, seq: int) -> Any:
    """Build the message for ``key`` from JSON text; seq and send time filled when absent.

    Raises :class:`MessageError` with a message that names what is wrong.
    """
    cls = message_type_for_key(key)
    try:
        data = json.loads(text, parse_constant=_reject_constant)
    except ValueError as exc:
        raise MessageError(f"not valid JSON: {exc}") from None
    if not isinstance(data, dict):
        raise MessageError(f"expected a JSON object of {cls.__name__} fields")
    if "seq" not in data:
        data["seq"] = seq
    if "t_sent" in _field_names(cls) and "t_sent" not in data:
        data["t_sent"] = time.time()
    return from_json_dict(cls, data)


def _field_names(cls: type) -> set[str]:
    return set(getattr(cls, "__dataclass_fields__", {}))


def run_pub(args: argparse.Namespace) -> int:
    """Publish the message built from ``args.json`` once, or at ``--rate`` for ``--duration``."""
    if args.rate is not None and not (math.isfinite(args.rate) and args.rate > 0):
        return _fail("--rate must be a positive number of Hz")
    if args.duration is not None and args.rate is None:
        return _fail("--duration needs --rate")
    try:
        msg = parse_message(args.key, args.json, seq=1)  # validate before connecting
    except MessageError as exc:
        return _fail(str(exc))
    with open_session(_session_config(args)) as session:
        pub = session.declare_publisher(args.key)
        deadline = time.monotonic() + 3.0
        while not pub.matching_status.matching and time.monotonic() < deadline:
            time.sleep(0.01)
        if not pub.matching_status.matching:
            print(f"hopper pub: warning: no subscriber for {args.key} (yet)", file=sys.stderr)
        if args.rate is None:
            pub.put(encode(msg))
            if "cmd/velocity" in args.key:
                print(
                    "hopper pub: note: the robot hops in place 0.3 s after the last velocity "
                    "command; use --rate 20 to keep it moving",
                    file=sys.stderr,
                )
            time.sleep(0.1)  # let the put leave before the session closes
            return 0
        period = 1.0 / args.rate
        end = math.inf if args.duration is None else time.monotonic() + args.duration
        start = time.monotonic()
        for n in itertools.count():
            now = time.monotonic()
            if now >= end:
                break
            pub.put(encode(parse_message(args.key, args.json, seq=n + 1)))
            time.sleep(max(0.0, start + (n + 1) * period - time.monotonic()))
        time.sleep(0.05)
    return 0
