"""The state banner over the 3D view: what the operator must not miss, in words and colour.

:func:`banner_items` decides (pure); :class:`Banner` sends each browser its items when they
change, and ``web_assets/banner.js`` draws them over the top of the canvas (a page overlay,
since viser's GUI lives in the side panel, which may be scrolled or collapsed).
"""

from __future__ import annotations

import json
import threading
from dataclasses import asdict, dataclass

import viser

from groundstation._assets import run_script
from robot_link import Mode, Phase, RobotState


@dataclass(frozen=True)
class BannerItem:
    """One line of the banner."""

    title: str
    """The state in capitals: what the test and the operator look for."""
    detail: str
    level: str
    """``danger`` (red), ``warning`` (orange) or ``info`` (blue)."""


def banner_items(
    *,
    alive: bool,
    state: RobotState | None,
    fallen: bool,
    is_pilot: bool,
    pilot: str | None,
    replay: bool,
) -> list[BannerItem]:
    """The banner of one browser, most urgent first: ``alive``: the robot side's liveliness
    and state stream; ``fallen``: Truth says the chassis touched the ground; ``is_pilot``:
    this browser commands; ``pilot``: who does; ``replay``: the robot side is a replay."""
    items: list[BannerItem] = []
    if replay:
        items.append(BannerItem("REPLAY", "a recording plays; nothing here commands", "warning"))
    if not alive:
        items.append(
            BannerItem("LINK LOST", "no state from the robot: what is shown is old", "danger")
        )
    elif state is not None:
        if state.estop or state.mode is Mode.ESTOP:
            items.append(
                BannerItem("E-STOP LATCHED", "actuators off: Clear E-stop, then Hop", "danger")
            )
        if fallen or state.phase is Phase.FALLEN:
            items.append(BannerItem("FALLEN", "press Hop to pick the robot up", "danger"))
        if state.mode is Mode.STAND:
            items.append(BannerItem("STANDING", "balancing on the leg: Hop to hop", "info"))
        elif state.mode is Mode.LEAP:
            items.append(BannerItem("LEAPING", "to the first foothold, then stands", "info"))
        elif state.mode is Mode.LAND:
            items.append(BannerItem("LANDING", "lands balanced, then stands", "info"))
    if not replay and not is_pilot:
        items.append(
            BannerItem("NOT PILOT", f"view only: the pilot is {pilot or 'nobody'}", "warning")
        )
    return items


class Banner:
    """Sends each browser its banner items when they change (a small script per change)."""

    def __init__(self) -> None:
        self._sent: dict[int, str] = {}
        self._lock = threading.Lock()

    def show(self, client: viser.ClientHandle, items: list[BannerItem]) -> None:
        data = json.dumps([asdict(i) for i in items])
        with self._lock:
            if self._sent.get(client.client_id) == data:
                return
            self._sent[client.client_id] = data
        # banner.js may run before or after this: it draws window.__hopperBannerItems.
        run_script(
            client,
            f"window.__hopperBannerItems = {data};"
            " if (window.__hopperBanner) window.__hopperBanner.render();",
        )

    def forget(self, client_id: int) -> None:
        with self._lock:
            self._sent.pop(client_id, None)
