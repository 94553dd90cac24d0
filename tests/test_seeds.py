"""``hopper experiment NAME --seeds A-B``: every seed's result and their statistics (issue 17)."""

from __future__ import annotations

import json
import statistics

import pytest

from tests.helpers import hopper


def test_seeds_give_per_seed_results_and_their_median():
    # a short dead-reckoning run: cheap, and its numbers differ from seed to seed
    res = hopper("experiment", "dead-reckoning", "--duration", "6", "--seeds", "0-2", timeout=60)
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout.splitlines()[-1])
    assert [r["seed"] for r in out["per_seed"]] == [0, 1, 2]
    assert out["seeds"] == [0, 1, 2]
    # one progress line per finished seed
    assert sum(line.startswith("seed ") for line in res.stderr.splitlines()) == 3
    summary = out["summary"]
    for key in ("drift_m", "pitch_err_std_deg", "hops"):
        values = [r[key] for r in out["per_seed"]]
        assert summary[key]["median"] == pytest.approx(statistics.median(values))
        assert summary[key]["p5"] <= summary[key]["median"] <= summary[key]["p95"]
    assert len({r["drift_m"] for r in out["per_seed"]}) > 1  # the seeds did differ
    assert summary["fell"] == {"true": sum(r["fell"] for r in out["per_seed"]), "of": 3}
    assert "seed" not in summary


@pytest.mark.parametrize("bad", ["5-2", "x", "1-2-3", "-3"])
def test_a_bad_seed_range_is_one_clear_error(bad):
    res = hopper("experiment", "landing-limits", f"--seeds={bad}", timeout=30)
    assert res.returncode == 2
    errors = [line for line in res.stderr.splitlines() if "error:" in line]
    assert len(errors) == 1 and "seed range" in errors[0] and repr(bad) in errors[0]
    assert res.stdout == ""


def test_seed_and_seeds_are_exclusive():
    res = hopper("experiment", "landing-limits", "--seed", "1", "--seeds", "0-1", timeout=30)
    assert res.returncode == 2
    assert "not allowed with" in res.stderr


_ALL_ONE_ROW = """
from sim2d.experiments import EXPERIMENTS, parse_experiment_args, summary

if __name__ == "__main__":
    row = [r for r in summary.ROWS if r[0] == "dead-reckoning"][0]
    summary.ROWS = (("dead-reckoning", ["--duration", "3"], row[2]),)
    args = parse_experiment_args("all", ["--seeds", "0-2", "--markdown"])
    print(EXPERIMENTS["all"].run(args)["markdown"])
"""


def test_all_over_seeds_tabulates_the_medians(tmp_path):
    import subprocess
    import sys

    script = tmp_path / "all_one_row.py"
    script.write_text(_ALL_ONE_ROW)
    res = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    table = res.stdout
    assert "| 200 s onboard only: fell | no (Fig. 3.7) | 0 of 3 seeds |" in table
    assert "`hopper experiment dead-reckoning --duration 3 --seeds 0-2 --json`" in table
