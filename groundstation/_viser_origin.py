"""The page answers only its own origin: a check in front of viser 1.1's HTTP and websocket.

A browser lets any page it shows open a websocket to any address, the station's loopback
page included, and sends that page's origin in the handshake's ``Origin`` header; only the
server can refuse. viser 1.1 checks neither ``Origin`` nor ``Host``: any site open in the
operator's browser could watch the robot and drive it. viser serves its files and its
websocket on one port, through one ``websockets.asyncio.server.serve(...)`` call made in
``WebsockServer._background_worker`` (its own thread) with its file server as
``process_request``, and has no option for either check. So the station installs this shim
(as it does ``_viser_race``'s) before it starts viser:

- ``WebsockServer._background_worker`` is wrapped to note, for its thread, which server is
  starting;
- ``websockets.asyncio.server.serve`` becomes a subclass whose ``__init__`` wraps the
  ``process_request`` given by such a thread with :func:`refusal`; called from any other
  thread it is websockets' own ``serve``, unchanged.

Every request, HTTP or websocket handshake, is then judged before viser sees it, and a
refused one is answered ``403 Forbidden`` (websockets then closes the connection: it serves
one request per connection). The rules (:func:`refusal`):

- an ``Origin`` header must be the page's own: its scheme, host and port those the browser
  loaded the page from (``http`` and the ``Host`` header; default ports filled in). ``null``
  (a sandboxed frame, a file) and more than one ``Origin`` are refused;
- no ``Origin`` passes: browsers send none on a plain GET of a page or an image, and always
  send one on a websocket handshake, so a request without one is a non-browser client
  (curl, a test's websocket client, a script), which could as well send the right
  ``Origin``: refusing it would protect nothing;
- a server bound to loopback answers only loopback names in ``Host`` (``localhost``,
  ``*.localhost``, 127.0.0.0/8, ``[::1]``): a site whose name its DNS points at 127.0.0.1
  (DNS rebinding) would otherwise be same-origin with itself on the station's port.

Behind the relay (``groundstation/tls.py``: TLS, the access token) viser still listens on a
loopback port, where anything on the machine could reach it without the token.
:func:`lock_to_relay`, called by the relay when it starts, gives that server a secret of its
own (random, per relay) and closes the connections it had: from then on viser answers only
requests that carry ``X-Hopper-Relay: SECRET``, which the relay adds to each connection's
request after its own checks (the token, and the origin with its own scheme), and refuses
every other one with 403.
"""

from __future__ import annotations

import hmac
import http
import ipaddress
import secrets
import threading
import weakref
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from urllib.parse import urlsplit

import websockets.asyncio.server
from viser.infra._infra import WebsockServer
from websockets.datastructures import Headers
from websockets.http11 import Request, Response

__all__ = [
    "RELAY_HEADER",
    "install_origin_check",
    "is_loopback_name",
    "lock_to_relay",
    "refusal",
    "split_host",
]

RELAY_HEADER = "X-Hopper-Relay"
"""The header the relay adds to every request it passes to viser, with its secret."""

DEFAULT_PORTS = {"http": 80, "https": 443}


def split_host(value: str, scheme: str) -> tuple[str, int] | None:
    """``(host, port)`` of a ``Host`` header (``name``, ``name:8080``, ``[::1]:8080``) for a
    page served over SCHEME, the host lowercased; None if it cannot be read."""
    parts = urlsplit(f"//{value.strip()}")
    try:
        port = parts.port
    except ValueError:
        return None
    host = parts.hostname
    if not host or parts.username is not None or parts.path or parts.query:
        return None
    return host, port if port is not None else DEFAULT_PORTS.get(scheme, 0)


def _origin(value: str) -> tuple[str, str, int] | None:
    """``(scheme, host, port)`` of an ``Origin`` header; None for ``null`` or nonsense."""
    parts = urlsplit(value.strip())
    try:
        port = parts.port
    except ValueError:
        return None
    scheme = parts.scheme.lower()
    if not parts.hostname or scheme not in DEFAULT_PORTS or parts.path not in ("", "/"):
        return None
    return scheme, parts.hostname, port if port is not None else DEFAULT_PORTS[scheme]


def is_loopback_name(host: str) -> bool:
    """``localhost``, a name under ``.localhost``, 127.0.0.0/8 or ::1."""
    host = host.lower().rstrip(".")
    if host == "localhost" or host.endswith(".localhost"):
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def refusal(
    origins: Sequence[str], hosts: Sequence[str], *, scheme: str, loopback: bool
) -> str | None:
    """Why a request with these ``Origin`` and ``Host`` header values is refused by a page
    served over SCHEME (``loopback``: to loopback only), or None if it passes (the rules:
    the module docstring)."""
    if len(hosts) != 1 or (host := split_host(hosts[0], scheme)) is None:
        return "the request has no readable Host header"
    if loopback and not is_loopback_name(host[0]):
        return f"this page is served on loopback only, not to the name {host[0]!r}"
    if not origins:
        return None
    if len(origins) > 1:
        return "the request has more than one Origin header"
    origin = _origin(origins[0])
    if origin is None or origin != (scheme, *host):
        return f"Origin {origins[0].strip()!r} is not this page's own"
    return None


@dataclass
class _Guard:
    """What one viser server answers."""

    loopback: bool
    """Bound to loopback: loopback names only."""
    relay_secret: str | None = None
    """Set by :func:`lock_to_relay`: only the relay's requests pass."""


_guards: weakref.WeakKeyDictionary[WebsockServer, _Guard] = weakref.WeakKeyDictionary()
_starting = threading.local()
"""``.guard``: the guard of the viser server that the current thread starts."""
_lock = threading.Lock()


def _forbidden(reason: str) -> Response:
    body = f"403 Forbidden: {reason}.\n".encode()
    headers = Headers(
        [
            ("Content-Type", "text/plain; charset=utf-8"),
            ("Content-Length", str(len(body))),
            ("Connection", "close"),
            ("Cache-Control", "no-store"),
        ]
    )
    return Response(http.HTTPStatus.FORBIDDEN, "Forbidden", headers, body)


def _judge(guard: _Guard, request: Request) -> str | None:
    """Why viser must refuse REQUEST, or None."""
    secret = guard.relay_secret
    if secret is not None:
        given = request.headers.get_all(RELAY_HEADER)
        if len(given) == 1 and hmac.compare_digest(given[0].encode(), secret.encode()):
            return None  # the relay checked the origin (with its own scheme) and the token
        return "this station is served through its relay only"
    return refusal(
        request.headers.get_all("Origin"),
        request.headers.get_all("Host"),
        scheme="http",
        loopback=guard.loopback,
    )


def _checked(guard: _Guard, process_request: Callable | None) -> Callable:
    def process(connection: websockets.asyncio.server.ServerConnection, request: Request):
        reason = _judge(guard, request)
        if reason is not None:
            return _forbidden(reason)
        return process_request(connection, request) if process_request is not None else None

    return process


_websockets_serve = websockets.asyncio.server.serve


class _GuardedServe(_websockets_serve):
    """websockets' ``serve``; for a viser server starting in this thread, its
    ``process_request`` behind the guard."""

    def __init__(self, handler, *args, process_request=None, **kwargs) -> None:
        guard = getattr(_starting, "guard", None)
        if guard is not None:
            process_request = _checked(guard, process_request)
        super().__init__(handler, *args, process_request=process_request, **kwargs)


def install_origin_check() -> None:
    """Guard every viser server started from now on (idempotent)."""
    if getattr(WebsockServer._background_worker, "_hopper_shim", False):
        return
    original = WebsockServer._background_worker

    def _background_worker(self: WebsockServer, *args, **kwargs) -> None:
        guard = _Guard(loopback=is_loopback_name(str(self._host)))
        with _lock:
            _guards[self] = guard
        _starting.guard = guard
        try:
            original(self, *args, **kwargs)
        finally:
            _starting.guard = None

    _background_worker._hopper_shim = True  # type: ignore[attr-defined]
    WebsockServer._background_worker = _background_worker  # type: ignore[method-assign]
    websockets.asyncio.server.serve = _GuardedServe  # type: ignore[misc]


def lock_to_relay(port: int) -> str | None:
    """Make the guarded viser server of this process listening on PORT answer only requests
    carrying the secret returned (for ``RELAY_HEADER``), and close its open websockets (made
    before the relay was there). None: no such server here (the relay then passes bytes
    untouched)."""
    with _lock:
        servers = [
            (server, guard)
            for server, guard in _guards.items()
            if server._port == port
            and server._background_event_loop is not None
            and not server._background_event_loop.is_closed()
        ]
    if not servers:
        return None
    secret = secrets.token_urlsafe(32)
    for server, guard in servers:
        guard.relay_secret = secret
        server.disconnect_all_clients()
    return secret
