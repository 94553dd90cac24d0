"""TLS in front of viser: ``hopper station --cert --key`` serves the page over https/wss.

viser 1.1 has no TLS option (its websockets server is created without an SSL context), and
browsers give the Gamepad API only to secure contexts (https, or http on localhost). So the
station binds viser to loopback and runs this small TLS-terminating TCP relay on the public
address: every byte is passed through unchanged, HTTP and the websocket alike.
"""

from __future__ import annotations

import asyncio
import contextlib
import ipaddress
import ssl
import threading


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
        "address can watch the robot, and take control of it."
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
    bytes this way: ``bytes_to_client``)."""

    def __init__(
        self, host: str, port: int, target_port: int, cert: str | None, key: str | None
    ) -> None:
        self._ctx = None
        if cert is not None:
            self._ctx = ssl.SSLContext(ssl.PROTOCOL_TLS_SERVER)
            self._ctx.load_cert_chain(cert, key)  # raises here, before anything is served
        self._target = target_port
        self.bytes_to_client = 0
        self._loop = asyncio.new_event_loop()
        self._server: asyncio.Server | None = None
        started = threading.Event()
        errors: list[BaseException] = []

        def run() -> None:
            asyncio.set_event_loop(self._loop)
            try:
                self._server = self._loop.run_until_complete(
                    asyncio.start_server(self._handle, host, port, ssl=self._ctx)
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

    async def _handle(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        try:
            up_r, up_w = await asyncio.open_connection("127.0.0.1", self._target)
        except OSError:
            writer.close()
            return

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
