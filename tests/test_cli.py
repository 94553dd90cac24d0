"""The `hopper` command's contract that needs no robot: help, input errors, timeouts."""

from __future__ import annotations

import json

import pytest

from tests.helpers import free_port, hopper

SUBCOMMANDS = ["demo", "sim", "station", "echo", "pub", "bench"]


@pytest.mark.parametrize("sub", SUBCOMMANDS)
def test_every_subcommand_has_help(sub):
    result = hopper(sub, "--help")
    assert result.returncode == 0
    assert "usage: hopper " + sub in result.stdout


@pytest.mark.parametrize(
    ("payload", "message"),
    [
        ("{vx: 0.5}", "not valid JSON"),
        ('{"vx": 0.5, "speed": 2}', "unknown field(s) speed"),
        ('{"vx": "fast"}', "VelocityCommand.vx: expected a number"),
        ('{"vx": NaN}', "NaN is not a finite number"),
        ('{"vz": Infinity}', "Infinity is not a finite number"),
        ('{"vx": 1e39}', "does not fit a 32-bit float"),
        ("[1, 2]", "expected a JSON object"),
    ],
)
def test_pub_bad_json_exits_2_with_a_message(payload, message):
    result = hopper("pub", "hopper/salto/cmd/velocity", payload)
    assert result.returncode == 2
    assert message in result.stderr


def test_pub_unknown_topic_exits_2():
    result = hopper("pub", "hopper/salto/cmd/fly", "{}")
    assert result.returncode == 2
    assert "no message travels on 'cmd/fly'" in result.stderr


def test_pub_mode_names_are_checked():
    result = hopper("pub", "hopper/salto/cmd/mode", '{"mode": "fly"}')
    assert result.returncode == 2
    assert "is not one of" in result.stderr


def test_echo_times_out_with_exit_1_when_no_robot():
    endpoint = f"tcp/127.0.0.1:{free_port()}"  # nothing listens there
    result = hopper(
        "echo", "hopper/salto/state", "--count", "1", "--timeout", "1.5", "--connect", endpoint
    )
    assert result.returncode == 1
    assert "timeout: 0 of 1 messages" in result.stderr


def test_bench_reports_each_number_beside_its_baseline():
    # Numbers only: speed is judged by reading them, never asserted here.
    result = hopper("bench", "--seconds", "0.5", "--json", "--port", str(free_port()))
    assert result.returncode == 0, result.stderr
    numbers = json.loads(result.stdout.splitlines()[-1])
    assert set(numbers) == {
        "realtime_factor",
        "reference_realtime_factor",
        "floor_realtime_factor",
        "ratio",
        "cpu_realtime_factor",
        "cpu_floor_realtime_factor",
        "python_loop_realtime_factor",
        "compiled_loop",
        "physics_realtime_factor",
        "chipmunk_realtime_factor",
        "codec_state_round_trip_us",
        "zenoh_cmd_latency_p50_us",
        "zenoh_cmd_latency_p99_us",
        "zenoh_same_session_p50_us",
    }
    assert numbers.pop("compiled_loop") == 1.0  # this machine has a C compiler
    assert all(v > 0 for v in numbers.values())


def test_sim_unknown_scenario_exits_2_naming_the_known_ones():
    result = hopper("sim", "--scenario", "moon", "--listen", f"tcp/127.0.0.1:{free_port()}")
    assert result.returncode == 2
    assert (
        "unknown scenario 'moon'; known: chair-desk, flat, foam, moving-platform, step, targets"
        in result.stderr
    )


def test_sim_on_a_busy_endpoint_says_so():
    import socket

    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        result = hopper("sim", "--listen", f"tcp/127.0.0.1:{port}")
    assert result.returncode == 2
    assert "Address already in use" in result.stderr
    assert "Traceback" not in result.stderr


def test_every_experiment_flag_reaches_a_field_of_its_typed_options():
    """`hopper experiment NAME` builds NAME's frozen Options from its flags at the command's
    edge (no argparse.Namespace reaches an experiment): a flag without a field would be
    silently dropped, and a field's default is its flag's."""
    import argparse
    import dataclasses

    from sim2d.experiments import EXPERIMENTS, add_experiment_arguments, flags_without_a_field

    for name, entry in EXPERIMENTS.items():
        parser = argparse.ArgumentParser()
        add_experiment_arguments(parser, name)
        assert flags_without_a_field(parser, entry.Options) == [], name
        defaults = entry.options(parser.parse_args([]))
        assert dataclasses.is_dataclass(defaults) and isinstance(defaults, entry.Options)
        assert defaults == entry.Options(), name  # the flags' defaults are the fields'
        with pytest.raises(dataclasses.FrozenInstanceError):
            defaults.seed = 1  # type: ignore[misc]
