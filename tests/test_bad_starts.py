"""Bad starts, tried as a new user would: each ends in one clear line and exit 2 (or keeps
running and says what it waits for), with nothing left running and no traceback."""

from __future__ import annotations

import argparse
import json
import os
import re
import signal
import socket
import subprocess
import sys
import time

import pytest

from hopper.cli import build_parser
from tests.helpers import free_port, hopper


def _group_alive(pgid: int) -> bool:
    """Any live (not zombie) process left in process group PGID."""
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
        except (FileNotFoundError, ProcessLookupError):
            continue
        if int(fields[2]) == pgid and fields[0] != "Z":
            return True
    return False


def _one_error_line(result: subprocess.CompletedProcess, command: str) -> str:
    """The stderr's error line (argparse puts its usage first); no traceback."""
    assert "Traceback" not in result.stderr, result.stderr
    errors = [line for line in result.stderr.splitlines() if f"hopper {command}: error:" in line]
    assert len(errors) == 1, result.stderr
    return errors[0]


def test_demo_with_an_impossible_port_exits_2_at_once():
    t0 = time.monotonic()
    result = hopper("demo", "--port", "99999", "--headless", timeout=20)
    assert result.returncode == 2
    assert "99999 is not a port (0-65535" in _one_error_line(result, "demo")
    assert time.monotonic() - t0 < 10
    assert "Simulator:" not in result.stdout  # nothing was started


def test_station_with_a_negative_port_exits_2():
    result = hopper("station", "--port", "-1")
    assert result.returncode == 2
    assert "-1 is not a port" in _one_error_line(result, "station")


def test_demo_with_an_unknown_scenario_exits_2_before_starting_anything():
    result = hopper("demo", "--scenario", "moon", "--headless", timeout=20)
    assert result.returncode == 2
    line = _one_error_line(result, "demo")
    assert "unknown scenario 'moon'" in line and "flat" in line
    assert "Simulator:" not in result.stdout


def test_station_on_a_taken_port_exits_2_naming_it():
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        for command, *extra in (("station",), ("demo", "--headless")):
            result = hopper(command, "--port", str(port), *extra)
            assert result.returncode == 2, result.stderr
            assert f"port {port} is in use" in _one_error_line(result, command)
            assert "Simulator:" not in result.stdout and "viser" not in result.stdout


def test_ctrl_c_on_the_demo_is_clean_every_time():
    """Ctrl-C reaches the whole foreground process group (demo, simulator, station); 20
    tries, each must end with exit 130, an empty stderr and no process left."""
    for attempt in range(20):
        proc = subprocess.Popen(
            [sys.executable, "-m", "hopper", "demo", "--headless", "--port", "0"]
            + ["--listen", f"tcp/127.0.0.1:{free_port()}"],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            start_new_session=True,  # its own group, as a terminal's foreground job has
        )
        try:
            deadline = time.monotonic() + 60
            while time.monotonic() < deadline:
                line = proc.stdout.readline()
                if not line or line.startswith("Ground station: "):
                    break
            time.sleep(0.3 * (attempt % 5))  # at different moments of the run
            os.killpg(proc.pid, signal.SIGINT)
            _, err = proc.communicate(timeout=15)
        finally:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
        assert proc.returncode == 130, (attempt, err)
        assert err == "", (attempt, err)
        deadline = time.monotonic() + 5
        while _group_alive(proc.pid) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not _group_alive(proc.pid), attempt


def test_pub_names_the_missing_field():
    result = hopper("pub", "hopper/salto/cmd/mode", "{}")
    assert result.returncode == 2
    line = _one_error_line(result, "pub")
    assert "missing field(s) mode (one of stand, hop" in line


def test_echo_checks_its_key_as_pub_does():
    result = hopper("echo", "hopper/salto/nonsense", "--timeout", "1")
    assert result.returncode == 2
    line = _one_error_line(result, "echo")
    assert "no message travels on 'nonsense'" in line and "state" in line
    assert hopper("echo", "elsewhere/*", "--timeout", "1").returncode == 2


def test_echo_says_whether_a_robot_side_is_up():
    result = hopper(
        "echo",
        "hopper/salto/state",
        "--count",
        "1",
        "--timeout",
        "1",
        "--connect",
        f"tcp/127.0.0.1:{free_port()}",
    )
    assert result.returncode == 1
    assert "no robot side is up" in _one_error_line(result, "echo")


def test_echo_names_the_robots_that_are_up_and_why_a_key_may_be_quiet(procs):
    """A misspelt robot gets the names of those that are up and the key to echo instead; a
    key a live robot leaves silent by design (Acks answer commands) says so, not "check its
    output"."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    procs.add(subprocess.Popen([sys.executable, "-m", "hopper", "sim", "--listen", endpoint]))
    up = hopper(
        "echo", "hopper/salto/state", "--count", "1", "--timeout", "30", "--connect", endpoint
    )
    assert up.returncode == 0, up.stderr
    result = hopper(
        "echo", "hopper/salty/state", "--count", "1", "--timeout", "1", "--connect", endpoint
    )
    assert result.returncode == 1
    line = _one_error_line(result, "echo")
    assert "no robot side named 'salty' is up; up: salto" in line, line
    assert "hopper echo hopper/salto/state" in line, line
    quiet = hopper(
        "echo", "hopper/salto/ack", "--count", "1", "--timeout", "1", "--connect", endpoint
    )
    assert quiet.returncode == 1
    line = _one_error_line(quiet, "echo")
    assert "robot side salto is up; it answers commands" in line, line
    assert "check its output" not in line


def test_pub_prints_the_ack_and_warns_of_clamps(demo):
    hop = demo.hopper("pub", "hopper/salto/cmd/mode", '{"mode": "hop", "seq": 7}')
    assert hop.returncode == 0, hop.stderr
    assert hop.stdout.strip() == "Ack: hop accepted, mode hop"

    fast = demo.hopper("pub", "hopper/salto/cmd/velocity", '{"vx": 5}')
    assert fast.returncode == 0
    assert (
        "warning: vx 5 m/s is outside the robot's limits (|vx| <= 1.5 m/s): "
        "it will be clamped to 1.5 m/s" in fast.stderr
    )
    plain = demo.hopper("pub", "hopper/salto/cmd/velocity", '{"vx": 0.5}')
    assert "clamped" not in plain.stderr

    demo.hopper("pub", "hopper/salto/cmd/mode", '{"mode": "estop", "seq": 8}')
    refused = demo.hopper("pub", "hopper/salto/cmd/mode", '{"mode": "hop", "seq": 9}')
    assert refused.returncode == 1
    assert refused.stdout.startswith("Ack: hop refused, mode estop")


def test_experiment_json_is_the_whole_of_stdout_without_float_noise():
    result = hopper("experiment", "landing-limits", "--json", timeout=120)
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert len(lines) == 1  # progress went to stderr
    assert "angle limit" in result.stderr
    data = json.loads(lines[0])
    assert data["experiment"] == "landing-limits"
    for number in re.findall(r"-?\d+\.\d+", lines[0]):
        assert len(number.split(".")[1]) <= 6, number


def _options(parser: argparse.ArgumentParser, path: str):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _options(sub, f"{path} {name}")
        elif not isinstance(action, argparse._HelpAction) and action.help != argparse.SUPPRESS:
            yield path, action


def test_every_option_has_help_with_its_default_and_no_markup():
    parser = build_parser()
    seen = 0
    for path, action in _options(parser, "hopper"):
        name = "/".join(action.option_strings) or action.dest
        assert action.help, f"{path} {name} has no help"
        assert "`" not in action.help, f"{path} {name}: {action.help}"
        seen += 1
    assert seen > 100
    # The default is shown, from the formatter when the text does not say it already.
    text = parser._subparsers._group_actions[0].choices["emulate"].format_help()
    assert re.search(r"--seed SEED\s+random seed \(same seed, same run\) \(default 0\)", text)
    assert re.search(r"--loss LOSS\s+probability a frame is lost \(default 0.0\)", text)


def test_experiment_help_lines_are_whole_sentences():
    result = hopper("experiment", "--help")
    assert result.returncode == 0
    text = " ".join(result.stdout.split())
    assert "``" not in text
    assert "(thesis section 3.3, Fig. 3.7)" in text  # not cut at "Fig."
    assert "Run every experiment with its defaults and print the thesis-vs-ours table" in text


@pytest.mark.parametrize(
    "command",
    [
        ("sim", "--robot", "my robot/1"),
        ("demo", "--robot", "a/b"),
        ("station", "--robot", "a*"),
        ("record", "--robot", "x/y"),
        ("param", "list", "--robot", "x$"),
    ],
)
def test_a_bad_robot_id_is_one_line_and_exit_2(command):
    # issue 23: these ended in a traceback, or (record) recorded nothing and said nothing
    result = hopper(*command, timeout=30)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert lines[-1].startswith(f"hopper {command[0]}") and "must be one key chunk" in lines[-1]
    assert "Traceback" not in result.stderr
