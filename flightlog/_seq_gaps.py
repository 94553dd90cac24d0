"""Messages lost before the recorder, counted from the robot side's own message counters.

Every message the robot side sends (state, truth, hop, ack, link, lease, and the parameter
events: params/event, params/answered) carries ``seq``,
numbered 1, 2, 3... by its one publisher; a jump of the counter on a key is that many messages
that never reached the recorder (a Zenoh drop, a radio frame lost). Commands are numbered per
sender (two stations interleave on one key), so they are not checked. The count is taken as
messages arrive, before the recorder's own queue, so the queue's drops are not counted twice.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

from robot_link import peek_seq
from robot_link.messages import (
    Ack,
    HopEvent,
    LeaseState,
    LinkStats,
    ParamChanged,
    ParamSetAnswered,
    RobotState,
    Truth,
)

ROBOT_SENT = (
    RobotState,
    Truth,
    HopEvent,
    Ack,
    LinkStats,
    LeaseState,
    ParamChanged,
    ParamSetAnswered,
)
"""What a robot side sends (no commands), each type numbered by one publisher."""


@dataclass(frozen=True)
class Gap:
    """One run of missing messages on a key: ``first``..``last`` (seq, inclusive)."""

    key: str
    first: int
    last: int

    @property
    def missing(self) -> int:
        return self.last - self.first + 1

    def text(self) -> str:
        seqs = f"seq {self.first}" if self.first == self.last else f"seq {self.first}-{self.last}"
        noun = "message" if self.missing == 1 else "messages"
        return f"{self.missing} {noun} on {self.key} never arrived ({seqs})"


class SeqGaps:
    """Counts the jumps of each robot-side key's ``seq`` (any thread)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._last: dict[str, int] = {}
        self.by_key: dict[str, int] = {}
        """Messages missing so far, per key."""

    @property
    def missing(self) -> int:
        """Messages missing so far, all keys."""
        with self._lock:
            return sum(self.by_key.values())

    def observe(self, key: str, payload: bytes) -> Gap | None:
        """The gap before this message, if its seq jumped; None otherwise (also for a key
        that is not the robot side's, a payload too short to tell, the key's first message,
        and a counter that went back: the robot side restarted)."""
        peeked = peek_seq(payload)
        if peeked is None or peeked[0] not in ROBOT_SENT:
            return None
        seq = peeked[1]
        with self._lock:
            last = self._last.get(key)
            self._last[key] = seq
            if last is None or seq <= last + 1:
                return None
            gap = Gap(key, last + 1, seq - 1)
            self.by_key[key] = self.by_key.get(key, 0) + gap.missing
            return gap
