"""`hopper secure init` and its files on loopback: TLS, user-password and access control
between a router, the robot side, a pilot and a watcher (all real `hopper` processes)."""

from __future__ import annotations

import json
import re
import stat
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest
import zenoh

from tests.fixtures import launch_chromium, open_page
from tests.helpers import free_port, hopper, start_station, stop_process_tree

SECRETS = ["ca-key.pem", "router-key.pem", "users.txt", "router.json5"] + [
    f"{u}.json5" for u in ("robot", "pilot", "watcher")
]


@dataclass
class Setup:
    dir: Path
    port: int
    procs: list[subprocess.Popen]

    def cfg(self, name: str) -> str:
        return str(self.dir / f"{name}.json5")

    def state(self, who: str = "watcher") -> dict:
        result = hopper(
            "echo",
            "hopper/salto/state",
            "--count",
            "1",
            "--timeout",
            "20",
            "--json",
            "--zenoh-config",
            self.cfg(who),
        )
        assert result.returncode == 0, result.stderr
        return json.loads(result.stdout)


def _init(dir: Path, *extra: str) -> subprocess.CompletedProcess:
    return hopper("secure", "init", str(dir), *extra)


@pytest.fixture(scope="module")
def setup(tmp_path_factory) -> Iterator[Setup]:
    dir = tmp_path_factory.mktemp("secure")
    port = free_port()
    result = _init(dir, "--port", str(port))
    assert result.returncode == 0, result.stderr
    procs: list[subprocess.Popen] = []
    try:
        router = subprocess.Popen(
            [sys.executable, "-m", "hopper", "router", "--zenoh-config", str(dir / "router.json5")],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        procs.append(router)
        line = router.stdout.readline()
        assert line.strip() == f"Router: listening on tls/127.0.0.1:{port} (TLS)", line
        sim = subprocess.Popen(
            [sys.executable, "-m", "hopper", "sim", "--rate", "50"]
            + ["--zenoh-config", str(dir / "robot.json5")],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        procs.append(sim)
        assert sim.stdout.readline().startswith("Simulator:")
        yield Setup(dir, port, procs)
    finally:
        for p in reversed(procs):
            stop_process_tree(p)


def test_init_writes_the_files_secrets_600_and_configs_zenoh_accepts(tmp_path):
    from cryptography import x509

    result = _init(tmp_path / "s", "--host", "robot.lab", "--host", "192.168.7.10")
    assert result.returncode == 0, result.stderr
    d = tmp_path / "s"
    for name in SECRETS:
        assert stat.S_IMODE((d / name).stat().st_mode) == 0o600, name
    for name in ("ca.pem", "router-cert.pem"):
        assert stat.S_IMODE((d / name).stat().st_mode) & 0o077 == 0o044, name
    for name in ("router", "robot", "pilot", "watcher"):
        zenoh.Config.from_file(str(d / f"{name}.json5"))  # rejects unknown keys
    cert = x509.load_pem_x509_certificate((d / "router-cert.pem").read_bytes())
    san = cert.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    assert san.get_values_for_type(x509.DNSName) == ["robot.lab"]
    assert [str(ip) for ip in san.get_values_for_type(x509.IPAddress)] == ["192.168.7.10"]
    router = json.loads((d / "router.json5").read_text().split("\n", 2)[2])
    assert router["mode"] == "router"
    assert router["listen"]["endpoints"] == ["tls/192.168.7.10:7446"]  # the IP, not the name
    assert router["access_control"]["default_permission"] == "deny"
    users = dict(line.split(":", 1) for line in (d / "users.txt").read_text().splitlines())
    assert set(users) == {"robot", "pilot", "watcher"} and len(set(users.values())) == 3
    pilot = json.loads((d / "pilot.json5").read_text().split("\n", 3)[3])
    assert pilot["connect"]["endpoints"] == ["tls/robot.lab:7446"]
    assert pilot["transport"]["auth"]["usrpwd"] == {"user": "pilot", "password": users["pilot"]}
    robot = json.loads((d / "robot.json5").read_text().split("\n", 3)[3])
    assert robot["connect"]["endpoints"] == ["tls/192.168.7.10:7446"]
    # A second init into the same folder would lock every machine out: refused.
    again = _init(d)
    assert again.returncode == 2 and "--force" in again.stderr


def test_the_robot_streams_to_a_watcher_over_tls(setup):
    state = setup.state("watcher")
    assert state["mode"] == "hop"
    info = hopper("echo", "hopper/salto/info", "--zenoh-config", setup.cfg("watcher"))
    assert info.returncode == 0, info.stderr
    assert json.loads(info.stdout)["kind"] == "simulator"


def test_a_watcher_cannot_command_and_a_pilot_can(setup):
    before = setup.state()
    assert before["mode"] == "hop" and before["cmd_vx"] == 0
    # The watcher's publications are dropped at the router (access control is silent):
    # whatever `hopper pub` reports, the robot shows no effect.
    for key, body in (
        ("hopper/salto/cmd/velocity", '{"vx": 0.8}'),
        ("hopper/salto/cmd/mode", '{"mode": "stand"}'),
    ):
        result = hopper(
            "pub",
            key,
            body,
            "--rate",
            "20",
            "--duration",
            "1",
            "--zenoh-config",
            setup.cfg("watcher"),
        )
        print("watcher pub:", result.returncode, result.stdout.strip(), result.stderr.strip())
        # ... and it says why: the router dropped it, and which user lacks which right
        assert result.returncode == 1
        assert "the router's access control drops it: user 'watcher'" in result.stderr
        assert "may not query on hopper/salto/cmd/lease" in result.stderr
    after = setup.state()
    assert after["mode"] == "hop" and after["cmd_vx"] == 0, after
    # The pilot's mode change is accepted (and answered: the Ack crosses back).
    result = hopper(
        "pub", "hopper/salto/cmd/mode", '{"mode": "stand"}', "--zenoh-config", setup.cfg("pilot")
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith("Ack: stand accepted"), result.stdout
    deadline = time.monotonic() + 20
    while setup.state()["mode"] != "stand":
        assert time.monotonic() < deadline, "the robot never stood"
    back = hopper(
        "pub", "hopper/salto/cmd/mode", '{"mode": "hop"}', "--zenoh-config", setup.cfg("pilot")
    )
    assert back.returncode == 0, back.stderr


def test_a_watcher_s_estop_latches_the_robot_through_the_tls_router(setup):
    """Invariant 10: watchers may put E-stops (cmd/estop) and nothing else; a watcher's E-stop
    latches the robot through the router over TLS, its clear does not (it cannot even ask for
    the lease), the pilot's does."""
    watcher, pilot = setup.cfg("watcher"), setup.cfg("pilot")
    stop = hopper("pub", "hopper/salto/cmd/mode", '{"mode": "estop"}', "--zenoh-config", watcher)
    assert stop.returncode == 0, (stop.stdout, stop.stderr)
    assert stop.stdout.startswith("Ack: estop accepted"), stop.stdout
    assert setup.state()["estop"] is True
    clear = '{"mode": "clear_estop"}'
    refused = hopper("pub", "hopper/salto/cmd/mode", clear, "--zenoh-config", watcher)
    assert refused.returncode != 0
    assert setup.state()["estop"] is True
    cleared = hopper("pub", "hopper/salto/cmd/mode", clear, "--zenoh-config", pilot)
    assert cleared.returncode == 0, (cleared.stdout, cleared.stderr)
    assert setup.state()["estop"] is False
    back = hopper("pub", "hopper/salto/cmd/mode", '{"mode": "hop"}', "--zenoh-config", pilot)
    assert back.returncode == 0, back.stderr


def _one_error_line(result: subprocess.CompletedProcess, command: str) -> str:
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith(f"hopper {command}: error: "), lines[0]
    return lines[0]


def test_a_wrong_password_is_refused_and_says_so(setup, tmp_path):
    text = Path(setup.cfg("watcher")).read_text()
    bad = tmp_path / "bad.json5"
    bad.write_text(re.sub(r'"password": "[^"]+"', '"password": "not-the-password"', text))
    result = hopper("echo", "hopper/salto/state", "--count", "1", "--zenoh-config", str(bad))
    assert result.returncode == 2
    line = _one_error_line(result, "echo")
    assert "refused user 'watcher'" in line and "wrong password" in line, line


def test_a_client_without_the_ca_is_refused_and_says_so(setup, tmp_path):
    text = Path(setup.cfg("watcher")).read_text()
    no_ca = tmp_path / "no-ca.json5"
    no_ca.write_text(re.sub(r'"root_ca_certificate_base64": "[^"]+",', "", text))
    result = hopper("echo", "hopper/salto/state", "--count", "1", "--zenoh-config", str(no_ca))
    assert result.returncode == 2
    line = _one_error_line(result, "echo")
    assert "certificate" in line and "not trusted" in line, line
    # Another setup's CA is no better.
    other = tmp_path / "other"
    assert _init(other, "--port", str(setup.port)).returncode == 0
    result = hopper(
        "echo",
        "hopper/salto/state",
        "--count",
        "1",
        "--zenoh-config",
        str(other / "watcher.json5"),
    )
    assert result.returncode == 2
    assert "not trusted" in _one_error_line(result, "echo")


def test_plain_tcp_cannot_talk_to_the_tls_router(setup):
    result = hopper(
        "echo",
        "hopper/salto/state",
        "--count",
        "1",
        "--timeout",
        "3",
        "--connect",
        f"tcp/127.0.0.1:{setup.port}",
    )
    assert result.returncode != 0
    assert "RobotState" not in result.stdout


# -- the page's access token (groundstation/tls.py) --------------------------------------


def test_check_request_passes_the_cookie_redirects_the_query_and_denies_the_rest():
    from groundstation.tls import check_request

    def req(target: str, *headers: str) -> bytes:
        return ("\r\n".join([f"GET {target} HTTP/1.1", "Host: x", *headers]) + "\r\n\r\n").encode()

    t, port = "s3cret", 8080
    assert check_request(req("/", f"Cookie: a=b; hopper_token_{port}={t}"), t, port) == (
        "pass",
        None,
    )
    assert check_request(req("/", f"Cookie: hopper_token_{port}=nope"), t, port)[0] == "deny"
    assert check_request(req("/", f"Cookie: hopper_token_9999={t}"), t, port)[0] == "deny"
    assert check_request(req(f"/?x=1&token={t}"), t, port) == ("redirect", "/?x=1")
    assert check_request(req(f"/?token={t}"), t, port) == ("redirect", "/")
    assert check_request(req("/?token=nope"), t, port)[0] == "deny"
    assert check_request(req("/"), t, port)[0] == "deny"
    ws = req(f"/?token={t}", "Upgrade: websocket", "Connection: Upgrade")
    assert check_request(ws, t, port)[0] == "pass"
    assert check_request(req("/", "Upgrade: websocket"), t, port)[0] == "deny"
    assert check_request(b"\x16\x03\x01garbage\r\n\r\n", t, port)[0] == "deny"


def _start_station(*extra: str) -> tuple[subprocess.Popen, str]:
    return start_station(
        "--no-record",
        "--robot",
        "salto",
        "--connect",
        f"tcp/127.0.0.1:{free_port()}",
        *extra,
        stderr=subprocess.PIPE,
    )


def _get(url: str) -> tuple[int, str]:
    import ssl
    import urllib.error
    import urllib.request

    ctx = ssl.create_default_context()
    ctx.check_hostname, ctx.verify_mode = False, ssl.CERT_NONE
    try:
        with urllib.request.urlopen(url, timeout=15, context=ctx) as r:
            return r.status, r.read().decode(errors="replace")
    except urllib.error.HTTPError as exc:
        return exc.code, exc.read().decode(errors="replace")


def _raw_websocket_upgrade(host: str, port: int, tls: bool) -> str:
    """The status line a websocket upgrade without the token gets."""
    import socket
    import ssl

    sock = socket.create_connection((host, port), timeout=10)
    if tls:
        ctx = ssl.create_default_context()
        ctx.check_hostname, ctx.verify_mode = False, ssl.CERT_NONE
        sock = ctx.wrap_socket(sock, server_hostname=host)
    with sock:
        sock.sendall(
            b"GET / HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
            b"Sec-WebSocket-Version: 13\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n\r\n"
        )
        return sock.recv(4096).decode(errors="replace").split("\r\n")[0]


@pytest.fixture
def station_cert(tmp_path) -> tuple[str, str]:
    from robot_link.secure import make_certificates

    _, _, cert, key = make_certificates(["localhost", "127.0.0.1"])
    (tmp_path / "cert.pem").write_bytes(cert)
    (tmp_path / "key.pem").write_bytes(key)
    return str(tmp_path / "cert.pem"), str(tmp_path / "key.pem")


@pytest.mark.browser
@pytest.mark.parametrize("tls", [False, True], ids=["http", "https"])
def test_the_page_opens_with_its_token_and_refuses_without(tls, station_cert):
    extra = ["--token", "tok-en_123"] + (
        ["--cert", station_cert[0], "--key", station_cert[1]] if tls else []
    )
    station, url = _start_station(*extra)
    try:
        scheme = "https" if tls else "http"
        m = re.fullmatch(rf"{scheme}://127\.0\.0\.1:(\d+)/\?token=tok-en_123", url)
        assert m, url
        port = int(m.group(1))
        bare = f"{scheme}://127.0.0.1:{port}/"
        status, body = _get(bare)
        assert status == 403 and "?token=" in body, (status, body[:200])
        assert _get(f"{bare}?token=wrong")[0] == 403
        assert _raw_websocket_upgrade("127.0.0.1", port, tls).startswith("HTTP/1.1 403")

        with launch_chromium() as browser:
            page = browser.new_context(ignore_https_errors=True).new_page()
            page.goto(url)
            # The panel comes over viser's websocket: it passed the door with the cookie.
            page.get_by_role("button", name="E-STOP", exact=True).wait_for(timeout=30_000)
            assert page.url == bare  # the token left the address bar
            if tls:
                assert page.evaluate("window.isSecureContext") is True
            # A page without the token in another context is refused.
            other = browser.new_context(ignore_https_errors=True).new_page()
            response = other.goto(bare)
            assert response.status == 403
            assert "needs its access token" in other.content()
    finally:
        stop_process_tree(station)


def test_loopback_needs_no_token():
    station, url = _start_station()
    try:
        assert "token" not in url
        assert _get(url)[0] == 200
    finally:
        stop_process_tree(station)


@pytest.mark.browser
def test_a_pilot_station_commands_and_a_watcher_station_only_watches(setup):
    """Stations on the secure files, in headless Chromium: both see the robot; the pilot's
    mode buttons are answered, the watcher's page never gets the lease (its lease request
    is dropped at the router), so its command buttons stay disabled."""

    with launch_chromium() as browser:
        for who in ("pilot", "watcher"):
            station, url = _start_station_with(setup.cfg(who))
            try:
                page = open_page(browser, url, pad=False)  # waits for "Link: ALIVE"
                stand = page.get_by_role("button", name="Stand", exact=True)
                if who == "pilot":
                    stand.click()
                    page.get_by_text("Last ack: accepted to stand").wait_for(timeout=20_000)
                    page.get_by_role("button", name="Hop", exact=True).click()
                    page.get_by_text("Last ack: accepted to hop").wait_for(timeout=20_000)
                else:
                    page.wait_for_timeout(3000)
                    assert stand.is_disabled()
                    assert setup.state()["mode"] == "hop"
            finally:
                stop_process_tree(station)


def _start_station_with(config: str) -> tuple[subprocess.Popen, str]:
    return start_station(
        "--no-record", "--robot", "salto", "--zenoh-config", config, stderr=subprocess.PIPE
    )
