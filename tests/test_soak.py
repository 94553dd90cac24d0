"""A two-minute soak of the demo (``hopper bench soak``): real `hopper sim` and `hopper station`
processes, one headless Chromium driving by faked pad, sampled every 10 s.

Two minutes cannot show a slow leak, only a fast one. The bounds come from measured runs:

- the simulator's RSS is flat (< 0.03 MB/min after the first minute);
- the page's live JS heap (after a forced collection) stays within 23-26 MB over 10 minutes,
  rising and falling by up to 2.9 MB over about three minutes;
- the station is still warming up in the second minute: +1.3 to 1.8 MB/min at load 2-5,
  up to +4.2 MB/min at load 5-11 (2 cores), with or without plots; it levels off after
  about 5 minutes (+5 to 8 MB in all, then flat within ~1 MB over the next 5 minutes).

A decoded RobotState kept per message costs ~470 bytes: an unbounded queue of them grows
+5.6 MB/min at 200 Hz; one of the raw 62-byte payloads +1.1 MB/min. So the sim's bound
catches a per-message leak of 100 bytes or more, the page's one of ~540 bytes per state
(or of every plot update), but the station's only catches
one as big as a decoded state, and only just (its warm-up is too close): a slower station leak
needs the 30-minute soak (``hopper bench soak``). Per-hop leaks (1.5 Hz) need it too.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from benches.soak import CHROMIUM, SIM_RATE_HZ, bench_soak, growth

WARMUP_S = 60.0
SAMPLE_EVERY_S = 10.0
SIM_MAX_MB_PER_MIN = 0.75
"""The simulator's RSS, measured flat (< 0.03 MB/min): a 200 Hz leak of 100 bytes exceeds it."""
STATION_MAX_MB_PER_MIN = 6.0
"""The station's warm-up growth in the second minute, measured up to 4.2 MB/min on a loaded
machine; its warm-up plus an unbounded queue of decoded states (+5.6 MB/min) exceeds it."""
PAGE_HEAP_MAX_MB_PER_MIN = 6.5
"""The page's live JS heap after window.gc() has no trend over 10 minutes (23.2 MB at 1 min,
23.6 MB at 10, `hopper bench soak --minutes 10`) but rises by about 2 MB over its first two
to three minutes and swings by up to 2.9 MB over about three minutes later on, so the 60 s
fit here reads part of that as growth: +1.14, +2.73 and +4.64 MB/min in three runs (two of
them CI, the last at load 5-10), +0.6 MB/min at load 12-17 here. A page keeping each plot
update (~14 KB at 10 Hz) exceeds the bound: a 14 KB array kept every 0.1 s in the page
(8.4 MB/min) read +8.7 MB/min in this fit. Anything slower only the 30-minute bench tells
from that swing."""


def _mb_per_min(report: dict, series) -> float:
    g = growth(report["samples"], series, WARMUP_S)
    assert g["n"] >= 4, f"too few samples after the warm-up: {g}"
    return g["per_hour"] / 60.0


@pytest.mark.browser
@pytest.mark.timeout(400)
def test_two_minute_soak_grows_nothing_without_bound() -> None:
    if not Path(CHROMIUM).exists():
        pytest.fail(f"{CHROMIUM} not found: install Debian's chromium (apt-get install chromium)")
    r = bench_soak(minutes=2.0, sample_every_s=SAMPLE_EVERY_S, warmup_s=WARMUP_S, chromium=CHROMIUM)
    load = (r["load_start"]["load_1min"], r["load_end"]["load_1min"])
    assert r["ended"] == "completed", (r["ended"], r["exit_codes"])
    samples = r["samples"]
    assert len(samples) >= 11

    totals = r["totals"]
    # States go with Zenoh's congestion control "drop", by design: a slow subscriber never
    # stalls the robot side. On a loaded 2-core CI machine one state in ~24,000 was once
    # lost this way; more than one in 10,000 is a fault, and so is any reordering.
    # (The 30-minute `hopper bench soak` on a quiet machine targets none.)
    assert totals["state_out_of_order"] == 0, totals
    assert totals["state_missing"] <= max(1, totals["state"] // 10_000), (totals, load)
    assert totals["hop_seq_gaps"] == 0, totals
    assert totals["falls"] == 0, totals
    assert totals["error_lines"] == 0, r["error_texts"]

    # The robot side keeps its rate and the pad really drives it, all along.
    rates = [s["state_hz"] for s in samples]
    assert sum(rates) / len(rates) == pytest.approx(SIM_RATE_HZ, rel=0.05), (rates, load)
    # every sample flowing; a dip of one sample is the machine (a CI run at load 7.7-10, in
    # 15 s samples: 159 Hz once, the rest 190-200 Hz), and the rate is the bench's to judge
    # (200.0 Hz in every minute of a 30-minute run on a quiet machine, docs/benchmarks.md)
    assert min(rates) > 0.5 * SIM_RATE_HZ, (rates, load)
    assert all(s["cmd_hz"] > 5.0 for s in samples), [s["cmd_hz"] for s in samples]
    assert totals["moving_commands"] > 0
    assert all(s["hop_hz"] > 0.5 for s in samples), [s["hop_hz"] for s in samples]
    assert all(s["page"]["link_alive"] for s in samples)

    sim = _mb_per_min(r, lambda s: s["procs"]["sim"]["rss_mb"])
    station = _mb_per_min(r, lambda s: s["procs"]["station"]["rss_mb"])
    heap = _mb_per_min(r, lambda s: s["page"]["js_heap_mb"])
    assert sim < SIM_MAX_MB_PER_MIN, (sim, load)
    assert station < STATION_MAX_MB_PER_MIN, (station, load)
    heaps = [(s["t_s"], round(s["page"]["js_heap_mb"], 2)) for s in samples]
    assert heap < PAGE_HEAP_MAX_MB_PER_MIN, (heap, load, heaps)
    late = [s["page"]["dom_nodes"] for s in samples if s["t_s"] >= WARMUP_S]
    assert max(late) - min(late) <= 50, late  # no DOM element added per message
