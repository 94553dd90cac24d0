"""The station's TCP/TLS relay (groundstation/_tls.py), plain-TCP mode, on loopback."""

from __future__ import annotations

import socket
import threading

from groundstation.tls import TlsRelay


def _echo_server() -> tuple[socket.socket, threading.Thread]:
    srv = socket.create_server(("127.0.0.1", 0))

    def serve() -> None:
        while True:
            try:
                conn, _ = srv.accept()
            except OSError:
                return
            with conn:
                while data := conn.recv(65536):
                    conn.sendall(data)

    t = threading.Thread(target=serve, daemon=True)
    t.start()
    return srv, t


def test_relay_passes_bytes_counts_them_and_closes_open_connections_quietly(capfd, caplog):
    srv, _ = _echo_server()
    relay = TlsRelay("127.0.0.1", 0, srv.getsockname()[1], None, None)
    try:
        client = socket.create_connection(("127.0.0.1", relay.port), timeout=5)
        client.sendall(b"hello hopper")
        got = b""
        while len(got) < 12:
            got += client.recv(64)
        assert got == b"hello hopper"
        assert relay.bytes_to_client == 12
        # Closing the relay with the connection still open ends it (the client reads EOF)
        # and prints nothing: no CancelledError traceback per open connection.
        relay.close()
        assert client.recv(64) == b""
        client.close()
    finally:
        relay.close()
        srv.close()
    # asyncio reports a failed connection callback through logging (pytest captures it).
    errors = [r.getMessage() for r in caplog.records if r.levelname in ("ERROR", "CRITICAL")]
    assert errors == []
    err = capfd.readouterr().err
    assert "Traceback" not in err and "CancelledError" not in err, err
