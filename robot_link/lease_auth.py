"""Commands signed with the pilot lease's secret (docs/safety.md, invariant 2).

A grant gives its client a 16-byte key, in the reply to its own query only (never in a
published message). Each command the holder sends carries ``auth_seq`` (a counter of its own
per message type, which must increase: replay protection) and ``auth``, the first 16 bytes
of HMAC-SHA256 over the command's encoding with ``auth`` empty, as 32 hex digits. A process
that sees every published byte cannot make a valid ``auth`` without the key, and a command
it saw cannot be accepted twice.

Used by both ends: :class:`robot_link.lease_link.LeaseClient` signs, the robot side's
:class:`robot_link.robot_side.lease.PilotLease` checks.
"""

from __future__ import annotations

import dataclasses
import hashlib
import hmac
import secrets
from typing import TypeVar

from robot_link._schema import encode

__all__ = ["AUTH_HEX", "KEY_BYTES", "new_key", "sign", "signature", "verify"]

KEY_BYTES = 16
"""A grant's secret, bytes."""
AUTH_HEX = 32
"""Hex digits of a command's ``auth`` (16 bytes of HMAC-SHA256)."""

T = TypeVar("T")


def new_key() -> bytes:
    return secrets.token_bytes(KEY_BYTES)


def signature(msg: object, key: bytes) -> str:
    """``auth`` of ``msg`` under ``key``: HMAC-SHA256 of its encoding with ``auth`` empty."""
    unsigned = dataclasses.replace(msg, auth="")
    return hmac.new(key, encode(unsigned), hashlib.sha256).hexdigest()[:AUTH_HEX]


def sign(msg: T, key: bytes, *, lease: int, auth_seq: int) -> T:
    """``msg`` with the grant's token, ``auth_seq`` and its ``auth``."""
    stamped = dataclasses.replace(msg, lease=lease, auth_seq=auth_seq, auth="")
    return dataclasses.replace(stamped, auth=signature(stamped, key))


def verify(msg: object, key: bytes) -> bool:
    """Whether ``msg.auth`` is its signature under ``key`` (constant-time compare)."""
    auth = getattr(msg, "auth", "")
    if len(auth) != AUTH_HEX:
        return False
    return hmac.compare_digest(auth, signature(msg, key))
