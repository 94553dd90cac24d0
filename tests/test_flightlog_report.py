"""``hopper report``: the numbers of a flight log, its offline HTML page, and bad input.

The numbers are checked on hand-made messages (each definition of the summary) and on real
recordings: the recorder (``flightlog.record.Recorder``) on a simulated flight driven through
velocity, footholds, an E-stop and back (in process), and ``hopper record`` against
``hopper sim --fast`` (two processes). The page is opened in headless Chromium from a file://
URL with the network off."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

from flightlog._format import LogMessage, read_log
from flightlog.report import GAP_S, read_messages, review, write_report
from tests.fixtures import launch_chromium
from tests.flightlog_report_logs import record_sim_flight
from tests.helpers import free_port, hopper, stop_process_tree

ROOT = Path(__file__).resolve().parent.parent
T0 = 1_700_000_000_000_000_000  # ns, a Unix time


def _msg(topic: str, s: float, data: dict, pub_s: float | None = None) -> LogMessage:
    """A logged message of robot salto at log time T0 + s; publish time = its robot clock."""
    pub = data.get("t", s) if pub_s is None else pub_s
    return LogMessage(f"hopper/salto/{topic}", T0 + int(s * 1e9), int(pub * 1e9), data)


def _state(s: float, seq: int, **kw) -> LogMessage:
    data = {"seq": seq, "t": s, "mode": "hop", "phase": "flight", "estop": False} | kw
    return _msg("state", s, data)


# --- the pure numbers ------------------------------------------------------------------------


def test_summary_numbers_follow_their_definitions():
    msgs = []
    seq = 0
    for i in range(500):  # 100 Hz for 5 s, with a silence from 2.0 to 3.5 s
        s = i * 0.01
        if 2.0 < s < 3.5:
            continue
        seq += 1 if s != 1.0 else 3  # two state messages lost before t = 1.0
        kw = {}
        if 1.5 <= s < 2.0:
            kw = {"mode": "estop", "estop": True, "phase": "fallen" if s >= 1.8 else "idle"}
        elif s >= 3.5:
            kw = {"mode": "hop"}
        msgs.append(_state(s, seq, **kw))
        msgs.append(_msg("truth", s, {"seq": seq, "t": s, "fallen": 1.8 <= s < 2.0}))
    msgs.append(_msg("cmd/mode", 1.49, {"seq": 1, "t_sent": 0.0, "mode": "estop"}, pub_s=0))
    # LinkStats: not alive from 4.0 to 4.5 s (Unix clock: its latency is timed)
    for k, s in enumerate((3.5, 4.0, 4.5)):
        unix = T0 / 1e9 + s - 0.002
        msgs.append(
            _msg("link", s, {"seq": k, "t": unix, "connected": True, "alive": s != 4.0}, unix)
        )
    msgs.append(LogMessage("hopper/salto/info", T0, T0, {"terrain": [{"kind": "ground"}]}))
    rv = review(msgs)
    s = rv.summary
    assert s["robot"] == "salto"
    assert s["duration_s"] == pytest.approx(4.99)
    assert s["messages"] == len(msgs)
    assert s["falls"] == s["falls_truth"] == s["falls_state"] == 1
    assert s["estops"] == 1 and s["estop_requests"] == 1
    assert s["mode_changes"] == 2  # hop -> estop -> hop
    assert s["link_losses"] == 2  # the state gap, and LinkStats saying not alive
    assert s["link_lost_s"] == pytest.approx((3.5 - 2.0) + 0.5)
    assert s["state_messages_lost"] == 2
    assert s["hops"] == 0 and s["foot_error_mean_abs_m"] is None
    kinds = [kind for _, kind, _ in rv.events]
    assert kinds.count("fall") == 1 and kinds.count("estop") == 1 and kinds.count("link") == 2
    assert rv.link["link"]["measure"] == "latency"
    assert rv.link["link"]["median_ms"] == pytest.approx(2.0, abs=0.01)
    assert rv.link["state"]["measure"] == "inter-arrival"  # robot clock: not comparable
    assert rv.link["state"]["median_ms"] == pytest.approx(10.0, abs=0.01)


def test_link_loss_counts_overlapping_periods_once_and_a_silent_end():
    msgs = [_state(s, i) for i, s in enumerate((0.0, 0.5, 2.0, 2.5))]  # gap 0.5 -> 2.0 s
    msgs += [
        _msg("link", 1.0, {"t": 0.0, "connected": False, "alive": False}),  # inside the gap
        _msg("link", 1.8, {"t": 0.0, "connected": True, "alive": True}),
        _msg("cmd/velocity", 4.0, {"t_sent": 0.0, "vx": 0.0}),  # state silent 2.5 -> 4.0
    ]
    s = review(msgs).summary
    assert s["link_losses"] == 2
    assert s["link_lost_s"] == pytest.approx(1.5 + 1.5)
    assert GAP_S == 1.0
    # a gap of exactly GAP_S is not a loss
    assert review([_state(0.0, 1), _state(1.0, 2)]).summary["link_losses"] == 0


def test_a_fall_without_truth_comes_from_the_state_phase():
    msgs = [_state(0.1 * i, i, phase="fallen" if 3 <= i < 5 or i >= 8 else "flight")
            for i in range(10)]  # fmt: skip
    s = review(msgs).summary
    assert s["falls"] == s["falls_state"] == 2 and s["falls_truth"] is None


def test_hop_rows_take_the_takeoff_and_stance_that_led_to_each_touchdown():
    """States (robot clock = log time here): stance 0.00-0.07 (first sample of the log: its
    start unknown), liftoff at 0.07 with cmd 0.3/3.0; touchdown 0.60 (hop 1); stance
    0.60-0.66, liftoff 0.66 with cmd 0.5/3.2; touchdown 1.20 (hop 2, aiming at 0.5)."""
    phases = [(0.0, "stance"), (0.07, "flight"), (0.6, "stance"), (0.66, "flight"),
              (1.2, "stance")]  # fmt: skip
    msgs, seq = [], 0
    for k, (start, phase) in enumerate(phases):
        end = phases[k + 1][0] if k + 1 < len(phases) else 1.25
        cmd = (0.3, 3.0) if start < 0.6 else (0.5, 3.2)
        t = start
        while t < end - 1e-9:
            seq += 1
            msgs.append(_state(round(t, 3), seq, phase=phase, cmd_vx=cmd[0], cmd_vz=cmd[1]))
            t += 0.01
    hop = {"seq": 1, "has_target": False, "target_x": 0.0, "target_z": 0.0, "foot_z": 0.0,
           "td_angle_cmd": 0.01, "td_angle": 0.012, "shove_correction": 0.002}  # fmt: skip
    msgs.append(_msg("hop", 0.6, hop | {"t": 0.6, "hop": 1, "foot_x": 0.1, "error_x": 0.0,
                                          "vx_lo": 0.0, "vz_lo": 0.0}))  # fmt: skip
    msgs.append(_msg("hop", 1.2, hop | {"t": 1.2, "hop": 2, "has_target": True,
                                          "target_x": 0.5, "foot_x": 0.47, "error_x": -0.03,
                                          "vx_lo": 0.45, "vz_lo": 3.1}))  # fmt: skip
    rows = review(msgs).hops
    assert [r["hop"] for r in rows] == [1, 2]
    first, second = rows
    # hop 1: the first touchdown (no liftoff on the wire): achieved, commanded, stance n/a
    assert first["vx_lo"] is None and first["vz_lo"] is None
    assert first["vx_cmd"] is None and first["stance_s"] is None
    assert first["target_x"] is None and first["error_x"] is None
    assert second["target_x"] == pytest.approx(0.5) and second["error_x"] == pytest.approx(-0.03)
    assert (second["vx_cmd"], second["vz_cmd"]) == (0.5, 3.2)
    assert (second["vx_lo"], second["vz_lo"]) == (0.45, 3.1)
    assert second["stance_s"] == pytest.approx(0.06)
    assert second["shove_correction"] == pytest.approx(0.002)


# --- real recordings -----------------------------------------------------------------------


@pytest.fixture(scope="module")
def sim_log(tmp_path_factory) -> Path:
    """A recorder's log of a simulated flight: 2.5 s at vx 0.4, 3 s of four footholds, an
    E-stop (the robot collapses), clear, hop again."""
    path = tmp_path_factory.mktemp("report") / "flight.mcap"
    record_sim_flight(path)
    return path


@pytest.fixture(scope="module")
def sim_report(sim_log) -> tuple[Path, str]:
    out = sim_log.with_suffix(".html")
    r = hopper("report", str(sim_log))  # default --out: FILE with .html
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith(f"{out}:") and " hops" in r.stdout
    return out, out.read_text()


def _hop_messages(path: Path) -> list[dict]:
    return [m.data for m in read_log(path) if m.key == "hopper/salto/hop"]


def test_report_numbers_match_the_recorded_log(sim_log):
    messages, cut_short = read_messages(sim_log)
    assert cut_short is None
    rv = review(messages)
    hops = _hop_messages(sim_log)
    assert len(hops) >= 8
    assert rv.summary["hops"] == len(rv.hops) == len(hops)
    for row, msg in zip(rv.hops, hops, strict=True):
        assert row["hop"] == msg["hop"] and row["foot_x"] == msg["foot_x"]
        if msg["has_target"]:
            assert row["error_x"] == msg["error_x"] and row["target_x"] == msg["target_x"]
        else:
            assert row["error_x"] is None and row["target_x"] is None
    assert any(r["error_x"] is not None for r in rv.hops)
    times = [m.log_time_ns for m in messages]
    assert rv.summary["duration_s"] == pytest.approx((max(times) - min(times)) / 1e9)
    assert rv.summary["messages"] == len(messages)
    # the script: one E-stop asked for and latched, the robot collapsed once, and the modes
    # hop -> footholds -> estop -> idle (cleared) -> hop
    assert rv.summary["estops"] == 1 and rv.summary["estop_requests"] == 1
    assert rv.summary["falls"] == 1
    assert rv.summary["mode_changes"] == 4
    assert rv.summary["link_losses"] == 0
    # takeoff and stance come from the state stream for every hop after a liftoff
    later = [r for r in rv.hops if r["vz_lo"] is not None]
    assert later and all(r["vz_cmd"] is not None and r["stance_s"] for r in later)
    assert all(0.03 < r["stance_s"] < 0.15 for r in later)


def test_page_is_self_contained_with_an_svg_per_plot(sim_report, sim_log):
    _, page = sim_report
    refs = re.findall(r"""(?:src|href)\s*=\s*["']?([^"'\s>]+)""", page, flags=re.I)
    # only references inside the page: SVG ids and matplotlib's inline (data:) images
    outside = [r for r in refs if not r.startswith(("#", "data:image/png;base64,"))]
    assert refs and not outside, outside
    assert "http" not in page.lower()
    assert "url(" not in re.sub(r"url\(#[^)]*\)", "", page)  # only the SVGs' own clip paths
    assert not re.search(r"<(script|link|img|iframe|object|embed)\b", page, flags=re.I)
    assert page.count("<svg") == 6  # trajectory, foot error, pitch, velocity, rate, latency
    for section in ("summary", "events", "trajectory", "hops", "foot-error", "pitch",
                    "velocity", "link", "numbers"):  # fmt: skip
        assert f'<section id="{section}">' in page
    ids = re.findall(r'\bid="([^"]+)"', page)
    assert len(ids) == len(set(ids)), "ids repeat across the inline SVGs"
    n = len(_hop_messages(sim_log))
    assert page.count('<tr class="hop">') == n


@pytest.mark.browser
def test_page_renders_offline_in_chromium(sim_report, sim_log, tmp_path):
    """file:// URL, the browser context offline and every non-file request refused (and
    recorded): the page draws its sections and the hop table has a row per hop."""

    out, _ = sim_report
    n_hops = len(_hop_messages(sim_log))
    requested: list[str] = []
    with launch_chromium() as browser:
        context = browser.new_context(offline=True, viewport={"width": 1280, "height": 1400})

        def guard(route) -> None:
            url = route.request.url
            if url.startswith("file:"):
                route.continue_()
            else:
                requested.append(url)
                route.abort()

        context.route("**/*", guard)
        page = context.new_page()
        page.goto(out.as_uri())
        assert page.locator("#hop-table tbody tr").count() == n_hops
        assert page.locator('.card[data-key="hops"] b').inner_text() == str(n_hops)
        assert page.locator("#summary-table tbody tr").count() >= 10
        svgs = page.locator("figure svg")
        assert svgs.count() == 6
        for i in range(6):
            box = svgs.nth(i).bounding_box()
            assert box and box["width"] > 600 and box["height"] > 150, (i, box)
        for section in ("#summary", "#events", "#trajectory", "#hops", "#link"):
            assert page.locator(section).is_visible()
        # matplotlib's glyphs are <use href="#..."> of paths defined in each SVG: drawn
        assert page.evaluate(
            """() => [...document.querySelectorAll('figure svg use')].every(
                   (u) => document.getElementById(u.getAttribute('xlink:href')?.slice(1)
                                                  || u.getAttribute('href').slice(1)))"""
        )
        shot = tmp_path / "report.png"
        if os.environ.get("HOPPER_UPDATE_DOCS") == "1":
            shot = ROOT / "docs" / "report.png"
        page.screenshot(path=str(shot))
        assert 10_000 < shot.stat().st_size < 400_000
    assert requested == []


def test_hopper_report_of_hopper_record_against_hopper_sim_fast(tmp_path, capsys):
    """The real commands ``hopper sim --fast`` and ``hopper record --duration``, then
    ``hopper report --out`` (in this process: the sim_report fixture runs the command): the
    page's hop table and summary match the recorded hop messages."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    sim = subprocess.Popen(
        [sys.executable, "-m", "hopper", "sim", "--fast", "--listen", endpoint],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        log = tmp_path / "fast.mcap"
        r = hopper("record", "--connect", endpoint, "--duration", "2", "--out", str(log))
        assert r.returncode == 0, r.stderr
        assert sim.poll() is None, f"hopper sim exited: {sim.communicate()[1]}"
    finally:
        stop_process_tree(sim)
    out = tmp_path / "review" / "fast-review.html"
    out.parent.mkdir()
    rc, stdout, stderr = _report_in_process(capsys, str(log), "--out", str(out))
    assert rc == 0, stderr
    hops = _hop_messages(log)
    assert len(hops) >= 5  # --fast: many simulated hops in 2 s
    assert stdout.startswith(f"{out}: ") and f"{len(hops)} hops" in stdout
    page = out.read_text()
    assert page.count('<tr class="hop">') == len(hops)
    assert f'<tr id="summary-hops"><td class="l">hops</td><td>{len(hops)}</td>' in page
    messages = list(read_log(log))
    span = (messages[-1].log_time_ns - messages[0].log_time_ns) / 1e9
    assert f"<td>{span:.3f}</td>" in page  # duration_s, 3 decimals
    assert "scenario flat" in page  # the info was recorded: terrain drawn


def _report_in_process(capsys, *argv: str) -> tuple[int, str, str]:
    """``hopper report ARGV`` through the command line's parser, in this process."""
    from flightlog.report import run_report
    from hopper.cli import build_parser

    capsys.readouterr()
    rc = run_report(build_parser().parse_args(["report", *argv]))
    out, err = capsys.readouterr()
    return rc, out, err


@pytest.mark.parametrize("case", ["missing", "directory", "garbage", "empty", "no-message"])
def test_bad_input_is_one_error_line_and_exit_2(case, tmp_path, sim_log, capsys):
    path = tmp_path / "bad.mcap"
    if case == "directory":
        path.mkdir()
    elif case == "garbage":
        path.write_bytes(b"not a flight log\n" * 10)
    elif case == "empty":
        path.write_bytes(b"")
    elif case == "no-message":  # a recorder killed before its first chunk
        path.write_bytes(sim_log.read_bytes()[:300])
    rc, out, err = _report_in_process(capsys, str(path))
    assert rc == 2 and out == ""
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("hopper report: error: "), err
    assert str(path) in lines[0]
    assert not path.with_suffix(".html").exists()


def test_bad_input_from_the_real_command(tmp_path):
    r = hopper("report", str(tmp_path / "nothing.mcap"))
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr == f"hopper report: error: {tmp_path / 'nothing.mcap'}: no such file\n"


def test_an_unwritable_output_is_one_error_line(tmp_path, sim_log, capsys):
    for out in (tmp_path / "no" / "such" / "r.html", tmp_path):
        rc, _, err = _report_in_process(capsys, str(sim_log), "--out", str(out))
        assert rc == 2
        assert err.startswith(f"hopper report: error: cannot write {out}: ")
        assert len(err.splitlines()) == 1


def test_a_log_cut_short_is_reviewed_up_to_the_damage(tmp_path, sim_log):
    data = sim_log.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    t = time.monotonic()
    out, rv = write_report(cut, tmp_path / "cut.html")
    assert time.monotonic() - t < 20
    page = out.read_text()
    assert 'class="warn"' in page and "hopper record --repair" in page
    full = [h["hop"] for h in _hop_messages(sim_log)]
    assert 0 < rv.summary["hops"] < len(full)
    assert [r["hop"] for r in rv.hops] == full[: rv.summary["hops"]]


@pytest.fixture(scope="module")
def thesis_log(tmp_path_factory) -> Path:
    """The same flight as ``sim_log`` with the thesis' SHOVE preset (other start gains)."""
    path = tmp_path_factory.mktemp("report") / "thesis.mcap"
    record_sim_flight(path, estimator="thesis")
    return path


def test_comparing_two_runs_shows_the_parameter_diff_and_each_runs_numbers(
    sim_log, thesis_log, tmp_path
):
    """``hopper report A B``: the parameters whose start values differ, read back from each
    log, and per run the error std and p95 computed here from the logs' own hop messages."""
    import statistics

    from flightlog import PARAMS_METADATA_NAME, read_metadata

    out = tmp_path / "compare.html"
    r = hopper("report", str(sim_log), str(thesis_log), "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith(f"{out}: flight: ") and "thesis: " in r.stdout
    page = out.read_text()
    a = read_metadata(sim_log)[PARAMS_METADATA_NAME]
    b = read_metadata(thesis_log)[PARAMS_METADATA_NAME]
    differ = sorted(k for k in a if k != "version" and a[k] != b[k])
    assert "shove.k_x" in differ
    rows = re.findall(r'<tr class="param-diff"><td class="l">([^<]+)</td>', page)
    assert rows == differ
    for name in differ:
        cells = f"<td>{float(a[name]):.6g}</td><td>{float(b[name]):.6g}</td>"
        assert f'<td class="l">{name}</td>{cells}' in page
    stds = []
    for log in (sim_log, thesis_log):
        errors = [h["error_x"] for h in _hop_messages(log) if h["has_target"]]
        assert len(errors) >= 5
        stds.append(f"<td>{statistics.pstdev(errors) * 100:.2f}</td>")
    assert f'<td class="l">error x std (cm)</td>{stds[0]}{stds[1]}</tr>' in page
    intervals = re.search(r"error x std 95 % interval \(cm\)</td><td>([\d.]+) \.\. ([\d.]+)", page)
    assert intervals and float(intervals[1]) <= float(stds[0][4:-5]) <= float(intervals[2])
    assert page.count("<svg") == 2  # the distributions overlaid, the per-hop series

    one = hopper("report", str(sim_log), str(tmp_path / "none.mcap"), "--out", str(out))
    assert one.returncode == 2 and one.stderr.startswith("hopper report: error: ")
