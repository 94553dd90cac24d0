"""The radio processes started against a serial port that is not there: ``hopper xbee`` says
so once, keeps running, reports the link down and connects when the port appears;
``hopper emulate`` says what is wrong in one line and exits 2. Real commands, real ptys, real
Zenoh sessions on free loopback ports."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import threading
import time
import tty
from pathlib import Path

import pytest

from robot_link import LinkStats, Topics, decode, open_session, operator_side_config
from robot_link.radio._link import Framing
from robot_link.radio._payloads import SETPOINTS, decode_radio
from tests.helpers import child_pids, free_port, pid_alive

TOPICS = Topics("salto")


def _hopper(*args: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "hopper", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


class Lines:
    """A process's stderr, line by line, read in a thread (so the pipe never fills)."""

    def __init__(self, stream) -> None:
        self.lines: list[str] = []
        self._thread = threading.Thread(target=self._read, args=(stream,), daemon=True)
        self._thread.start()

    def _read(self, stream) -> None:
        for line in stream:
            self.lines.append(line.rstrip("\n"))

    def wait_for(self, text: str, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        while not any(text in line for line in self.lines):
            assert time.monotonic() < deadline, f"no {text!r} on stderr; got {self.lines}"
            time.sleep(0.05)

    def join(self) -> None:
        self._thread.join(timeout=5)


def _port_is_free(endpoint: str) -> bool:
    host, port = endpoint.removeprefix("tcp/").rsplit(":", 1)
    with socket.socket() as s:
        try:
            s.bind((host, int(port)))
        except OSError:
            return False
    return True


def _stop(proc: subprocess.Popen) -> int:
    kids = child_pids(proc.pid)
    proc.terminate()
    try:
        rc = proc.wait(timeout=10)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        raise AssertionError("the process did not stop on SIGTERM") from None
    assert not any(pid_alive(k) for k in kids)
    return rc


def test_xbee_without_its_port_says_so_keeps_running_and_connects_when_it_appears(tmp_path):
    port = tmp_path / "ttyXBEE"  # not there yet: a USB radio not plugged in
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    adapter = _hopper("xbee", "--serial", str(port), "--listen", endpoint)
    err = Lines(adapter.stderr)
    master = slave = None
    try:
        missing = f"hopper xbee: serial port {port} not found; retrying every 0.5 s"
        err.wait_for(missing, 30)
        with open_session(operator_side_config(connect=endpoint)) as session:
            links: list[LinkStats] = []
            session.declare_subscriber(
                TOPICS.link, lambda s: links.append(decode(s.payload.to_bytes(), LinkStats))
            )
            # a few link reports (2 Hz) while the port is missing: down, and nothing "sent"
            deadline = time.monotonic() + 15
            while len(links) < 4:
                assert time.monotonic() < deadline, "no link stats from the adapter"
                time.sleep(0.05)
            for stats in links:
                assert not stats.connected and not stats.alive
                assert stats.tx_bytes_per_s == 0.0 and stats.bytes_per_s == 0.0
                assert stats.serial_error == f"serial port {port} not found"
            # the station's HUD says why
            from groundstation._hud import link_lines
            from groundstation._link import RobotLink

            station_link = RobotLink(session, "salto")
            try:
                while station_link.status().radio is None:
                    assert time.monotonic() < deadline, "no link stats at the station"
                    time.sleep(0.05)
                radio = next(
                    line
                    for line in link_lines(station_link.status(), None, None)
                    if line.startswith("Radio:")
                )
            finally:
                station_link.close()
            assert f"**NO TELEMETRY** (**serial port {port} not found**, retrying)" in radio
            assert "0.0 kB/s out" in radio
            # said once, not once per retry (the adapter has retried several times by now)
            assert err.lines.count(missing) == 1, err.lines
            assert adapter.poll() is None

            # the radio is plugged in: the port appears (a pty behind the same path)
            master, slave = os.openpty()
            tty.setraw(slave)
            os.set_blocking(master, False)
            os.symlink(os.ttyname(slave), port)
            err.wait_for(f"hopper xbee: serial port {port} open", 10)
            framing = Framing("2", "module", legacy=True)
            got: list[str] = []
            deadline = time.monotonic() + 10
            while "setpoints" not in got:  # the brain's 50 Hz setpoints reach the radio
                assert time.monotonic() < deadline, "nothing written to the port"
                try:
                    data = os.read(master, 4096)
                except BlockingIOError:
                    time.sleep(0.02)
                    continue
                got += [decode_radio(p)[0].name for p, _ in framing.unwrap(data)]
            assert SETPOINTS.name in got
            n = len(links)
            while not (len(links) > n + 1 and links[-1].connected):
                assert time.monotonic() < deadline, links[-1]
                time.sleep(0.05)
            stats = links[-1]
            assert stats.serial_error == "" and stats.tx_bytes_per_s > 0
            assert not stats.alive  # nothing behind the radio answers: no telemetry
    finally:
        rc = _stop(adapter)
        err.join()
        for fd in (master, slave):
            if fd is not None:
                os.close(fd)
    assert rc in (0, 130), err.lines
    assert not any("Traceback" in line for line in err.lines), err.lines
    assert err.lines.count(missing) == 1, err.lines
    assert _port_is_free(endpoint)


def _run_to_exit(*args: str, timeout: float = 60) -> tuple[subprocess.CompletedProcess, int]:
    proc = _hopper(*args)
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
        raise AssertionError(f"hopper {' '.join(args)} did not exit") from None
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err), proc.pid


@pytest.mark.parametrize(
    ("where", "reason"),
    [
        ("missing", "No such file or directory"),
        ("directory", "Is a directory"),
        ("regular file", "not a serial port (Inappropriate ioctl for device)"),
    ],
)
def test_emulate_on_a_bad_port_says_why_in_one_line_and_exits_2(tmp_path, where, reason):
    path = {
        "missing": tmp_path / "does-not-exist",
        "directory": tmp_path,
        "regular file": tmp_path / "notes.txt",
    }[where]
    if where == "regular file":
        path.write_text("not a radio\n")
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    done, pid = _run_to_exit("emulate", "--serial", str(path), "--listen", endpoint)
    assert done.returncode == 2
    assert done.stderr == f"hopper emulate: error: serial port {path}: {reason}\n"
    assert done.stdout == ""
    assert not pid_alive(pid)
    assert _port_is_free(endpoint)  # no Zenoh session left listening


@pytest.mark.parametrize(
    ("args", "line"),
    [
        (("--scenario", "moon"), "hopper emulate: error: unknown scenario 'moon'; known: "),
        (("--loss", "1.5"), "hopper emulate: error: --loss 1.5 is not a probability in 0..1"),
        (("--baud", "-9600"), "hopper emulate: error: --baud -9600: Not a valid baudrate"),
    ],
)
def test_emulate_bad_arguments_are_one_line_and_exit_2(args, line):
    done, pid = _run_to_exit("emulate", "--pty", "--listen", f"tcp/127.0.0.1:{free_port()}", *args)
    assert done.returncode == 2
    assert done.stderr.startswith(line) and done.stderr.count("\n") == 1, done.stderr
    assert "SERIAL" not in done.stdout  # stopped before making a pty
    assert not pid_alive(pid)


@pytest.mark.parametrize(
    ("args", "line"),
    [
        (("--dest", "robot"), "hopper xbee: error: --dest 'robot' is not a 16-bit address"),
        (("--dest", "0x10000"), "hopper xbee: error: --dest '0x10000' is not a 16-bit address"),
        (("--baud", "-1"), "hopper xbee: error: --baud -1: Not a valid baudrate"),
    ],
)
def test_xbee_bad_arguments_are_one_line_and_exit_2(tmp_path, args, line):
    port = str(Path(tmp_path) / "ttyXBEE")
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    done, pid = _run_to_exit("xbee", "--serial", port, "--listen", endpoint, *args)
    assert done.returncode == 2
    assert done.stderr.startswith(line) and done.stderr.count("\n") == 1, done.stderr
    assert not pid_alive(pid)
    assert _port_is_free(endpoint)
