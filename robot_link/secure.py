"""``hopper secure init DIR``: the files of a Zenoh network beyond loopback, and what a refusal
means.

Everything on the wire is Zenoh's own: TLS links (rustls), user-password authentication
(``transport/auth/usrpwd``) and the router's access-control block. This module only writes
the files those features read, and explains a refused connection in one line.

Layout of DIR (files with secrets are mode 600):

- ``ca.pem`` - the certificate authority every client trusts; ``ca-key.pem`` (600) its key,
  needed only to issue another router certificate: keep it off the robot and the laptops.
- ``router-cert.pem``, ``router-key.pem`` (600) - the router's server certificate (subject
  alternative names from ``--host``, default ``localhost`` and ``127.0.0.1``) and key.
- ``users.txt`` (600) - the router's user-password dictionary, ``user:password`` lines, for
  the users ``robot``, ``pilot`` and ``watcher`` (generated passwords).
- ``router.json5`` (600) - ``hopper router --zenoh-config``: router mode, listens on
  ``tls/IP:PORT`` for each IP address in ``--host``, the files above by absolute path, and
  the access-control block (deny by default; see :func:`access_control`).
- ``robot.json5``, ``pilot.json5``, ``watcher.json5`` (600) - for the robot side, the
  stations that command, and the watchers (stations that only look, ``hopper echo``,
  ``hopper record``): a Zenoh client of the router over TLS, with its user and password and
  the CA inline (``root_ca_certificate_base64``), so each is the one file to copy to its
  machine.
"""

from __future__ import annotations

import base64
import datetime
import ipaddress
import json
import os
import secrets
import socket
import ssl
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

ROUTER_PORT = 7446
"""The secure router's default port (the same as ``hopper router``'s plain default)."""

USERS = ("robot", "pilot", "watcher")
"""The Zenoh users ``init`` creates: one per role of the access-control block."""

DEFAULT_HOSTS = ("localhost", "127.0.0.1")

_READ = ["declare_subscriber", "declare_liveliness_subscriber", "liveliness_query"]
_READ_QUERIES = ["hopper/*/info", "hopper/*/params/list"]
"""What a watcher may query: the robot's description and its parameters' values (not the
lease, not a parameter set: those are a pilot's acts)."""
_ALL = [
    "put",
    "delete",
    "declare_subscriber",
    "query",
    "reply",
    "declare_queryable",
    "liveliness_token",
    "declare_liveliness_subscriber",
    "liveliness_query",
]


def access_control() -> dict:
    """The router's access-control block (deny by default), by user:

    - everybody may be sent anything under ``hopper/**`` (egress: telemetry, replies,
      liveliness, and to the robot the commands that passed ingress);
    - ``robot`` may do everything under ``hopper/**`` (publish telemetry, answer ``info``,
      declare its liveliness token, subscribe to its commands);
    - ``pilot`` may subscribe, query ``info``, the parameters, the lease
      (``hopper/*/cmd/lease``) and parameter sets (``hopper/*/params/set``), declare
      liveliness tokens, and publish under ``hopper/*/cmd/**`` only;
    - ``watcher`` may subscribe (data and liveliness), query ``info`` and the parameters'
      values (``params/list``), and publish E-stops on
      ``hopper/*/cmd/estop`` (docs/safety.md, invariant 10): nothing else.

    A denied publication is dropped at the router: it never reaches the robot, and the
    publisher is not told (Zenoh's access control is silent).
    """
    keys = ["hopper/**"]
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": [
            {
                "id": "to-everyone",
                "messages": _ALL,
                "flows": ["egress"],
                "key_exprs": keys,
                "permission": "allow",
            },
            {
                "id": "robot-all",
                "messages": _ALL,
                "flows": ["ingress"],
                "key_exprs": keys,
                "permission": "allow",
            },
            {
                "id": "read",
                "messages": _READ,
                "flows": ["ingress"],
                "key_exprs": keys,
                "permission": "allow",
            },
            {
                "id": "read-queries",
                "messages": ["query"],
                "flows": ["ingress"],
                "key_exprs": _READ_QUERIES,
                "permission": "allow",
            },
            {
                "id": "pilot-lease",
                "messages": ["query"],
                "flows": ["ingress"],
                "key_exprs": ["hopper/*/cmd/lease", "hopper/*/params/set"],
                "permission": "allow",
            },
            {
                "id": "estop",
                "messages": ["put"],
                "flows": ["ingress"],
                "key_exprs": ["hopper/*/cmd/estop"],
                "permission": "allow",
            },
            {
                "id": "pilot-liveliness",
                "messages": ["liveliness_token"],
                "flows": ["ingress"],
                "key_exprs": keys,
                "permission": "allow",
            },
            {
                "id": "pilot-commands",
                "messages": ["put"],
                "flows": ["ingress"],
                "key_exprs": ["hopper/*/cmd/**"],
                "permission": "allow",
            },
        ],
        "subjects": [
            {"id": "robot", "usernames": ["robot"]},
            {"id": "pilot", "usernames": ["pilot"]},
            {"id": "watcher", "usernames": ["watcher"]},
        ],
        "policies": [
            {"rules": ["to-everyone", "robot-all"], "subjects": ["robot"]},
            {
                "rules": [
                    "to-everyone",
                    "read",
                    "read-queries",
                    "pilot-lease",
                    "pilot-liveliness",
                    "pilot-commands",
                ],
                "subjects": ["pilot"],
            },
            {
                "rules": ["to-everyone", "read", "read-queries", "estop"],
                "subjects": ["watcher"],
            },
        ],
    }


def _is_ip(host: str) -> bool:
    try:
        ipaddress.ip_address(host)
    except ValueError:
        return False
    return True


def _tls_endpoint(host: str, port: int) -> str:
    return f"tls/[{host}]:{port}" if ":" in host else f"tls/{host}:{port}"


def _scouting_off() -> dict:
    return {"multicast": {"enabled": False}, "gossip": {"enabled": False}}


def router_config(dir: Path, hosts: list[str], port: int) -> dict:
    """The router's config (as a dict): listens on ``tls/IP:PORT`` for each IP in HOSTS
    (loopback 127.0.0.1 if none is an IP address)."""
    ips = [h for h in hosts if _is_ip(h)] or ["127.0.0.1"]
    return {
        "mode": "router",
        "listen": {"endpoints": [_tls_endpoint(ip, port) for ip in ips]},
        "connect": {"endpoints": []},
        "scouting": _scouting_off(),
        "transport": {
            "link": {
                "tls": {
                    "listen_certificate": str(dir / "router-cert.pem"),
                    "listen_private_key": str(dir / "router-key.pem"),
                    "root_ca_certificate": str(dir / "ca.pem"),
                },
                "tx": {"lease": 1000},
            },
            "auth": {"usrpwd": {"dictionary_file": str(dir / "users.txt")}},
        },
        "access_control": access_control(),
    }


def client_config(user: str, password: str, ca_pem: bytes, connect: str) -> dict:
    """A client's config (as a dict): TLS to CONNECT trusting only our CA, as USER."""
    return {
        "mode": "client",
        "connect": {"endpoints": [connect]},
        "listen": {"endpoints": []},
        "scouting": _scouting_off(),
        "transport": {
            "link": {
                "tls": {
                    "root_ca_certificate_base64": base64.b64encode(ca_pem).decode(),
                    "verify_name_on_connect": True,
                },
                "tx": {"lease": 1000},
            },
            "auth": {"usrpwd": {"user": user, "password": password}},
        },
    }


@dataclass
class SecureFiles:
    """What :func:`init_secure_dir` wrote (absolute paths) and the users' passwords."""

    dir: Path
    router: Path
    configs: dict[str, Path]
    passwords: dict[str, str]
    connect: str


def _write(path: Path, data: bytes, secret: bool) -> None:
    """Write atomically; a secret file is created mode 600 (never readable by others, even
    for a moment)."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    try:
        os.fchmod(fd, 0o600 if secret else 0o644)
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _json5(header: str, body: dict) -> bytes:
    lines = "".join(f"// {line}\n" for line in header.splitlines())
    return (lines + json.dumps(body, indent=2) + "\n").encode()


def make_certificates(hosts: list[str], days: int = 3650) -> tuple[bytes, bytes, bytes, bytes]:
    """A new CA and a router certificate for HOSTS (DNS names and IP addresses as subject
    alternative names): ``(ca_pem, ca_key_pem, router_pem, router_key_pem)``; ECDSA P-256."""
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

    now = datetime.datetime.now(datetime.UTC) - datetime.timedelta(minutes=5)
    until = now + datetime.timedelta(days=days)

    def pem_key(key: ec.EllipticCurvePrivateKey) -> bytes:
        return key.private_bytes(
            serialization.Encoding.PEM,
            serialization.PrivateFormat.PKCS8,
            serialization.NoEncryption(),
        )

    ca_key = ec.generate_private_key(ec.SECP256R1())
    ca_name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, "hopper ground station CA")])
    ca = (
        x509.CertificateBuilder()
        .subject_name(ca_name)
        .issuer_name(ca_name)
        .public_key(ca_key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now)
        .not_valid_after(until)
        .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
        .add_extension(
            x509.KeyUsage(
                digital_signature=True,
                content_commitment=False,
                key_encipherment=False,
                data_encipherment=False,
                key_agreement=False,
                key_cert_sign=True,
                crl_sign=True,
                encipher_only=False,
                decipher_only=False,
            ),
            critical=True,
        )
        .add_extension(x509.SubjectKeyIdentifier.from_public_key(ca_key.public_key()), False)
        .sign(ca_key, hashes.SHA256())
    )
    key = ec.generate_private_key(ec.SECP256R1())
    names: list[x509.GeneralName] = [
        x509.IPAddress(ipaddress.ip_address(h)) if _is_ip(h) else x509.DNSName(h) for h in hosts
    ]
    cert = (
        x509.CertificateBuilder()
        .subject_name(x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, hosts[0])]))
        .issuer_name(ca_name)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now)
        .not_valid_after(until)
        .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
        .add_extension(x509.SubjectAlternativeName(names), critical=False)
        .add_extension(x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH]), critical=False)
        .add_extension(
            x509.AuthorityKeyIdentifier.from_issuer_public_key(ca_key.public_key()), False
        )
        .sign(ca_key, hashes.SHA256())
    )
    pem = serialization.Encoding.PEM
    return ca.public_bytes(pem), pem_key(ca_key), cert.public_bytes(pem), pem_key(key)


def init_secure_dir(
    dir: str | Path, hosts: list[str] | None = None, port: int = ROUTER_PORT, force: bool = False
) -> SecureFiles:
    """Write DIR's files (see the module docstring). Refuses (FileExistsError) to overwrite
    an existing setup unless FORCE: new passwords and a new CA would lock every machine out."""
    hosts = list(hosts or DEFAULT_HOSTS)
    out = Path(dir).resolve()
    out.mkdir(parents=True, exist_ok=True)
    if (out / "router.json5").exists() and not force:
        raise FileExistsError(f"{out} already holds a setup (router.json5); --force replaces it")
    ca_pem, ca_key, router_pem, router_key = make_certificates(hosts)
    passwords = {user: secrets.token_urlsafe(18) for user in USERS}
    _write(out / "ca.pem", ca_pem, secret=False)
    _write(out / "ca-key.pem", ca_key, secret=True)
    _write(out / "router-cert.pem", router_pem, secret=False)
    _write(out / "router-key.pem", router_key, secret=True)
    users = "".join(f"{u}:{p}\n" for u, p in passwords.items())
    _write(out / "users.txt", users.encode(), secret=True)
    connect = _tls_endpoint(hosts[0], port)
    # The robot side runs on the router's host: it connects to the router's first address.
    robot_connect = _tls_endpoint(([h for h in hosts if _is_ip(h)] or ["127.0.0.1"])[0], port)
    _write(
        out / "router.json5",
        _json5(
            "hopper router --zenoh-config router.json5 (written by hopper secure init).\n"
            "TLS + user-password + access control; --listen replaces the endpoints.",
            router_config(out, hosts, port),
        ),
        secret=True,
    )
    configs = {}
    for user in USERS:
        role = {
            "robot": "the robot side: hopper sim / hopper xbee --zenoh-config robot.json5",
            "pilot": "stations that command: hopper station --zenoh-config pilot.json5",
            "watcher": "watchers: hopper station/echo/record --zenoh-config watcher.json5",
        }[user]
        path = out / f"{user}.json5"
        there = robot_connect if user == "robot" else connect
        _write(
            path,
            _json5(
                f"{role}\nZenoh client of the router at {there} over TLS as user {user!r} "
                "(written by hopper secure init).\nHolds a password: keep it mode 600.",
                client_config(user, passwords[user], ca_pem, there),
            ),
            secret=True,
        )
        configs[user] = path
    return SecureFiles(out, out / "router.json5", configs, passwords, connect)


@dataclass(frozen=True, kw_only=True)
class SecureInitOptions:
    """``hopper secure init``'s options."""

    dir: str
    """Folder for the files (created if missing)."""
    host: tuple[str, ...] | None = None
    """Names or addresses of the robot host for the router's certificate (None: the
    defaults, localhost and 127.0.0.1)."""
    port: int = 7446
    """The router's TLS port."""
    force: bool = False
    """Replace an existing setup in ``dir``."""


def run_secure(options: SecureInitOptions) -> int:
    """``hopper secure init DIR [--host NAME/IP ...] [--port N] [--force]``."""
    hosts = list(options.host or DEFAULT_HOSTS)
    try:
        files = init_secure_dir(options.dir, hosts, options.port, force=options.force)
    except (FileExistsError, OSError, ValueError) as exc:
        print(f"hopper secure init: error: {exc}", file=sys.stderr)
        return 2
    d = files.dir
    print(f"Wrote {d}: CA, router certificate for {', '.join(hosts)}, users {', '.join(USERS)}")
    print(f"  robot host:  hopper router --zenoh-config {d / 'router.json5'}")
    print(f"               hopper sim --zenoh-config {d / 'robot.json5'}")
    print(f"  pilots:      hopper station --zenoh-config pilot.json5   (copy {d / 'pilot.json5'})")
    print("  watchers:    hopper echo hopper/salto/state --zenoh-config watcher.json5")
    print(f"Clients connect to {files.connect}; keep ca-key.pem off the robot and the laptops.")
    return 0


def _get(cfg: object, key: str) -> object:
    """One value of a ``zenoh.Config`` (None if unset or unknown). Secrets such as the inline
    CA are left out of a whole section's JSON but are there key by key."""
    try:
        return json.loads(cfg.get_json(key))  # type: ignore[attr-defined]
    except Exception:
        return None


def _host_port(endpoint: str) -> tuple[str, int] | None:
    address = endpoint.split("/", 1)[-1].split("?")[0].split("#")[0]
    host, _, port = address.rpartition(":")
    try:
        return host.strip("[]"), int(port)
    except ValueError:
        return None


def explain_refusal(cfg: object) -> str | None:
    """Why a Zenoh client with config CFG could not connect, in words, or None if unknown.

    Zenoh's own error only says "Unable to connect to any of [...]". This opens one TCP
    connection of its own to each endpoint in turn and, for ``tls/`` endpoints, a TLS
    handshake with the config's CA (the handshake only, then it closes): nothing answers,
    the certificate is not trusted, or (the handshake passes) the router refused the user.
    """
    endpoints = _get(cfg, "connect/endpoints")
    if isinstance(endpoints, dict):
        endpoints = endpoints.get(_get(cfg, "mode") or "client", [])
    user = _get(cfg, "transport/auth/usrpwd/user")
    ca = _get(cfg, "transport/link/tls/root_ca_certificate")
    ca64 = _get(cfg, "transport/link/tls/root_ca_certificate_base64")
    verify_name = _get(cfg, "transport/link/tls/verify_name_on_connect") is not False
    for endpoint in endpoints or []:
        hp = _host_port(endpoint)
        if hp is None:
            continue
        host, port = hp
        try:
            sock = socket.create_connection((host, port), timeout=2.0)
        except OSError as exc:
            reason = exc.strerror or str(exc)
            return f"nothing answers at {host}:{port} ({reason}): is hopper router running there?"
        with sock:
            if endpoint.startswith("tls/"):
                ctx = ssl.SSLContext(ssl.PROTOCOL_TLS_CLIENT)
                ctx.check_hostname = verify_name
                try:
                    if ca64:
                        ctx.load_verify_locations(cadata=base64.b64decode(str(ca64)).decode())
                    elif ca:
                        ctx.load_verify_locations(cafile=str(ca))
                    else:
                        ctx.load_default_certs()
                except (OSError, ValueError, ssl.SSLError) as exc:
                    return f"cannot read the CA certificate {ca or '(inline)'}: {exc}"
                try:
                    with ctx.wrap_socket(sock, server_hostname=host):
                        pass
                except ssl.SSLCertVerificationError as exc:
                    which = "its CA" if (ca or ca64) else "the config names no CA"
                    return (
                        f"the router's TLS certificate at {host}:{port} is not trusted "
                        f"({which}: {exc.verify_message}): use a config from the same "
                        "`hopper secure init` as the router's"
                    )
                except (ssl.SSLError, OSError) as exc:
                    return f"the TLS handshake with {host}:{port} failed: {exc}"
        if user:
            return (
                f"the router at {host}:{port} refused user {user!r}: wrong password, or a user "
                "its users.txt does not have"
            )
        if endpoint.startswith("tls/"):
            return (
                f"the router at {host}:{port} refused the session: it may want a user and "
                "password (transport/auth/usrpwd)"
            )
        return None
    return None


def _key_matches(pattern: str, key: str) -> bool:
    """Zenoh key-expression match for the ACL's own patterns (``*`` one chunk, ``**`` any)."""
    p, k = pattern.split("/"), key.split("/")

    def match(i: int, j: int) -> bool:
        if i == len(p):
            return j == len(k)
        if p[i] == "**":
            return any(match(i + 1, jj) for jj in range(j, len(k) + 1))
        return j < len(k) and (p[i] == "*" or p[i] == k[j]) and match(i + 1, j + 1)

    return match(0, 0)


def acl_refusal(config_file: str | None, key: str, message: str) -> str | None:
    """Why the secure router would drop ``message`` (``put``, ``query``) on ``key`` from the
    user of the Zenoh config ``config_file``, in words; None when it is allowed, or when the
    config names no user of ``hopper secure init`` (no access control known here). Zenoh's
    access control is silent: the publisher is never told."""
    if not config_file:
        return None
    try:
        import zenoh

        user = _get(zenoh.Config.from_file(config_file), "transport/auth/usrpwd/user")
    except Exception:
        return None
    acl = access_control()
    subject = next((s["id"] for s in acl["subjects"] if user in s["usernames"]), None)
    if subject is None:
        return None
    rules = {r["id"]: r for r in acl["rules"]}
    names = next(p["rules"] for p in acl["policies"] if subject in p["subjects"])
    for name in names:
        r = rules[name]
        if (
            "ingress" in r["flows"]
            and message in r["messages"]
            and any(_key_matches(pat, key) for pat in r["key_exprs"])
        ):
            return None
    return (
        f"the router's access control drops it: user {user!r} ({config_file}) may not "
        f"{message} on {key} (hopper secure init gives that right to 'pilot')"
    )
