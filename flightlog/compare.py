"""``hopper report A.mcap B.mcap [...]``: two or more runs side by side on one offline page.

First what differs between the runs' parameters (each log's ``hopper.params`` start set,
and whether it changed during the run), then per run the foot-placement error (std and
p95 of |error|, each std with a bootstrap 95 % interval, so a reader sees whether a
difference is bigger than the scatter) and the takeoff vz error (vz at liftoff minus the vz
commanded of that stance), then the error distributions overlaid and the per-hop errors
aligned on hop number (``--align hop``) or log time (``--align time``). Each run has one
colour throughout. Pure numbers in :func:`compare_runs`; :func:`render_compare` draws.
"""

from __future__ import annotations

import html
import math
import random
import statistics
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from flightlog._format import PARAMS_METADATA_NAME, read_metadata
from flightlog._report_page import _CSS, _figure, _svg
from flightlog._review import ReportError, read_messages, review

__all__ = ["ALIGNS", "RunStats", "compare_runs", "render_compare", "write_compare"]

ALIGNS = ("hop", "time")
"""What the per-hop series are aligned on: touchdown number, or log time (s)."""
BOOTSTRAP = 2000
"""Resamples of each bootstrap interval (seeded: the same page every time)."""
COLOURS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b")


@dataclass
class RunStats:
    """One run's numbers (None where the log does not tell)."""

    name: str
    params: dict[str, float]
    """The parameter set at the start (``hopper.params``), by name."""
    changed_during: list[str]
    """Parameters that changed during the run (ParamChanged), in order, without repeats."""
    hops: int
    errors: list[float] = field(repr=False)
    """error_x of each hop with a target, m."""
    error_times: list[float] = field(repr=False)
    """Log time of each of those hops, s."""
    vz_errors: list[float] = field(repr=False)
    """vz at liftoff minus vz commanded of that stance, per hop where both are known, m/s."""
    error_std: float | None
    error_std_ci: tuple[float, float] | None
    error_p95_abs: float | None
    vz_error_std: float | None
    vz_error_std_ci: tuple[float, float] | None


def _std(values: list[float]) -> float | None:
    return statistics.pstdev(values) if len(values) >= 2 else None


def _bootstrap_std(values: list[float], seed: int) -> tuple[float, float] | None:
    """The 2.5 and 97.5 percentiles of the std over BOOTSTRAP resamples with replacement."""
    if len(values) < 5:
        return None
    rng = random.Random(seed)
    n = len(values)
    stds = sorted(statistics.pstdev(rng.choices(values, k=n)) for _ in range(BOOTSTRAP))
    return stds[int(0.025 * (BOOTSTRAP - 1))], stds[int(0.975 * (BOOTSTRAP - 1))]


def _p95_abs(values: list[float]) -> float | None:
    if not values:
        return None
    v = sorted(abs(x) for x in values)
    k = 0.95 * (len(v) - 1)
    lo = math.floor(k)
    hi = min(lo + 1, len(v) - 1)
    return v[lo] + (v[hi] - v[lo]) * (k - lo)


def run_stats(path: str | Path) -> RunStats:
    """The numbers of the log at ``path`` (raises ReportError as ``hopper report`` does)."""
    path = Path(path)
    messages, _ = read_messages(path)
    rv = review(messages)
    meta = read_metadata(path).get(PARAMS_METADATA_NAME, {})
    params = {k: float(v) for k, v in meta.items() if k != "version"}
    changed: list[str] = []
    for m in messages:
        if getattr(m, "topic", "") == "params/event":
            name = m.data.get("name")
            if name not in changed:
                changed.append(name)
    with_target = [r for r in rv.hops if r["error_x"] is not None]
    errors = [r["error_x"] for r in with_target]
    vz_errors = [
        r["vz_lo"] - r["vz_cmd"]
        for r in rv.hops
        if r["vz_lo"] is not None and r["vz_cmd"] is not None
    ]
    seed = sum(path.name.encode())  # one seed per file name: the page is the same every time
    return RunStats(
        name=path.stem,
        params=params,
        changed_during=changed,
        hops=len(rv.hops),
        errors=errors,
        error_times=[r["time_s"] for r in with_target],
        vz_errors=vz_errors,
        error_std=_std(errors),
        error_std_ci=_bootstrap_std(errors, seed),
        error_p95_abs=_p95_abs(errors),
        vz_error_std=_std(vz_errors),
        vz_error_std_ci=_bootstrap_std(vz_errors, seed + 1),
    )


def param_diff(runs: list[RunStats]) -> list[tuple[str, list[float | None], bool]]:
    """``(name, value per run, changed during some run)`` for each parameter whose start
    value differs between the runs or that changed during one."""
    names = sorted({n for r in runs for n in r.params})
    out = []
    for name in names:
        values = [r.params.get(name) for r in runs]
        during = any(name in r.changed_during for r in runs)
        if len(set(values)) > 1 or during:
            out.append((name, values, during))
    return out


def compare_runs(paths: list[str | Path]) -> list[RunStats]:
    """The numbers of each log (at least two)."""
    if len(paths) < 2:
        raise ReportError("comparing needs two logs or more")
    return [run_stats(p) for p in paths]


def _num(v: float | None, scale: float = 1.0, digits: int = 3) -> str:
    return "n/a" if v is None else f"{v * scale:.{digits}f}"


def _ci(ci: tuple[float, float] | None, scale: float = 1.0) -> str:
    return "n/a" if ci is None else f"{ci[0] * scale:.2f} .. {ci[1] * scale:.2f}"


def _swatch(i: int) -> str:
    return f'<span class="swatch" style="background:{COLOURS[i % len(COLOURS)]}"></span>'


def _figures(runs: list[RunStats], align: str) -> str:
    fig, ax = _figure(3.0)
    every = [e * 100 for r in runs for e in r.errors]
    if every:
        lo, hi = min(every), max(every)
        bins = [lo + (hi - lo) * i / 30 for i in range(31)] if hi > lo else 10
        for i, r in enumerate(runs):
            if r.errors:
                ax.hist([e * 100 for e in r.errors], bins=bins, histtype="step", linewidth=1.6,
                        color=COLOURS[i % len(COLOURS)], label=r.name, density=True)  # fmt: skip
        ax.legend(loc="upper right")
    ax.set_xlabel("foot placement error x (cm)")
    ax.set_ylabel("density")
    hist = _svg(fig, "compare-error-histogram")

    fig, ax = _figure(3.0)
    for i, r in enumerate(runs):
        xs = list(range(1, len(r.errors) + 1)) if align == "hop" else r.error_times
        ax.plot(xs, [e * 100 for e in r.errors], ".-", markersize=3, linewidth=0.8,
                color=COLOURS[i % len(COLOURS)], label=r.name)  # fmt: skip
    ax.set_xlabel("hop with a target (n)" if align == "hop" else "log time (s)")
    ax.set_ylabel("error x (cm)")
    if runs:
        ax.legend(loc="upper right")
    series = _svg(fig, "compare-error-series")
    return (
        '<section id="distributions"><h2>Foot placement error</h2>'
        f"<figure>{hist}</figure><figure>{series}</figure></section>"
    )


def render_compare(runs: list[RunStats], *, align: str = "hop") -> str:
    """The comparison page (self-contained HTML)."""
    head = "".join(f'<th class="l">{_swatch(i)}{html.escape(r.name)}</th>'
                   for i, r in enumerate(runs))  # fmt: skip
    diff = param_diff(runs)
    if diff:
        rows = "".join(
            f'<tr class="param-diff"><td class="l">{html.escape(name)}</td>'
            + "".join(f"<td>{'n/a' if v is None else f'{v:.6g}'}</td>" for v in values)
            + f'<td class="l">{"yes" if during else ""}</td></tr>'
            for name, values, during in diff
        )
        params = (
            f'<table id="param-diff"><thead><tr><th class="l">parameter</th>{head}'
            f'<th class="l">changed during a run</th></tr></thead><tbody>{rows}</tbody></table>'
        )
    elif all(r.params for r in runs):
        params = '<p class="note">The runs started with the same parameters.</p>'
    else:
        params = '<p class="note">A log has no parameter set (recorded before live '
        params += "parameters, or from a robot without them).</p>"
    stat_rows = [
        ("hops", [str(r.hops) for r in runs]),
        ("hops with a target", [str(len(r.errors)) for r in runs]),
        ("error x std (cm)", [_num(r.error_std, 100, 2) for r in runs]),
        ("error x std 95 % interval (cm)", [_ci(r.error_std_ci, 100) for r in runs]),
        ("|error x| p95 (cm)", [_num(r.error_p95_abs, 100, 2) for r in runs]),
        ("takeoff vz error std (m/s)", [_num(r.vz_error_std, 1, 3) for r in runs]),
        ("vz error std 95 % interval (m/s)", [_ci(r.vz_error_std_ci) for r in runs]),
    ]
    stats = "".join(
        f'<tr class="stat"><td class="l">{html.escape(label)}</td>'
        + "".join(f"<td>{html.escape(v)}</td>" for v in values)
        + "</tr>"
        for label, values in stat_rows
    )
    names = ", ".join(html.escape(r.name) for r in runs)
    return "\n".join(
        [
            "<!doctype html><html><head><meta charset='utf-8'>",
            f"<title>Compare: {names}</title><style>{_CSS}"
            ".swatch{display:inline-block;width:.8em;height:.8em;margin-right:.3em}</style>",
            "</head><body>",
            f"<h1>Compare: {names}</h1>",
            f'<section id="params"><h2>Parameters that differ</h2>{params}</section>',
            f'<section id="stats"><h2>Numbers</h2><table id="compare-stats"><thead><tr>'
            f'<th class="l"></th>{head}</tr></thead><tbody>{stats}</tbody></table>'
            '<p class="note">Std over the hops with a target; the interval is a bootstrap '
            f"({BOOTSTRAP} resamples of the hops): where two runs' intervals overlap, the "
            "difference may be scatter.</p></section>",
            _figures(runs, align),
            '<p class="note">Made by <code>hopper report A B</code>.</p></body></html>',
        ]
    )


def write_compare(paths: list[str | Path], out: str | Path, *, align: str = "hop") -> list[Any]:
    """Read the logs, write the comparison page to ``out``; the runs' numbers."""
    out = Path(out)
    if not out.parent.is_dir():
        raise ReportError(f"cannot write {out}: no folder {out.parent}")
    if align not in ALIGNS:
        raise ReportError(f"--align must be one of {', '.join(ALIGNS)}, not {align!r}")
    runs = compare_runs(paths)
    try:
        out.write_text(render_compare(runs, align=align), encoding="utf-8")
    except OSError as exc:
        raise ReportError(f"cannot write {out}: {exc.strerror or exc}") from None
    return runs
