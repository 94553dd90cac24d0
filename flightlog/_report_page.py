"""The page of ``hopper report``: matplotlib plots saved as inline SVG (text as paths)
and the HTML around them, from a :class:`~flightlog._review.Review`."""

from __future__ import annotations

import html
import io
import math
import re
from collections.abc import Sequence
from datetime import UTC, datetime
from typing import Any

from flightlog._review import (
    _EVENT_TOPICS,
    MAX_PLOT_POINTS,
    SUMMARY_DEFINITIONS,
    Review,
    _num,
    _Sample,
)

# --- plots -------------------------------------------------------------------------------------


def _thin(xs: list, *more: list) -> tuple[list, ...]:
    step = max(1, math.ceil(len(xs) / MAX_PLOT_POINTS))
    return tuple(s[::step] for s in (xs, *more))


def _series(samples: Sequence[_Sample], key: str, scale: float = 1.0):
    ts, vs = [], []
    for smp in samples:
        v = _num(smp.data, key)
        if v is not None:
            ts.append(smp.s)
            vs.append(v * scale)
    return _thin(ts, vs)


def _figure(height: float = 3.2):
    from matplotlib.figure import Figure  # Agg/SVG canvases, no pyplot, no global backend

    fig = Figure(figsize=(10, height), dpi=100, layout="constrained")
    return fig, fig.add_subplot()


def _svg(fig, name: str) -> str:
    import matplotlib

    buf = io.StringIO()
    # Ids are hashes salted per plot: unique across the page's inline SVGs, same every run.
    with matplotlib.rc_context({"svg.hashsalt": f"hopper-report-{name}", "svg.fonttype": "path"}):
        fig.savefig(buf, format="svg", metadata={"Date": None, "Creator": None})
    text = buf.getvalue()
    text = text[text.index("<svg") :]  # no XML declaration or DOCTYPE inside HTML
    text = re.sub(r"<metadata>.*?</metadata>", "", text, flags=re.S)
    # Inline in HTML the namespaces are implied (and their URLs would be the page's only ones).
    text = re.sub(r'\s+xmlns(:xlink)?="[^"]*"', "", text, count=2)
    # Every id prefixed with the plot's: glyphs and markers repeat across plots.
    prefix = re.sub(r"\W+", "-", name) + "-"
    text = re.sub(r'\bid="([^"]+)"', lambda m: f'id="{prefix}{m.group(1)}"', text)
    text = re.sub(r"(href=\"|url\()#", lambda m: f"{m.group(1)}#{prefix}", text)
    return text.replace("<svg ", f'<svg role="img" aria-label="{html.escape(name)}" ', 1)


def _no_data(ax, text: str) -> None:
    ax.text(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes, color="#666")


def _draw_terrain(ax, terrain: list, x0: float, x1: float) -> None:
    from matplotlib.patches import Polygon, Rectangle

    style = {"facecolor": "#d9cbb0", "edgecolor": "#8a7a5c", "linewidth": 0.8, "zorder": 1}
    for p in terrain:
        if not isinstance(p, dict):
            continue
        kind = p.get("kind")
        try:
            if kind == "ground":
                z = float(p.get("z", 0.0))
                ax.add_patch(Rectangle((x0, z - 0.05), x1 - x0, 0.05, **style))
            elif kind == "box":
                a, b = float(p["x_min"]), float(p["x_max"])
                zt = float(p["z_top"])
                zt1 = float(p.get("z_top_at_x_max", zt))
                zb = float(p.get("z_bottom", 0.0))
                ax.add_patch(Polygon([(a, zb), (b, zb), (b, zt1), (a, zt)], **style))
            elif kind in ("foam", "platform"):
                a, b, top = float(p["x_min"]), float(p["x_max"]), float(p["z_top"])
                depth = float(p.get("thickness", 0.06 if kind == "foam" else 0.02))
                color = "#f2d36b" if kind == "foam" else "#9bb7d4"
                s = dict(style, facecolor=color)
                ax.add_patch(Rectangle((a, top - depth), b - a, depth, **s))
            elif kind == "target":
                x, w = float(p["x"]), float(p.get("width", 0.03))
                ax.add_patch(Rectangle((x - w / 2, 0.0), w, 0.01, color="#c0392b", zorder=2))
        except (KeyError, TypeError, ValueError):
            continue  # a piece this page cannot draw: the rest still is


def _plot_trajectory(rv: Review) -> str:
    from matplotlib.colors import Normalize

    fig, ax = _figure(3.6)
    fl = rv.flight
    xs: list[float] = []
    for topic, label, style in (
        ("truth", "CG, truth", {"color": "#444", "linewidth": 1.0}),
        ("state", "CG, estimate", {"color": "#2a7ab0", "linewidth": 0.9, "linestyle": "--"}),
    ):
        samples = [s for s in fl.get(topic) if _num(s.data, "x") is not None]
        x = [_num(s.data, "x") for s in samples]
        z = [_num(s.data, "z") or 0.0 for s in samples]
        if x:
            x, z = _thin(x, z)
            ax.plot(x, z, label=label, **style)
            xs += [min(x), max(x)]
    plans = [s.data for s in fl.get("cmd/footholds")]
    holds = {
        (round(float(f["x"]), 4), round(float(f.get("z", 0.0)), 4))
        for d in plans
        for f in d.get("footholds", [])
        if isinstance(f, dict) and isinstance(f.get("x"), int | float)
    }
    if holds:
        hx, hz = zip(*sorted(holds), strict=True)
        ax.scatter(hx, hz, marker="s", s=70, facecolors="none", edgecolors="#c0392b",
                   linewidths=1.4, label="footholds (cmd/footholds)", zorder=4)  # fmt: skip
        xs += [min(hx), max(hx)]
    rows = [r for r in rv.hops if r["foot_x"] is not None]
    targeted = [r for r in rows if r["error_x"] is not None]
    free = [r for r in rows if r["error_x"] is None]
    if free:
        ax.scatter([r["foot_x"] for r in free], [r["foot_z"] or 0.0 for r in free], marker="x",
                   color="#888", s=25, label="footfalls, no target", zorder=5)  # fmt: skip
    if targeted:
        err = [abs(r["error_x"]) * 100 for r in targeted]
        sc = ax.scatter([r["foot_x"] for r in targeted], [r["foot_z"] or 0.0 for r in targeted],
                        c=err, cmap="plasma", norm=Normalize(0, max(max(err), 1.0)), s=36,
                        edgecolors="k", linewidths=0.4, label="footfalls, |error| colour",
                        zorder=6)  # fmt: skip
        fig.colorbar(sc, ax=ax, label="|foot error| (cm)", pad=0.01)
    xs += [r["foot_x"] for r in rows]
    if xs:
        pad = max(0.2, 0.05 * (max(xs) - min(xs)))
        x0, x1 = min(xs) - pad, max(xs) + pad
    else:
        x0, x1 = -1.0, 1.0
    _draw_terrain(ax, (fl.info or {}).get("terrain", []), x0, x1)
    ax.set_xlim(x0, x1)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("z (m)")
    ax.grid(alpha=0.3)
    if xs:
        fig.legend(loc="outside upper center", fontsize=8, ncol=5, frameon=False)
    else:
        _no_data(ax, "no state or truth positions in this log")
    return _svg(fig, "trajectory")


def _plot_error_histogram(rv: Review) -> str:
    fig, ax = _figure(2.8)
    err = [r["error_x"] * 100 for r in rv.hops if r["error_x"] is not None]
    if err:
        bins = min(30, max(5, len(err) // 2))
        ax.hist(err, bins=bins, color="#2a7ab0", edgecolor="white")
        ax.axvline(0, color="k", linewidth=0.8)
    else:
        _no_data(ax, "no hop had a foothold target")
    ax.set_xlabel("foot error x = foot_x - target_x (cm)")
    ax.set_ylabel("hops")
    ax.grid(alpha=0.3)
    return _svg(fig, "foot error histogram")


def _plot_pitch(rv: Review) -> str:
    fig, ax = _figure()
    fl = rv.flight
    deg = 180 / math.pi
    t, v = _series(fl.get("truth"), "pitch", deg)
    if t:
        ax.plot(t, v, color="#444", linewidth=1.0, label="truth (Truth.pitch)")
    t2, v2 = _series(fl.get("state"), "pitch", deg)
    if t2:
        ax.plot(t2, v2, color="#2a7ab0", linewidth=0.9, linestyle="--",
                label="estimate (RobotState.pitch)")  # fmt: skip
    if t or t2:
        ax.legend(loc="upper right", fontsize=8)
    if not t:
        _no_data(ax, "no truth in this log" if t2 else "no pitch in this log")
    ax.set_xlabel("log time (s)")
    ax.set_ylabel("pitch (deg)")
    ax.grid(alpha=0.3)
    return _svg(fig, "pitch")


def _plot_velocity(rv: Review) -> str:
    fig, ax = _figure()
    fl = rv.flight
    drawn = False
    t, v = _series(fl.get("cmd/velocity"), "vx")
    if t:
        ax.step(t, v, where="post", color="#c0392b", linewidth=1.2,
                label="commanded (cmd/velocity vx)")  # fmt: skip
        drawn = True
    for topic, key, label, style in (
        ("state", "cmd_vx", "in force (RobotState.cmd_vx)", {"color": "#e67e22"}),
        ("truth", "vx", "truth (Truth.vx)", {"color": "#444"}),
        ("state", "vx", "estimate (RobotState.vx)", {"color": "#2a7ab0", "linestyle": "--"}),
    ):
        t, v = _series(fl.get(topic), key)
        if t:
            ax.plot(t, v, linewidth=0.9, label=label, **style)
            drawn = True
    if drawn:
        ax.legend(loc="upper right", fontsize=8, ncol=2)
    else:
        _no_data(ax, "no velocities in this log")
    ax.set_xlabel("log time (s)")
    ax.set_ylabel("vx (m/s)")
    ax.grid(alpha=0.3)
    return _svg(fig, "velocity")


def _plot_rate(rv: Review) -> str:
    fig, ax = _figure()
    fl = rv.flight
    n = max(1, math.ceil(fl.duration_s))
    # The last bin is as long as what is left of the log: its count is scaled to a rate.
    last = fl.duration_s - (n - 1) if fl.duration_s > n - 1 else 1.0
    for i, (topic, samples) in enumerate(sorted(fl.topics.items())):
        counts = [0.0] * n
        for smp in samples:
            counts[min(n - 1, int(smp.s))] += 1
        counts[-1] /= last
        edges = [*range(n), fl.duration_s if n > 1 else max(fl.duration_s, 1.0)]
        ax.step(edges, [*counts, counts[-1]], where="post", linewidth=1.1, label=topic,
                color=f"C{i % 10}")  # fmt: skip
    from matplotlib.ticker import FuncFormatter

    ax.set_yscale("symlog", linthresh=1)
    ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))  # no mathtext: fast
    ax.set_xlabel("log time (s)")
    ax.set_ylabel("messages per second")
    ax.grid(alpha=0.3)
    if fl.topics:
        ax.legend(loc="lower right", fontsize=8, ncol=4)
    return _svg(fig, "link rate")


def _plot_latency(rv: Review) -> str:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 4.6), dpi=100, layout="constrained")
    top, bottom = fig.subplots(2, 1, sharex=True)
    fl = rv.flight
    lat = [t for t, e in rv.link.items() if e["measure"] == "latency"]
    for topic in lat:
        samples = fl.get(topic)
        t = [s.s for s in samples]
        ms = [1000 * (s.s + fl.start_ns / 1e9 - s.pub_s) for s in samples]
        t, ms = _thin(t, ms)
        top.plot(t, ms, marker=".", markersize=3, linewidth=0.6, label=topic)
    if lat:
        top.legend(loc="upper right", fontsize=8, ncol=3)
    else:
        _no_data(top, "no channel's publish time is on the recorder's clock")
    top.set_ylabel("latency (ms)")
    top.set_title("log time - publish time (channels on the recorder's clock)", fontsize=9)
    top.grid(alpha=0.3)
    for topic in ("state", "truth"):
        samples = fl.get(topic)
        if len(samples) >= 2 and rv.link[topic]["measure"] == "inter-arrival":
            # truth arrives with state from the simulator: one stream is enough
            t = [b.s for b in samples[1:]]
            ms = [1000 * (b.s - a.s) for a, b in zip(samples, samples[1:], strict=False)]
            t, ms = _thin(t, ms)
            bottom.plot(t, ms, linewidth=0.7, label=topic)
            break
    if bottom.lines:
        bottom.legend(loc="upper right", fontsize=8)
    else:
        _no_data(bottom, "no robot-clock stream to time")
    bottom.set_ylabel("inter-arrival (ms)")
    bottom.set_title("time between successive messages (robot-clock channels)", fontsize=9)
    bottom.set_xlabel("log time (s)")
    bottom.grid(alpha=0.3)
    return _svg(fig, "link latency")


# --- the page ----------------------------------------------------------------------------------

_CSS = """
body { font: 14px/1.45 system-ui, sans-serif; margin: 0 auto; max-width: 1100px;
  padding: 16px 24px 40px; color: #222; background: #fff; }
h1 { font-size: 22px; margin: 8px 0 2px; } h2 { font-size: 17px; margin: 28px 0 6px;
  border-bottom: 1px solid #ddd; padding-bottom: 3px; }
.meta { color: #555; margin: 0 0 8px; }
.warn { background: #fff3cd; border: 1px solid #e0c36a; padding: 6px 10px; }
table { border-collapse: collapse; font-size: 13px; }
th, td { border: 1px solid #ddd; padding: 3px 7px; text-align: right; }
th { background: #f3f3f3; } td.l, th.l { text-align: left; }
td.na { color: #999; } .def { color: #555; text-align: left; font-size: 12px; }
.cards { display: flex; flex-wrap: wrap; gap: 8px; margin: 8px 0; }
.card { border: 1px solid #ddd; border-radius: 6px; padding: 6px 12px; min-width: 92px; }
.card b { display: block; font-size: 20px; } .card span { color: #555; font-size: 12px; }
.scroll { max-height: 420px; overflow: auto; display: inline-block; max-width: 100%; }
svg { max-width: 100%; height: auto; display: block; }
p.note { color: #555; font-size: 13px; margin: 4px 0; }
"""


def _fmt(v: Any, digits: int = 3) -> str:
    if v is None:
        return "n/a"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        text = f"{v:.{digits}f}"
        return text[1:] if text.startswith("-") and not text.strip("-0.") else text  # no -0.00
    return str(v)


def _cell(v: Any, digits: int = 3, scale: float = 1.0) -> str:
    if v is None:
        return '<td class="na">n/a</td>'
    if isinstance(v, float):
        v = v * scale
    return f"<td>{html.escape(_fmt(v, digits))}</td>"


_HOP_COLUMNS = (
    # (header, key, digits, scale)
    ("#", "n", 0, 1.0),
    ("hop", "hop", 0, 1.0),
    ("log time (s)", "time_s", 2, 1.0),
    ("target x (m)", "target_x", 3, 1.0),
    ("target z (m)", "target_z", 3, 1.0),
    ("foot x (m)", "foot_x", 3, 1.0),
    ("foot z (m)", "foot_z", 3, 1.0),
    ("error x (cm)", "error_x", 1, 100.0),
    ("vx cmd (m/s)", "vx_cmd", 2, 1.0),
    ("vx achieved (m/s)", "vx_lo", 2, 1.0),
    ("vz cmd (m/s)", "vz_cmd", 2, 1.0),
    ("vz achieved (m/s)", "vz_lo", 2, 1.0),
    ("TD pitch cmd (deg)", "td_angle_cmd", 1, 180 / math.pi),
    ("TD pitch (deg)", "td_angle", 1, 180 / math.pi),
    ("SHOVE (deg)", "shove_correction", 2, 180 / math.pi),
    ("stance (ms)", "stance_s", 0, 1000.0),
)


def _hop_table(rows: list[dict[str, Any]]) -> str:
    head = "".join(f"<th>{html.escape(h)}</th>" for h, *_ in _HOP_COLUMNS)
    body = "\n".join(
        '<tr class="hop">' + "".join(_cell(r[k], d, s) for _, k, d, s in _HOP_COLUMNS) + "</tr>"
        for r in rows
    )
    return f'<table id="hop-table"><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>'


def _summary_section(rv: Review) -> str:
    """The headline numbers as cards (each with its definition as a tooltip)."""
    s = rv.summary
    err = s["foot_error_mean_abs_m"]
    err_text = "n/a" if err is None else f"{err * 100:.1f} cm"
    rate = s["state_rate_hz"]
    cards = [
        ("duration_s", "duration", f"{s['duration_s']:.1f} s"),
        ("hops", "hops", s["hops"]),
        ("falls", "falls", s["falls"]),
        ("estops", "E-stops", s["estops"]),
        ("mode_changes", "mode changes", s["mode_changes"]),
        ("link_losses", "link losses", s["link_losses"]),
        ("foot_error_mean_abs_m", "mean |foot error|", err_text),
        ("state_rate_hz", "state rate", "n/a" if rate is None else f"{rate:.0f} Hz"),
    ]
    card_html = "".join(
        f'<div class="card" data-key="{key}" title="{html.escape(SUMMARY_DEFINITIONS[key])}">'
        f"<b>{html.escape(str(v))}</b><span>{html.escape(label)}</span></div>"
        for key, label, v in cards
    )
    return (
        f'<section id="summary"><h2>Session summary</h2><div class="cards">{card_html}</div>'
        '<p class="note">Every number with its definition: <a href="#numbers">at the end'
        "</a>.</p></section>"
    )


def _numbers_section(rv: Review) -> str:
    s = rv.summary
    digits = {"duration_s": 3, "link_lost_s": 2, "state_rate_hz": 1}
    rows = "\n".join(
        f'<tr id="summary-{k}"><td class="l">{k}</td>{_cell(s[k], digits.get(k, 3))}'
        f'<td class="def">{html.escape(d)}</td></tr>'
        for k, d in SUMMARY_DEFINITIONS.items()
    )
    return (
        '<section id="numbers"><h2>The numbers, defined</h2>'
        '<table id="summary-table"><thead><tr><th class="l">number</th><th>value</th>'
        f'<th class="l">defined as</th></tr></thead><tbody>{rows}</tbody></table></section>'
    )


def _events_section(rv: Review) -> str:
    if not rv.events:
        body = (
            '<p class="note">No falls, E-stops, mode changes, parameter sets or changes, '
            "refusals or link losses.</p>"
        )
    else:
        trs = "\n".join(
            f'<tr class="event {html.escape(kind)}"><td>{t:.2f}</td>'
            f'<td class="l">{html.escape(kind)}</td><td class="l">{html.escape(text)}</td></tr>'
            for t, kind, text in rv.events
        )
        body = (
            '<div class="scroll"><table id="event-table"><thead><tr><th>log time (s)</th>'
            f'<th class="l">kind</th><th class="l">what</th></tr></thead><tbody>{trs}'
            "</tbody></table></div>"
        )
    return f'<section id="events"><h2>Events</h2>{body}</section>'


def _link_section(rv: Review, rate_svg: str, latency_svg: str) -> str:
    trs = []
    for topic, e in rv.link.items():
        if e["measure"] == "latency":
            what = "latency: log time - publish time (the sender's Unix time)"
        elif e["measure"] == "inter-arrival" and topic in _EVENT_TOPICS:
            what = "events, not a periodic stream: time between them (robot clock)"
        elif e["measure"] == "inter-arrival":
            what = (
                "inter-arrival time (publish time is the robot's clock, not comparable); "
                f"jitter (rms about the median) {e['jitter_ms']:.1f} ms"
            )
        else:
            what = "too few messages to time"
        trs.append(
            f'<tr><td class="l">{html.escape(topic)}</td>{_cell(e["messages"])}'
            f"{_cell(e['rate_hz'], 1)}{_cell(e.get('median_ms'), 1)}{_cell(e.get('p95_ms'), 1)}"
            f'{_cell(e.get("max_ms"), 1)}<td class="def">{html.escape(what)}</td></tr>'
        )
    table = (
        '<table id="link-table"><thead><tr><th class="l">channel</th><th>messages</th>'
        "<th>mean rate (1/s)</th><th>median (ms)</th><th>p95 (ms)</th><th>max (ms)</th>"
        f'<th class="l">timed as</th></tr></thead><tbody>{"".join(trs)}</tbody></table>'
    )
    return (
        '<section id="link"><h2>Link</h2>'
        '<p class="note">Messages received per second of log time, per channel.</p>'
        f'<figure id="plot-rate">{rate_svg}</figure>'
        '<p class="note">Latency is log (receive) time minus publish time, shown only for '
        "channels whose publish time is the sender's Unix time (commands' t_sent, LinkStats' "
        "t): the recorder's and the sender's clocks are then comparable (same machine, or "
        "synchronised). Robot messages carry the robot's own clock, so for them the page shows "
        "the time between successive arrivals instead (its spread is the jitter).</p>"
        f'<figure id="plot-latency">{latency_svg}</figure>{table}</section>'
    )


def render_html(rv: Review, *, title: str, cut_short: str | None = None) -> str:
    """The whole page for a review (one string, nothing external)."""
    fl = rv.flight
    info = fl.info or {}
    start = datetime.fromtimestamp(fl.start_ns / 1e9, tz=UTC).strftime("%Y-%m-%d %H:%M:%S UTC")
    meta = [f"robot {fl.robot or 'n/a'}", f"recorded from {start}"]
    for key in ("kind", "scenario", "controller", "estimation"):
        if isinstance(info.get(key), str):
            meta.append(f"{key} {info[key]}")
    if fl.info is None:
        meta.append("no info message (terrain not drawn)")
    warn = ""
    if cut_short:
        warn = (
            f'<p class="warn">The log ends early: {html.escape(cut_short)}. The review covers '
            "the messages before that point; <code>hopper record --repair FILE</code> rewrites "
            "a log cut short as a whole one.</p>"
        )
    if fl.other_keys:
        others = ", ".join(f"{k} ({n})" for k, n in sorted(fl.other_keys.items()))
        warn += f'<p class="note">Not reviewed (other keys): {html.escape(others)}</p>'
    na_note = (
        "n/a: the log does not tell. A row describes a touchdown and the stance and flight "
        "that led to it: the target and error come from the HopEvent (no target: n/a); the "
        "achieved takeoff velocity is its vx_lo/vz_lo (n/a for the first touchdown after a "
        "start or reset, which has no liftoff before it); the commanded one is RobotState's "
        "cmd_vx/cmd_vz in force at the last stance sample before that liftoff, and the stance "
        "time runs from the estimator's touchdown to that liftoff (RobotState.phase), n/a when "
        "the state stream does not show that stance (its resolution is one state period); SHOVE "
        "is the correction after that liftoff (0 with SHOVE off)."
    )
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        f"<title>{html.escape(title)}</title><style>{_CSS}</style></head><body>",
        f"<h1>Flight review: {html.escape(title)}</h1>",
        f'<p class="meta">{html.escape(" · ".join(meta))}</p>',
        warn,
        _summary_section(rv),
        _events_section(rv),
        '<section id="trajectory"><h2>Trajectory (x-z)</h2>'
        '<p class="note">CG path (truth and estimate), terrain from the robot\'s info, the '
        "foothold targets sent and each footfall, coloured by its foot error.</p>"
        f'<figure id="plot-trajectory">{_plot_trajectory(rv)}</figure></section>',
        f'<section id="hops"><h2>Hops ({len(rv.hops)})</h2><p class="note">{na_note}</p>'
        f'<div class="scroll">{_hop_table(rv.hops)}</div></section>',
        '<section id="foot-error"><h2>Foot error</h2>'
        f'<figure id="plot-foot-error">{_plot_error_histogram(rv)}</figure></section>',
        '<section id="pitch"><h2>Pitch: estimate vs truth</h2>'
        f'<figure id="plot-pitch">{_plot_pitch(rv)}</figure></section>',
        '<section id="velocity"><h2>Velocity: command vs estimate</h2>'
        f'<figure id="plot-velocity">{_plot_velocity(rv)}</figure></section>',
        _link_section(rv, _plot_rate(rv), _plot_latency(rv)),
        _numbers_section(rv),
        '<p class="note">Made by <code>hopper report</code>. Controllers and SHOVE after J. '
        'Yim, "Hopping Control and Estimation for a High-performance Monopedal Robot, '
        'Salto-1P", PhD dissertation, UC Berkeley, 2020.</p>',
        "</body></html>",
    ]
    return "\n".join(parts)
