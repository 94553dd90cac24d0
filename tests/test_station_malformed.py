"""A browser's malformed viser messages against a real `hopper station` (with `hopper sim`).

The browser is a raw websocket client speaking viser 1.1's protocol: it sends msgpack maps
``{"type": <Message class name>, <fields>}`` and receives zstd-compressed msgpack windows of
messages. Without ``groundstation._bridge.MessageGuard`` every bad message below raises in
viser's receive loop and the station closes that browser's websocket (1011).

A viser client counts as connected (the station builds its panel) at its first valid
``ViewerCameraMessage``: sending one after the bad messages proves they were dropped, not
fatal, and that the next valid message still takes effect on the same connection.
"""

from __future__ import annotations

import asyncio
import re
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import msgspec
import pytest
import viser
import websockets
import zstandard
from websockets.asyncio.client import ClientConnection, connect

from robot_link import ModeCommand, ModeRequest, Topics, decode, open_session, zenoh_config
from tests.helpers import free_port, start_station, stop_process_tree

CAMERA = {
    "type": "ViewerCameraMessage",
    "wxyz": [1.0, 0.0, 0.0, 0.0],
    "position": [0.5, -3.5, 1.0],
    "fov": 1.0,
    "near": 0.01,
    "far": 100.0,
    "image_height": 480,
    "image_width": 640,
    "look_at": [0.5, 0.0, 0.35],
    "up_direction": [0.0, 0.0, 1.0],
}
CLICK = {
    "type": "SceneNodeClickMessage",
    "name": "/terrain",
    "instance_index": None,
    "ray_origin": [0.0, -3.0, 1.0],
    "ray_direction": [0.0, 1.0, 0.0],
    "screen_pos": [0.5, 0.5],
    "modifier": None,
}


def pack(d: dict) -> bytes:
    return msgspec.msgpack.encode(d)


def without(d: dict, *keys: str) -> dict:
    return {k: v for k, v in d.items() if k not in keys}


BAD = {
    "camera fov a string": pack({**CAMERA, "fov": "wide"}),
    "camera fields missing": pack(without(CAMERA, "position", "fov", "near")),
    "camera unknown field": pack({**CAMERA, "junk": [1, 2]}),
    "gui update without updates": pack({"type": "GuiUpdateMessage", "uuid": "x"}),
    "gui update unknown field": pack(
        {"type": "GuiUpdateMessage", "uuid": "x", "updates": {}, "junk": 1}
    ),
    "click fields missing": pack({"type": "SceneNodeClickMessage", "name": "/terrain"}),
    "click ray a number": pack({**CLICK, "ray_origin": 5}),
    "garbage bytes": b"\xc1\xff\x00 not msgpack",
    "msgpack list": pack([1, 2, 3]),
    "no type": pack({"uuid": "x"}),
    "unknown type": pack({"type": "NoSuchMessage"}),
    "text frame": "hello",
}

REPORT = re.compile(r"ground station: dropped a bad message from browser (\d+) \((.*)\)")


@dataclass
class Station:
    ws_url: str
    stderr: Path
    modes: list[ModeCommand]

    def reports(self) -> list[tuple[int, str]]:
        text = self.stderr.read_text()
        return [(int(m[1]), m[2]) for m in REPORT.finditer(text)]


@pytest.fixture(scope="module")
def station(tmp_path_factory) -> Iterator[Station]:
    sim_ep = f"tcp/127.0.0.1:{free_port()}"
    st_ep = f"tcp/127.0.0.1:{free_port()}"
    err = tmp_path_factory.mktemp("station") / "stderr.txt"
    hopper = [sys.executable, "-m", "hopper"]
    procs = [subprocess.Popen([*hopper, "sim", "--listen", sim_ep])]
    try:
        st, url = start_station("--connect", sim_ep, "--listen", st_ep, stderr=err)
        procs.append(st)
        url = url.replace("http://", "ws://", 1)
        modes: list[ModeCommand] = []
        with open_session(zenoh_config(connect=[st_ep])) as session:
            subs = [  # mode commands, and the E-stops on their own key
                session.declare_subscriber(
                    key, lambda s: modes.append(decode(s.payload.to_bytes(), ModeCommand))
                )
                for key in (Topics("salto").cmd_mode, Topics("salto").cmd_estop)
            ]
            try:
                yield Station(url, err, modes)
            finally:
                for sub in subs:
                    sub.undeclare()
    finally:
        for p in reversed(procs):
            stop_process_tree(p)
    assert "connection handler failed" not in err.read_text()


def messages(frame: bytes) -> list[dict]:
    """The messages of one server -> browser websocket frame (viser 1.1 wire format)."""
    n = int.from_bytes(frame[:8], "little")
    c = int.from_bytes(frame[8:16], "little")
    inner = zstandard.ZstdDecompressor().decompress(frame[16 : 16 + c], max_output_size=n)
    return msgspec.msgpack.decode(inner)["messages"]


async def open_browser(url: str) -> ClientConnection:
    # An unbounded queue: a browser this test does not read from must not stall its close.
    ws = await connect(
        url, subprotocols=[f"viser-v{viser.__version__}"], max_size=None, max_queue=None
    )
    await wait_for(ws, lambda m: m["type"] == "ReplayDoneMessage")
    return ws


async def wait_for(ws: ClientConnection, cond, timeout: float = 15.0) -> dict:
    """The first message received matching ``cond``; fails if the station closes ``ws``."""
    deadline = time.monotonic() + timeout
    while True:
        left = deadline - time.monotonic()
        assert left > 0, "the station sent no matching message in time"
        try:
            frame = await asyncio.wait_for(ws.recv(), left)
        except websockets.exceptions.ConnectionClosed as exc:
            pytest.fail(f"the station closed this browser's websocket: {exc}")
        for m in messages(frame):
            if cond(m):
                return m


async def still_connected(ws: ClientConnection) -> str:
    """Send the first camera message; return the uuid of this browser's E-STOP once its panel
    arrives, then require live telemetry (robot poses) on the same connection."""
    await ws.send(pack(CAMERA))
    estop = await wait_for(
        ws, lambda m: m["type"] == "GuiButtonMessage" and m["props"]["label"] == "E-STOP"
    )
    for _ in range(10):
        await wait_for(ws, lambda m: m["type"] == "SetPositionMessage", timeout=5.0)
    return estop["uuid"]


@pytest.mark.parametrize("kind", list(BAD))
def test_a_malformed_message_is_dropped_reported_and_the_browser_stays(station, kind):
    async def run() -> None:
        before = len(station.reports())
        ws = await open_browser(station.ws_url)
        try:
            await ws.send(BAD[kind])
            await still_connected(ws)
        finally:
            await ws.close()
        new = station.reports()[before:]
        assert len(new) == 1, new
        assert new[0][1].strip(), "the report says what was wrong"

    asyncio.run(run())


def test_a_burst_is_reported_once_and_valid_messages_still_take_effect(station):
    async def run() -> None:
        before = len(station.reports())
        ws = await open_browser(station.ws_url)
        other = await open_browser(station.ws_url)
        try:
            for _ in range(3):
                for payload in BAD.values():
                    await ws.send(payload)
            await other.send(BAD["gui update without updates"])
            estop = await still_connected(ws)
            await still_connected(other)
            # Each browser's HUD counts its own dropped messages (one more each, now that
            # their panels exist, so that the count changes in front of this test).
            for conn, n in ((ws, 37), (other, 2)):
                await conn.send(BAD["garbage bytes"])
                text = f"Dropped browser messages: {n} (malformed)"
                await wait_for(
                    conn,
                    lambda m, text=text: (
                        m["type"] == "GuiUpdateMessage" and text in str(m["updates"])
                    ),
                )
            # A valid viser GUI message after all that: the E-STOP click reaches the robot.
            t0 = time.time()
            await ws.send(
                pack({"type": "GuiUpdateMessage", "uuid": estop, "updates": {"value": True}})
            )
            deadline = time.monotonic() + 10.0
            while not any(m.mode == ModeRequest.ESTOP and m.t_sent >= t0 for m in station.modes):
                assert time.monotonic() < deadline, "the E-STOP click had no effect"
                await asyncio.sleep(0.02)
            await wait_for(ws, lambda m: m["type"] == "SetPositionMessage")
        finally:
            await ws.close()
            await other.close()
        # 37 bad messages from one browser, two from the other: one line each.
        new = station.reports()[before:]
        assert len(new) == 2, new
        assert len({client for client, _ in new}) == 2, new

    asyncio.run(run())
