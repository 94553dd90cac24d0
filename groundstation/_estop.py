"""The E-stop as the station sends it: re-sent until the robot says it is latched.

One E-stop ModeCommand can be lost on the way (a link cut, a client session that is being
re-opened through a router, a radio frame): Zenoh over TCP drops what it cannot deliver
while the session is down. So a pressed E-stop (the page's button, Esc, the gamepad's B) stays
*pending* and goes out again every ``RESEND_S`` until the robot says it is latched: its
RobotState's ``estop`` flag, or, for a robot side that streams no telemetry (salto1p
firmware), an accepted Ack of one of these E-stops. Until then the HUD says "E-stop sent,
waiting for the robot..." and never "LATCHED" (docs/architecture.md, "Safety rules").
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable

from robot_link import Ack, Mode, ModeCommand, RobotState

RESEND_S = 0.2
"""A pending E-stop goes out again this often, s: several times within one 0.5 s round trip
of a jittery link, and no flood (the robot acknowledges each)."""


class EstopSender:
    """A pending E-stop and its re-sends. ``send()`` publishes one E-stop ModeCommand (or
    None when nothing can be sent, e.g. to a replay). Thread-safe: pressed from viser's
    threads, ticked from the station's loop."""

    def __init__(self, send: Callable[[int], ModeCommand | None]) -> None:
        self._send = send
        self._lock = threading.Lock()
        self._pending_since: float | None = None
        self._client = 0
        self._last_send = 0.0
        self._seqs: set[int] = set()
        self.sends = 0
        """E-stop commands sent for the pending E-stop (the first included)."""
        self.confirmed_after_s: float | None = None
        """From the press to the robot's word that it latched, for the last E-stop, s."""

    @property
    def pending(self) -> bool:
        """An E-stop was pressed and the robot has not yet said it is latched."""
        return self._pending_since is not None

    @property
    def pending_sends(self) -> int | None:
        """E-stops sent so far for the pending E-stop, or None when none is pending."""
        return self.sends if self._pending_since is not None else None

    def press(self, client_id: int) -> None:
        """An E-stop from browser ``client_id``: send now, then keep sending until confirmed
        (pressing again while pending sends once more and keeps the first press's time)."""
        with self._lock:
            if self._pending_since is None:
                self._pending_since = time.monotonic()
                self._seqs.clear()
                self.sends = 0
            self._client = client_id
            self._send_now()

    def tick(
        self,
        state: RobotState | None,
        ack: Ack | None,
        *,
        telemetry: bool,
        state_arrival: float = math.inf,
    ) -> None:
        """From the station's loop: confirm from the robot's newest state (or Ack, for a robot
        without telemetry), else re-send when due. ``state_arrival``: when that state
        arrived (time.monotonic()); one from before the press does not count (it may predate
        a clear still on its way)."""
        with self._lock:
            if self._pending_since is None:
                return
            if telemetry and state_arrival < self._pending_since:
                state = None
            if self._confirmed(state, ack, telemetry):
                self.confirmed_after_s = time.monotonic() - self._pending_since
                self._pending_since = None
                return
            if time.monotonic() - self._last_send >= RESEND_S:
                self._send_now()

    def _confirmed(self, state: RobotState | None, ack: Ack | None, telemetry: bool) -> bool:
        if telemetry:
            return state is not None and state.estop
        return (
            ack is not None
            and ack.accepted
            and ack.mode is Mode.ESTOP
            and ack.command_seq in self._seqs
        )

    def _send_now(self) -> None:
        cmd = self._send(self._client)
        self._last_send = time.monotonic()
        if cmd is not None:
            self._seqs.add(cmd.seq)
            self.sends += 1
