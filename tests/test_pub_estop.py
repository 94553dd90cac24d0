"""`hopper pub KEY '{"mode": "estop"}'` re-sends the E-stop until the robot acknowledges one:
a real `hopper pub` process against a stand-in robot side on real Zenoh (loopback) that
swallows the first E-stops, as a link that is being re-established would."""

from __future__ import annotations

import re
import subprocess
import sys
import threading

from robot_link import (
    Ack,
    Answered,
    DecodeError,
    Mode,
    ModeCommand,
    ModeRequest,
    decode,
    encode,
    open_session,
    zenoh_config,
)
from tests.helpers import free_port

LOST = 3
"""E-stops the stand-in drops before it answers."""


def test_pub_resends_an_estop_until_the_robot_acknowledges_one():
    ep = f"tcp/127.0.0.1:{free_port()}"
    seen: list[ModeCommand] = []
    lock = threading.Lock()
    with open_session(zenoh_config(listen=[ep])) as robot:
        ack_pub = robot.declare_publisher("hopper/salto/ack")

        def on_mode(sample) -> None:
            try:
                cmd = decode(sample.payload.to_bytes(), ModeCommand)
            except DecodeError:
                return
            with lock:
                seen.append(cmd)
                if len(seen) <= LOST:
                    return  # lost on the way, as far as the sender can tell
            ack = Ack(
                seq=len(seen),
                command_seq=cmd.seq,
                accepted=True,
                mode=Mode.ESTOP,
                reason="e-stop latched",
                answers=Answered.MODE,
                client=cmd.sender,
            )
            ack_pub.put(encode(ack))

        # the E-stop is asked on cmd/mode and goes out on cmd/estop, the key of E-stops
        sub = robot.declare_subscriber("hopper/salto/cmd/estop", on_mode)
        result = subprocess.run(
            [sys.executable, "-m", "hopper", "pub", "hopper/salto/cmd/mode", '{"mode": "estop"}']
            + ["--connect", ep],
            capture_output=True,
            text=True,
            timeout=60,
        )
        sub.undeclare()
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith("Ack: estop accepted, mode estop"), result.stdout
    with lock:
        modes = {c.mode for c in seen}
        seqs = [c.seq for c in seen]
    # LOST + 1 unless a re-send left while the first answer was on its way
    assert modes == {ModeRequest.ESTOP} and len(seen) >= LOST + 1, seqs
    assert seqs == sorted(set(seqs))  # each re-send is a new command (its own seq)
    assert all(c.lease == 0 for c in seen)  # no lease needed, none asked for
    m = re.search(r"e-stop sent (\d+) times", result.stderr)
    assert m and LOST + 1 <= int(m.group(1)) <= len(seen), result.stderr
