"""``hopper report FILE``: a flight log's review as one self-contained, offline HTML page.

Two halves. The pure one, :func:`review`, turns a log's messages into numbers: a summary
dict, one row per hop and a list of events (falls, E-stops, mode changes, link losses), each
number defined in :data:`SUMMARY_DEFINITIONS` (the page prints those definitions beside the
numbers). The other, :func:`render_html` / :func:`write_report`, draws the plots with
matplotlib (Agg figures saved as SVG, text as paths, so no font or file is needed) and writes
them inline with inline CSS: the page loads nothing, not even from the disk.

Times on every plot are log time (receive time) in seconds from the first message of the log.
Per-hop numbers describe a touchdown and the stance and flight that led to it, as
``HopEvent`` does (its ``vx_lo``/``vz_lo`` are the liftoff velocity of that flight).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from flightlog._report_page import render_html
from flightlog._review import (
    GAP_S,
    SUMMARY_DEFINITIONS,
    Flight,
    LogRecord,
    ReportError,
    Review,
    read_messages,
    review,
)

__all__ = [
    "GAP_S",
    "SUMMARY_DEFINITIONS",
    "Flight",
    "LogRecord",
    "ReportError",
    "Review",
    "read_messages",
    "render_html",
    "review",
    "run_report",
    "write_report",
]


def write_report(path: str | Path, out: str | Path | None = None) -> tuple[Path, Review]:
    """Read the log at ``path``, write its page to ``out`` (default: ``path`` with .html)."""
    path = Path(path)
    out = Path(out) if out is not None else path.with_suffix(".html")
    if not out.parent.is_dir():  # said before the work of reading and drawing
        raise ReportError(f"cannot write {out}: no folder {out.parent}")
    if out.is_dir():
        raise ReportError(f"cannot write {out}: it is a directory")
    messages, cut_short = read_messages(path)
    rv = review(messages)
    page = render_html(rv, title=path.name, cut_short=cut_short)
    try:
        out.write_text(page, encoding="utf-8")
    except OSError as exc:
        raise ReportError(f"cannot write {out}: {exc.strerror or exc}") from None
    if cut_short:
        print(f"hopper report: warning: {path} ends early ({cut_short})", file=sys.stderr)
    return out, rv


def _run_compare(files: list[str], out: str | None, align: str) -> int:
    from flightlog.compare import write_compare

    first = Path(files[0])
    target = Path(out) if out else first.with_name(f"{first.stem}-compare.html")
    try:
        runs = write_compare(files, target, align=align)
    except ReportError as exc:
        print(f"hopper report: error: {exc}", file=sys.stderr)
        return 2
    parts = ", ".join(
        f"{r.name}: {r.hops} hops, error std "
        + ("n/a" if r.error_std is None else f"{r.error_std * 100:.2f} cm")
        for r in runs
    )
    print(f"{target}: {parts}")
    return 0


def run_report(args: argparse.Namespace) -> int:
    """``hopper report FILE [--out HTML]``, or with two files or more the comparison page
    (``flightlog.compare``): 0 when written, 2 (one error line) when not."""
    files = [args.file] if isinstance(args.file, str) else list(args.file)
    if len(files) > 1:
        return _run_compare(files, args.out, getattr(args, "align", "hop"))
    try:
        out, rv = write_report(files[0], args.out)
    except ReportError as exc:
        print(f"hopper report: error: {exc}", file=sys.stderr)
        return 2
    s = rv.summary
    print(
        f"{out}: {s['duration_s']:.1f} s, {s['hops']} hops, {s['falls']} falls, "
        f"{s['estops']} E-stops, {s['link_losses']} link losses"
    )
    return 0
