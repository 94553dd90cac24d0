"""The door in front of viser: TLS (``hopper station --cert --key``) and the access token.

viser 1.1 has no TLS option (its websockets server is created without an SSL context) and no
HTTP route API, and browsers give the Gamepad API only to secure contexts (https, or http on
localhost). So when the page is served beyond loopback or over TLS, the station binds viser
to loopback and runs this relay on the public address. Every byte is passed through
unchanged, HTTP and the websocket alike, except that with a token the first request of each
connection is checked first (as Jupyter does: ``http://HOST:PORT/?token=...``):

- a ``hopper_token_PORT`` cookie with the token: the connection is passed through;
- ``?token=`` with the token: a 303 redirect to the same address without it, setting that
  cookie (HttpOnly, SameSite=Lax), so viser's own asset and websocket requests carry it (a
  websocket upgrade with the token in its query passes as it is);
- anything else: HTTP 403 with a page naming the fix, and the connection is closed.

Before the token, that first request's ``Origin``, if any, must be the page's own (this
relay's scheme, the ``Host`` the browser asked for), else a 403 too: another site's page in
the operator's browser must not reach the station (``groundstation/_viser_origin.py``).
When viser runs in this process (the station's), the relay locks it to itself
(``_viser_origin.lock_to_relay``) and adds ``X-Hopper-Relay: SECRET`` to each request it
passes, so viser's loopback port, which anything on the machine can reach, answers nothing
without the relay's checks. In front of anything else, without a token, the bytes pass
untouched.
"""

from __future__ import annotations

import asyncio
import contextlib
import hmac
import html
import ipaddress
import secrets
import socket
import ssl
import threading
from http.cookies import CookieError, SimpleCookie
from urllib.parse import parse_qsl, urlencode, urlsplit, urlunsplit

from groundstation._viser_origin import RELAY_HEADER, lock_to_relay, refusal

MAX_HEAD = 65536
"""Longest request head (request line + headers) the token check reads, bytes (asyncio's
stream default)."""


def new_token() -> str:
    """A fresh access token (URL-safe, 192 bits)."""
    return secrets.token_urlsafe(24)


def cookie_name(port: int) -> str:
    """The token cookie of the page on PORT (cookies do not tell ports apart)."""
    return f"hopper_token_{port}"


def parse_head(head: bytes) -> tuple[str, str, dict[str, list[str]]]:
    """``(method, target, headers)`` of a request HEAD, each header name lowercased with
    its values in order; ValueError if the request line cannot be read."""
    request_line, *header_lines = head.decode("latin-1").split("\r\n")
    method, target, _version = request_line.split(" ", 2)
    headers: dict[str, list[str]] = {}
    for line in header_lines:
        name, sep, value = line.partition(":")
        if sep:
            headers.setdefault(name.strip().lower(), []).append(value.strip())
    return method, target, headers


def origin_refusal(head: bytes, *, tls: bool) -> str | None:
    """Why the relay refuses request HEAD for its ``Origin`` (None: it passes; the rules are
    ``_viser_origin.refusal``'s, with the relay's scheme; the token, not the ``Host``'s name,
    guards a page served beyond loopback)."""
    try:
        _method, _target, headers = parse_head(head)
    except ValueError:
        return "the request cannot be read"
    return refusal(
        headers.get("origin", []),
        headers.get("host", []),
        scheme="https" if tls else "http",
        loopback=False,
    )


def with_relay_header(head: bytes, secret: str) -> bytes:
    """Request HEAD with ``RELAY_HEADER: SECRET`` after its request line (and no other
    header of that name)."""
    request_line, *lines = head[: -len(b"\r\n\r\n")].split(b"\r\n")
    name = RELAY_HEADER.lower().encode()
    kept = [line for line in lines if line.split(b":", 1)[0].strip().lower() != name]
    mark = f"{RELAY_HEADER}: {secret}".encode()
    return b"\r\n".join([request_line, mark, *kept]) + b"\r\n\r\n"


def check_request(head: bytes, token: str, port: int) -> tuple[str, str | None]:
    """Judge the first request HEAD of a connection: ``("pass", None)``,
    ``("redirect", location)`` (valid ``?token=``: drop it, set the cookie) or
    ``("deny", None)``."""
    try:
        method, target, all_headers = parse_head(head)
    except ValueError:
        return "deny", None
    headers = {name: values[0] for name, values in all_headers.items()}
    cookies = SimpleCookie()
    with contextlib.suppress(CookieError):
        cookies.load(headers.get("cookie", ""))
    morsel = cookies.get(cookie_name(port))
    if morsel is not None and hmac.compare_digest(morsel.value.encode(), token.encode()):
        return "pass", None
    parts = urlsplit(target)
    query = parse_qsl(parts.query, keep_blank_values=True)
    given = [v for k, v in query if k == "token"]
    if given and hmac.compare_digest(given[0].encode(), token.encode()):
        if headers.get("upgrade", "").lower() == "websocket" or method != "GET":
            return "pass", None
        rest = urlencode([(k, v) for k, v in query if k != "token"])
        return "redirect", urlunsplit(("", "", parts.path or "/", rest, ""))
    return "deny", None


def _forbidden_page(url_hint: str) -> bytes:
    body = (
        "<!doctype html><meta charset=utf-8><title>Hopper ground station: token needed"
        "</title><body style='font-family:sans-serif;max-width:40em;margin:3em auto'>"
        "<h1>403: this ground station needs its access token</h1>"
        "<p>The page commands a robot and is served beyond its machine's loopback, so it "
        "opens only with the address <code>hopper station</code> printed when it started, "
        f"which ends in <code>?token=...</code>: <code>{html.escape(url_hint)}</code>.</p>"
        "<p>Ask whoever runs the station for that address (it is also in the station's "
        "terminal), or run the station with <code>--host 127.0.0.1</code> and reach it "
        "through an SSH tunnel, which needs no token.</p></body>"
    ).encode()
    head = (
        "HTTP/1.1 403 Forbidden\r\nContent-Type: text/html; charset=utf-8\r\n"
        f"Content-Length: {len(body)}\r\nConnection: close\r\nCache-Control: no-store\r\n\r\n"
    ).encode()
    return head + body


def _origin_forbidden(reason: str) -> bytes:
    body = f"403 Forbidden: {reason}.\n".encode()
    head = (
        "HTTP/1.1 403 Forbidden\r\nContent-Type: text/plain; charset=utf-8\r\n"
        f"Content-Length: {len(body)}\r\nConnection: close\r\nCache-Control: no-store\r\n\r\n"
    ).encode()
    return head + body


def _redirect(location: str, cookie: str, secure: bool) -> bytes:
    flags = "; Secure" if secure else ""
    return (
        f"HTTP/1.1 303 See Other\r\nLocation: {location}\r\n"
        f"Set-Cookie: {cookie}; Path=/; HttpOnly; SameSite=Lax{flags}\r\n"
        "Content-Length: 0\r\nConnection: close\r\nCache-Control: no-store\r\n\r\n"
    ).encode()


def is_loopback(host: str) -> bool:
    """True for 127.0.0.0/8, ::1 and "localhost"."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def exposure_warning(host: str, tls: bool) -> str | None:
    """The warning printed when the page is served beyond this machine (None on loopback)."""
    if is_loopback(host):
        return None
    text = (
        f"WARNING: the ground station page is served on {host}: anyone who can reach this "
        "address and has the page's token (the URL below) can watch the robot, and take "
        "control of it."
    )
    if not tls:
        text += (
            " Browsers give gamepads only to secure contexts (https or localhost): over plain"
            " http from another machine the gamepad may not work. Serve TLS with --cert/--key,"
            " or use localhost (e.g. an SSH tunnel: ssh -L 8080:127.0.0.1:8080 this-machine)."
        )
    return text


class TlsRelay:
    """Accepts TLS on ``host:port`` and relays each connection to ``127.0.0.1:target_port``.

    Without ``cert`` it relays plain TCP (``hopper bench station`` counts each browser's
    bytes this way: ``bytes_to_client``). With ``token`` each connection's first request
    must carry it (see the module docstring); ``denied`` counts the 403s. A viser server of
    this process on ``target_port`` answers only this relay from the start (before the
    certificate is even read): its open websockets are closed."""

    def __init__(
        self,
        host: str,
        port: int,
        target_port: int,
        cert: str | None,
        key: str | None,
        token: str | None = None,
    ) -> None:
        self._secret = lock_to_relay(target_port)  # first: viser answers only the relay
        self._ctx = None
        if cert is not None:
            self._ctx = ssl.SSLContext(ssl.PROTOCOL_TLS_SERVER)
            self._ctx.load_cert_chain(cert, key)  # raises here, before anything is served
        self._target = target_port
        self._token = token
        self.bytes_to_client = 0
        self.denied = 0
        self._loop = asyncio.new_event_loop()
        self._server: asyncio.Server | None = None
        started = threading.Event()
        errors: list[BaseException] = []

        def run() -> None:
            asyncio.set_event_loop(self._loop)
            try:
                self._server = self._loop.run_until_complete(
                    asyncio.start_server(self._handle, host, port, ssl=self._ctx, limit=MAX_HEAD)
                )
            except OSError as exc:
                errors.append(exc)
                started.set()
                return
            started.set()
            self._loop.run_forever()

        self._thread = threading.Thread(target=run, name="tls-relay", daemon=True)
        self._thread.start()
        started.wait()
        if errors:
            raise errors[0]
        self.port = self._server.sockets[0].getsockname()[1]

    async def _gate(
        self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter
    ) -> bytes | None:
        """Read the first request head and judge it (its origin, then the token): the bytes to
        forward (marked for viser), or None (a 403 or a redirect was answered, or the client
        went away)."""
        try:
            head = await asyncio.wait_for(reader.readuntil(b"\r\n\r\n"), timeout=30.0)
        except (asyncio.IncompleteReadError, asyncio.LimitOverrunError, TimeoutError):
            head = None
        except (ConnectionError, ssl.SSLError, OSError):
            return None
        tls = self._ctx is not None
        if head is None:  # no request head: the token page with a token, else a plain 403
            why = None if self._token is not None else "no request head was read"
        else:
            why = origin_refusal(head, tls=tls)
        verdict, location = "deny", None
        if head is not None and why is None:
            verdict, location = (
                check_request(head, self._token, self.port)
                if self._token is not None
                else ("pass", None)
            )
        if verdict == "pass":
            return with_relay_header(head, self._secret) if self._secret else head
        if verdict == "redirect":
            cookie = f"{cookie_name(self.port)}={self._token}"
            answer = _redirect(location or "/", cookie, secure=tls)
        else:
            self.denied += 1
            scheme = "https" if tls else "http"
            answer = (
                _origin_forbidden(why)
                if why is not None
                else _forbidden_page(f"{scheme}://HOST:{self.port}/?token=...")
            )
        with contextlib.suppress(ConnectionError, ssl.SSLError, OSError):
            writer.write(answer)
            await writer.drain()
        with contextlib.suppress(Exception):
            writer.close()
        return None

    async def _handle(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        first = b""
        if self._token is not None or self._secret is not None:
            try:
                passed = await self._gate(reader, writer)
            except asyncio.CancelledError:
                writer.close()
                return
            if passed is None:
                return
            first = passed
        try:
            up_r, up_w = await asyncio.open_connection("127.0.0.1", self._target)
        except OSError:
            writer.close()
            return
        if first:
            up_w.write(first)

        async def pipe(src: asyncio.StreamReader, dst: asyncio.StreamWriter, down: bool) -> None:
            try:
                while data := await src.read(65536):
                    if down:
                        self.bytes_to_client += len(data)
                    dst.write(data)
                    await dst.drain()
            except (ConnectionError, ssl.SSLError, OSError):
                pass
            finally:
                with contextlib.suppress(Exception):
                    dst.close()

        try:
            await asyncio.gather(pipe(reader, up_w, False), pipe(up_r, writer, True))
        except asyncio.CancelledError:
            # close() cancels open relays. Returning (not re-raising) ends this task
            # normally: asyncio's stream callback in Python 3.11 calls task.exception() on
            # it and would print a CancelledError traceback for every open connection.
            for w in (writer, up_w):
                w.close()

    def close(self) -> None:
        """Stop accepting, end the open relays, stop the thread."""

        async def shutdown() -> None:
            if self._server is not None:
                self._server.close()
            tasks = [t for t in asyncio.all_tasks() if t is not asyncio.current_task()]
            for t in tasks:
                t.cancel()
            await asyncio.gather(*tasks, return_exceptions=True)
            self._loop.stop()

        if self._loop.is_running():
            asyncio.run_coroutine_threadsafe(shutdown(), self._loop)
        self._thread.join(timeout=2.0)


def page_url(host: str, port: int, *, tls: bool, token: str | None) -> str:
    """The address to print: ``http(s)://HOST:PORT/?token=...``; a wildcard host (0.0.0.0,
    ::) is shown as this machine's name, which other machines can use."""
    shown = socket.gethostname() if host in ("0.0.0.0", "::", "") else host
    if ":" in shown:
        shown = f"[{shown}]"
    scheme = "https" if tls else "http"
    return f"{scheme}://{shown}:{port}/" + (f"?token={token}" if token else "")
