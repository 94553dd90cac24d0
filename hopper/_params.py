"""``hopper param``: list, get, set, save, load and diff a robot's live parameters.

A parameter file is flat YAML, one ``name: value`` per line (``#`` comments, as ``save``
writes them), readable without a YAML library. Sets need the pilot lease, as ``hopper pub``:
taken when free (``--take``: whoever holds it), released at the end; exit 3 when another
client holds it.
"""

from __future__ import annotations

import argparse
import itertools
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import zenoh

from robot_link import ParamStatus, open_session
from robot_link.lease_link import LeaseClient, pub_name
from robot_link.param_file import (
    ParamFileError,
    diff_lines,
    format_param_file,
    parse_param_file,
)
from robot_link.param_file import fmt as _fmt
from robot_link.params_link import ParamWatch, list_params, set_param

from ._tools import EXIT_BAD_INPUT, _fail, _get_lease, _session_config

__all__ = ["parse_param_file", "run_param"]

WAIT_APPLIED_S = 5.0
"""How long ``set`` and ``load`` wait for a pending change to take effect, s."""
EXIT_REFUSED = 1


def _row(p: dict) -> str:
    changed = "*" if p["value"] != p["default"] else " "
    pending = f"  (pending {_fmt(p['pending'])})" if "pending" in p else ""
    unit = p["unit"] or "-"
    return (
        f"{changed} {p['name']:28s} {_fmt(p['value']):>12s} {unit:10s} "
        f"[{_fmt(p['minimum'])}, {_fmt(p['maximum'])}]  {p['doc']}{pending}"
    )


@dataclass
class _Ctx:
    session: zenoh.Session
    robot: str
    args: argparse.Namespace


def _listing(ctx: _Ctx) -> dict | None:
    listing = list_params(ctx.session, ctx.robot)
    if listing is None:
        _fail(
            "param",
            f"no answer on {ctx.robot}'s params/list: is its robot side running, with an "
            "onboard controller (hopper sim; not --controller reference)?",
            code=1,
        )
    return listing


def _by_name(listing: dict) -> dict[str, dict]:
    return {p["name"]: p for p in listing["params"]}


def _cmd_list(ctx: _Ctx) -> int:
    if (listing := _listing(ctx)) is None:
        return 1
    rows = [
        p
        for p in listing["params"]
        if (ctx.args.group is None or p["group"] == ctx.args.group)
        and (not ctx.args.changed or p["value"] != p["default"])
    ]
    print(f"{ctx.robot}: {len(rows)} parameters (* changed since the robot side started), version "
          f"{listing['version']}")  # fmt: skip
    for p in rows:
        print(_row(p))
    return 0


def _cmd_get(ctx: _Ctx) -> int:
    if (listing := _listing(ctx)) is None:
        return 1
    p = _by_name(listing).get(ctx.args.name)
    if p is None:
        return _fail("param", f"unknown parameter {ctx.args.name!r} (hopper param list)")
    print(_row(p))
    return 0


def _read_file(path: str) -> dict[str, float] | int:
    try:
        return parse_param_file(Path(path).read_text())
    except OSError as exc:
        return _fail("param", f"cannot read {path}: {exc.strerror or exc}")
    except ParamFileError as exc:
        return _fail("param", f"{path}: {exc}")


def _cmd_save(ctx: _Ctx) -> int:
    if (listing := _listing(ctx)) is None:
        return 1
    try:
        Path(ctx.args.file).write_text(format_param_file(listing, ctx.robot))
    except OSError as exc:
        return _fail("param", f"cannot write {ctx.args.file}: {exc.strerror or exc}")
    print(f"wrote {len(listing['params'])} parameters to {ctx.args.file}")
    return 0


def _file_against_robot(
    ctx: _Ctx, verb: str
) -> tuple[dict[str, float], dict[str, dict], list[str]] | int:
    """Read FILE and the robot's values and print what differs (``verb``: "differ", "to
    change"); ``(wanted, current, unknown names)``, or an exit code."""
    wanted = _read_file(ctx.args.file)
    if isinstance(wanted, int):
        return wanted
    if (listing := _listing(ctx)) is None:
        return 1
    current = _by_name(listing)
    lines, unknown = diff_lines(current, wanted)
    print(f"{ctx.args.file} against {ctx.robot}: {len(lines)} {verb}")
    if lines:
        print("\n".join(lines))
    return wanted, current, unknown


def _cmd_diff(ctx: _Ctx) -> int:
    got = _file_against_robot(ctx, "differ")
    if isinstance(got, int):
        return got
    for name in got[2]:
        print(f"  {name}: not a parameter of {ctx.robot}")
    return 0


def _set_all(ctx: _Ctx, changes: dict[str, float]) -> int:
    """Take the lease, send each set, wait for the pending ones; one line per answer."""
    lease = LeaseClient(ctx.session, ctx.robot, name=pub_name("param"))
    watch = ParamWatch(ctx.session, ctx.robot)
    try:
        if (
            code := _get_lease(
                lease, ctx.args.take, command="param", config_file=ctx.args.zenoh_config
            )
        ) is not None:
            return code
        seqs = itertools.count(1)
        worst = 0
        for name, value in changes.items():
            answer = set_param(ctx.session, lease, name, value, seq=next(seqs))
            if answer is None:
                print(f"{name}: no answer from {ctx.robot} in 2 s", file=sys.stderr)
                worst = max(worst, 1)
                continue
            note = f" ({answer.reason})" if answer.reason else ""
            status = answer.status
            if status is ParamStatus.PENDING:
                event = watch.wait_changed(name, WAIT_APPLIED_S)
                if event is None:
                    print(f"{name} = {_fmt(answer.value)}: pending{note}, not in force after "
                          f"{WAIT_APPLIED_S:g} s")  # fmt: skip
                    worst = max(worst, 1)
                    continue
                print(f"{name} = {_fmt(event.new)}: applied at t={event.t:.3f} s{note}")
            elif status is ParamStatus.REFUSED:
                print(f"{name}: refused: {answer.reason}", file=sys.stderr)
                worst = max(worst, EXIT_REFUSED)
            else:
                print(f"{name} = {_fmt(answer.value)}: {status.name.lower()}{note}")
        return worst
    finally:
        watch.close()
        lease.close()


def _cmd_set(ctx: _Ctx) -> int:
    text = ctx.args.value.strip().lower()
    try:
        value = {"true": 1.0, "false": 0.0}.get(text)
        value = float(text) if value is None else value
    except ValueError:
        return _fail("param", f"{ctx.args.value!r} is not a number")
    if not math.isfinite(value):
        return _fail("param", f"{ctx.args.value!r} is not a finite number")
    return _set_all(ctx, {ctx.args.name: value})


def _cmd_load(ctx: _Ctx) -> int:
    got = _file_against_robot(ctx, "to change")
    if isinstance(got, int):
        return got
    wanted, current, unknown = got
    if unknown:
        return _fail("param", f"not parameters of {ctx.robot}: {', '.join(unknown)}")
    changes = {n: v for n, v in wanted.items() if v != current[n]["value"]}
    if ctx.args.dry_run or not changes:
        return 0
    return _set_all(ctx, changes)


ACTIONS = {
    "list": _cmd_list,
    "get": _cmd_get,
    "set": _cmd_set,
    "save": _cmd_save,
    "load": _cmd_load,
    "diff": _cmd_diff,
}


def run_param(args: argparse.Namespace) -> int:
    """``hopper param ACTION ...`` (see ``hopper param --help``)."""
    action = ACTIONS.get(args.action)
    if action is None:
        return _fail("param", f"unknown action {args.action!r}", code=EXIT_BAD_INPUT)
    with open_session(_session_config(args)) as session:
        return action(_Ctx(session, args.robot, args))
