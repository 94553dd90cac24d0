"""The page answers only its own origin (docs/architecture.md, "Safety rules", "The page";
groundstation/_viser_origin.py): real `hopper sim` and `hopper station` processes on
loopback, a plain websocket client and raw HTTP requests, headless Chromium, and the relay
in front of viser (token and TLS), whose backend port answers nothing without it."""

from __future__ import annotations

import http.server
import socket
import ssl
import subprocess
import sys
import threading
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass

import msgspec
import pytest
import viser
import zstandard
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

from tests.fixtures import CHROMIUM_ARGS, launch_chromium
from tests.helpers import free_port, listening_ports, stop_process_tree

EVIL = "http://evil.example"
SUBPROTOCOL = f"viser-v{viser.__version__}"
"""viser's client offers its version as the subprotocol; the server closes on any other."""


OPEN_TIMEOUT = 30.0
"""Seconds for a websocket handshake, answered or refused: the station's threads share two
cores with the simulator, a second station and whatever else runs."""


@dataclass
class Rig:
    """`hopper sim` and a loopback `hopper station` for it."""

    url: str
    sim_endpoint: str


def _station(*args: str) -> tuple[subprocess.Popen, str]:
    """A `hopper station` for salto (no flight log) and the URL it printed."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "hopper", "station", "--port", str(free_port()), "--no-record"]
        + ["--robot", "salto", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    line = next((x for x in proc.stdout if x.startswith("Ground station: ")), None)
    if line is None:
        stop_process_tree(proc)
        raise AssertionError(f"station printed no URL: {proc.stderr.read()}")
    return proc, line.split(": ", 1)[1].strip()


@pytest.fixture(scope="module")
def rig() -> Iterator[Rig]:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    sim = subprocess.Popen(
        [sys.executable, "-m", "hopper", "sim", "--rate", "50", "--listen", endpoint],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    station = None
    try:
        assert sim.stdout.readline().startswith("Simulator:")
        station, url = _station("--connect", endpoint)
        yield Rig(url, endpoint)
    finally:
        for p in (station, sim):
            if p is not None:
                stop_process_tree(p)


def _port(url: str) -> int:
    return int(url.rstrip("/").split("?")[0].rstrip("/").rsplit(":", 1)[1])


def _no_verify() -> ssl.SSLContext:
    ctx = ssl.create_default_context()
    ctx.check_hostname, ctx.verify_mode = False, ssl.CERT_NONE
    return ctx


def _http(port: int, target: str = "/", *headers: str, tls: bool = False) -> tuple[int, str]:
    """A raw GET (headers exactly as given, Host included): status code and body."""
    sock = socket.create_connection(("127.0.0.1", port), timeout=OPEN_TIMEOUT)
    if tls:
        sock = _no_verify().wrap_socket(sock, server_hostname="127.0.0.1")
    with sock:
        lines = [f"GET {target} HTTP/1.1", *headers]
        if not any(h.lower().startswith("connection:") for h in headers):
            lines.append("Connection: close")
        sock.sendall(("\r\n".join(lines) + "\r\n\r\n").encode())
        data = b""
        while chunk := sock.recv(65536):
            data += chunk
    head, _, body = data.partition(b"\r\n\r\n")
    return int(head.split(b" ", 2)[1]), body.decode(errors="replace")


def _upgrade(port: int, target: str, *headers: str, tls: bool = False) -> tuple[int, str]:
    """A raw websocket handshake request (as viser's page sends it, plus HEADERS): the
    status code and body of its answer. (websockets' own client over TLS now and then sees a
    refused handshake's connection end before its 403: a raw socket reads it whole.)"""
    return _http(
        port,
        target,
        *headers,
        "Upgrade: websocket",
        "Connection: Upgrade",
        "Sec-WebSocket-Version: 13",
        "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==",
        f"Sec-WebSocket-Protocol: {SUBPROTOCOL}",
        tls=tls,
    )


def _messages(frame: bytes) -> list[dict]:
    """The viser messages of one websocket frame (viser's wire format: two sizes, zstd
    msgpack, raw buffers)."""
    size, packed = int.from_bytes(frame[:8], "little"), int.from_bytes(frame[8:16], "little")
    inner = zstandard.ZstdDecompressor().decompress(frame[16 : 16 + packed], size)
    return msgspec.msgpack.decode(inner)["messages"]


def _robot_moves(url: str, origin: str | None, *, tls: bool = False) -> bool:
    """Open viser's websocket at URL with ORIGIN (None: no Origin header) and read until the
    robot's pose arrives: True, or raise (a refused handshake raises InvalidStatus)."""
    ws_url = url.replace("http", "ws", 1)
    kwargs = {"ssl": _no_verify()} if tls else {}
    with connect(
        ws_url, origin=origin, subprotocols=[SUBPROTOCOL], open_timeout=OPEN_TIMEOUT, **kwargs
    ) as ws:
        for _ in range(500):
            for msg in _messages(ws.recv(timeout=OPEN_TIMEOUT)):
                if msg.get("type") == "SetPositionMessage" and msg.get("name") == "/robot":
                    return True
    raise AssertionError("no robot pose in 500 frames")


def _refused(url: str, origin: str | None, *, tls: bool = False) -> InvalidStatus:
    """The refusal of a websocket handshake at URL with ORIGIN (fails if it opens)."""
    ws_url = url.replace("http", "ws", 1)
    kwargs = {"ssl": _no_verify()} if tls else {}
    with pytest.raises(InvalidStatus) as refused:  # websockets' sync connect() opens it
        ws = connect(
            ws_url, origin=origin, subprotocols=[SUBPROTOCOL], open_timeout=OPEN_TIMEOUT, **kwargs
        )
        with ws:
            ws.recv(timeout=5)  # the old behaviour: the scene arrives
    return refused.value


def test_a_foreign_origins_websocket_gets_403_and_the_pages_own_gets_the_scene(rig):
    port = _port(rig.url)
    own = f"http://127.0.0.1:{port}"
    for origin in (
        EVIL,
        f"http://127.0.0.1:{port + 1}",  # another port of this machine is another site
        f"https://127.0.0.1:{port}",  # another scheme too
        f"http://localhost:{port}",  # the page was loaded as 127.0.0.1
        "null",  # a sandboxed frame, a file
    ):
        refused = _refused(rig.url, origin)
        assert refused.response.status_code == 403, origin
        assert b"not this page's own" in refused.response.body, refused.response.body
    assert _robot_moves(rig.url, own)
    # No Origin at all: a non-browser client (browsers always send one on a websocket).
    assert _robot_moves(rig.url, None)


def test_an_http_get_with_a_foreign_origin_gets_403(rig):
    port = _port(rig.url)
    host = f"Host: 127.0.0.1:{port}"
    status, body = _http(port, "/", host, f"Origin: {EVIL}")
    assert status == 403 and "not this page's own" in body, (status, body[:200])
    assert _http(port, "/index.html", host, f"Origin: http://127.0.0.1:{port + 1}")[0] == 403
    # A page's own asset requests (module scripts carry Origin) and plain GETs pass.
    assert _http(port, "/", host, f"Origin: http://127.0.0.1:{port}")[0] == 200
    assert _http(port, "/", host)[0] == 200


def test_a_name_pointed_at_loopback_gets_403_on_the_loopback_page(rig):
    """DNS rebinding: a site whose name resolves to 127.0.0.1 is same-origin with itself on
    the station's port; a loopback page answers loopback names only."""
    port = _port(rig.url)
    rebound = f"evil.example:{port}"
    status, body = _http(port, "/", f"Host: {rebound}")
    assert status == 403 and "loopback only" in body, (status, body[:200])
    assert _http(port, "/", f"Host: {rebound}", f"Origin: http://{rebound}")[0] == 403
    ws = _upgrade(port, "/", f"Host: {rebound}", f"Origin: http://{rebound}")
    assert ws[0] == 403 and "loopback only" in ws[1], ws
    assert _http(port, "/", f"Host: localhost:{port}")[0] == 200  # an SSH tunnel's name


@pytest.mark.browser
def test_another_sites_page_in_the_browser_cannot_reach_the_station(rig):
    """Headless Chromium: the station's page works; a page of another site (evil.example,
    mapped to 127.0.0.1 by the browser, on another port) cannot open the station's
    websocket, nor load the station's port under its own name."""

    port = _port(rig.url)
    page_html = f"""<!doctype html><script>
      window.result = null;
      const ws = new WebSocket("ws://127.0.0.1:{port}/", ["{SUBPROTOCOL}"]);
      ws.onopen = () => {{ window.result = "open"; }};
      ws.onclose = (e) => {{ window.result = window.result || "closed " + e.code; }};
    </script>""".encode()

    class Evil(http.server.BaseHTTPRequestHandler):
        def do_GET(self) -> None:
            self.send_response(200)
            self.send_header("Content-Type", "text/html")
            self.send_header("Content-Length", str(len(page_html)))
            self.end_headers()
            self.wfile.write(page_html)

        def log_message(self, *args) -> None:
            pass

    evil = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Evil)
    threading.Thread(target=evil.serve_forever, daemon=True).start()
    args = [*CHROMIUM_ARGS, "--host-resolver-rules=MAP evil.example 127.0.0.1"]
    try:
        with launch_chromium(args=args) as browser:
            page = browser.new_context(viewport={"width": 900, "height": 640}).new_page()
            page.goto(rig.url)
            page.get_by_text("Link: ALIVE").wait_for(timeout=30_000)
            other = browser.new_page()
            other.goto(f"http://evil.example:{evil.server_address[1]}/")
            other.wait_for_function("window.result !== null", timeout=15_000)
            assert other.evaluate("window.result") != "open"
            response = other.goto(f"http://evil.example:{port}/")
            assert response.status == 403
    finally:
        evil.shutdown()
        evil.server_close()


# -- behind the relay (groundstation/tls.py) ---------------------------------------------


@dataclass
class Relayed:
    """A `hopper station` behind its relay: the relay's URL, viser's own port."""

    proc: subprocess.Popen
    url: str
    """What the station printed (with ?token= in token mode)."""
    backend: int
    tls: bool


@pytest.fixture(scope="module")
def cert(tmp_path_factory) -> tuple[str, str]:
    from robot_link.secure import make_certificates

    d = tmp_path_factory.mktemp("cert")
    _, _, crt, key = make_certificates(["localhost", "127.0.0.1"])
    (d / "cert.pem").write_bytes(crt)
    (d / "key.pem").write_bytes(key)
    return str(d / "cert.pem"), str(d / "key.pem")


def _answers_http(port: int) -> bool:
    try:
        with socket.create_connection(("127.0.0.1", port), timeout=10) as sock:
            sock.sendall(f"GET / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n\r\n".encode())
            return sock.recv(16).startswith(b"HTTP/1.1 ")
    except OSError:
        return False


def _http_port(ports: set[int]) -> int:
    """The one of PORTS that answers HTTP (Zenoh's wait out the probe's timeout)."""
    pool = ThreadPoolExecutor(len(ports) or 1)
    probes = {pool.submit(_answers_http, port): port for port in ports}
    try:
        for done in as_completed(probes):
            if done.result():
                return probes[done]
    finally:
        pool.shutdown(wait=False)
    raise AssertionError(f"none of {sorted(ports)} answers HTTP")


@pytest.fixture(scope="module", params=["token", "tls"])
def relayed(request, rig, cert) -> Iterator[Relayed]:
    tls = request.param == "tls"
    extra = ["--cert", cert[0], "--key", cert[1]] if tls else ["--token", "tok-en_123"]
    proc, url = _station("--connect", rig.sim_endpoint, *extra)
    try:
        # viser's port: the one besides the relay's that speaks HTTP (Zenoh's do not).
        yield Relayed(proc, url, _http_port(listening_ports(proc.pid) - {_port(url)}), tls)
    finally:
        stop_process_tree(proc)


def test_viser_behind_the_relay_answers_only_the_relay(relayed):
    port = _port(relayed.url)
    scheme = "https" if relayed.tls else "http"
    own = f"{scheme}://127.0.0.1:{port}"
    # Through the relay (with the token in token mode): the page and its websocket work.
    ws_url = relayed.url
    assert _robot_moves(ws_url, own, tls=relayed.tls)
    cookie = () if relayed.tls else (f"Cookie: hopper_token_{port}=tok-en_123",)
    host = f"Host: 127.0.0.1:{port}"
    assert _http(port, "/", host, *cookie, tls=relayed.tls)[0] == 200
    # ... but not from another site's page, token or not.
    other_scheme = "http" if relayed.tls else "https"
    target = relayed.url.split(str(port), 1)[1]  # "/?token=..." in token mode
    for origin in (EVIL, f"{other_scheme}://127.0.0.1:{port}"):
        status, body = _upgrade(port, target, host, f"Origin: {origin}", tls=relayed.tls)
        assert status == 403 and "not this page's own" in body, (origin, status, body[:200])
    status, body = _http(port, "/", host, *cookie, f"Origin: {EVIL}", tls=relayed.tls)
    assert status == 403 and "not this page's own" in body, (status, body[:200])
    # Straight to viser's loopback port: nothing, whatever the request looks like.
    backend = f"http://127.0.0.1:{relayed.backend}/"
    for origin in (None, f"http://127.0.0.1:{relayed.backend}", own):
        refused = _refused(backend + "?token=tok-en_123", origin)
        assert refused.response.status_code == 403, origin
        assert b"through its relay only" in refused.response.body
    status, body = _http(relayed.backend, "/", f"Host: 127.0.0.1:{relayed.backend}", *cookie)
    assert status == 403 and "through its relay only" in body, (status, body[:200])
    forged = f"X-Hopper-Relay: {'x' * 43}"
    assert _http(relayed.backend, "/", f"Host: 127.0.0.1:{relayed.backend}", forged)[0] == 403
