"""Why a serial port would not open, in one line a user can act on (``hopper xbee`` and
``hopper emulate`` both say it). Pure: an exception in, text out."""

from __future__ import annotations

import errno
import os

__all__ = ["serial_error_reason", "serial_open_problem"]


def _errno_of(exc: BaseException) -> int | None:
    """The OS error number behind ``exc``: pyserial puts it in ``errno`` for a failed open and
    leaves it on the chained ``termios.error`` when the file is not a terminal."""
    for e in (exc, exc.__cause__, exc.__context__):
        if e is None:
            continue
        code = getattr(e, "errno", None)
        if code is None and e.args and isinstance(e.args[0], int):
            code = e.args[0]
        if isinstance(code, int) and code > 0:
            return code
    return None


def serial_error_reason(exc: BaseException) -> str:
    """The OS's words for why a serial port failed, e.g. "No such file or directory"; a file
    that opens but is no terminal (a regular file, /dev/null) gives "not a serial port
    (Inappropriate ioctl for device)"."""
    code = _errno_of(exc)
    if code == errno.ENOTTY:
        return f"not a serial port ({os.strerror(code)})"
    if code is not None:
        return os.strerror(code)
    return str(exc) or type(exc).__name__


def serial_open_problem(port: str, exc: BaseException) -> str:
    """One line naming ``port`` and what is wrong with it: "serial port /dev/ttyUSB0 not
    found", "serial port /dev/ttyUSB0: Permission denied", ..."""
    if _errno_of(exc) == errno.ENOENT:
        return f"serial port {port} not found"
    return f"serial port {port}: {serial_error_reason(exc)}"
