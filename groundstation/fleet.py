"""Many robots on one station (docs/architecture.md, "Many robots").

The station finds robots by their liveliness tokens (``hopper/*/alive``) and serves each one
its own page: a :class:`~groundstation.app.GroundStation` with its own viser server, link,
pilot lease, scene and plots, all in this one process and Zenoh session. Every page has a
robot picker (a dropdown at the top of its panel) that moves the browser to the page of the
robot chosen, and ``?robot=NAME`` in a page's URL does the same on arrival.

Why a page (a viser server) per robot rather than one page switching robots per browser:
viser's scene is one per server and is broadcast to every browser, so two browsers of one
server cannot watch two different robots without drawing every scene node per browser
(``client.scene``), the scene, overlays, foothold planner and plots included. One server per
robot keeps each robot's page exactly the single-robot page.
"""

from __future__ import annotations

import json
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import viser
import zenoh

from groundstation._assets import run_script
from robot_link.topics import ALIVE_PATTERN, robot_of_key

__all__ = ["Fleet", "Served", "discover_robots", "picker_script"]

RESCAN_S = 0.5
"""How often the fleet looks for robots that appeared, s."""


def discover_robots(
    session: zenoh.Session, timeout_s: float = 1.0, *, prefer: str | None = None
) -> list[str]:
    """The robots whose robot side is up (liveliness ``hopper/*/alive``), sorted: those seen
    within ``timeout_s`` (a fresh session, or robot sides starting beside it, take a moment),
    or sooner once ``prefer`` is among them."""
    found: set[str] = set()
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and (prefer is None or prefer not in found):
        for reply in session.liveliness().get(ALIVE_PATTERN, timeout=0.3):
            if reply.ok is not None:
                found.add(robot_of_key(str(reply.ok.key_expr)))
        time.sleep(0.1)
    return sorted(found)


@dataclass
class Served:
    """One robot's page."""

    robot: str
    station: object
    """Its GroundStation."""
    port: int
    """The page's public port (the TLS relay's, with TLS)."""
    url: str
    close: Callable[[], None]
    """Stops the page (the station, its relay and recorder)."""
    thread: threading.Thread | None = None
    pickers: dict[int, viser.GuiDropdownHandle] = field(default_factory=dict)


def picker_script(robot: str, ports: dict[str, int]) -> str:
    """The page script that knows where every robot's page is and follows ``?robot=NAME``
    (run again at each change: server scripts replay in order, the newest map wins)."""
    return f"""(() => {{
  window.__hopperFleet = {{robot: {json.dumps(robot)}, ports: {json.dumps(ports)}}};
  const want = new URLSearchParams(location.search).get("robot");
  const port = want !== null && want !== {json.dumps(robot)} ? {json.dumps(ports)}[want] : null;
  if (port && !window.__hopperFleetMoving) {{
    window.__hopperFleetMoving = true;
    location.replace(location.protocol + "//" + location.hostname + ":" + port +
                     "/?robot=" + encodeURIComponent(want));
  }}
}})();"""


class Fleet:
    """Every robot this station sees, each served by ``serve(robot, port)`` (``port`` 0: any
    free one). ``run()`` watches for robots that appear until ``close()``."""

    def __init__(
        self,
        session: zenoh.Session,
        serve: Callable[[str, int], Served | None],
        *,
        say: Callable[[str], None] = lambda text: print(text, flush=True),
    ) -> None:
        self._serve = serve
        self._say = say
        self._lock = threading.Lock()
        self._seen: set[str] = set()
        self.pages: dict[str, Served] = {}
        self._stop = threading.Event()
        self._sub = session.liveliness().declare_subscriber(
            ALIVE_PATTERN, self._on_alive, history=True
        )

    def _on_alive(self, sample: zenoh.Sample) -> None:  # a Zenoh callback: store only
        if sample.kind == zenoh.SampleKind.PUT:
            try:
                robot = robot_of_key(str(sample.key_expr))
            except ValueError:
                return
            with self._lock:
                self._seen.add(robot)

    @property
    def robots(self) -> list[str]:
        """The robots with a page, sorted."""
        return sorted(self.pages)

    def add(self, robot: str, port: int = 0) -> Served | None:
        """Serve ``robot``'s page on ``port`` (None if it could not be served)."""
        served = self._serve(robot, port)
        if served is None:
            return None
        self.pages[robot] = served
        served.station.server.on_client_connect(lambda client: self._add_picker(served, client))
        served.station.server.on_client_disconnect(
            lambda client: served.pickers.pop(client.client_id, None)
        )
        served.thread = threading.Thread(
            target=served.station.run, name=f"station-{robot}", daemon=True
        )
        served.thread.start()
        self._publish_map()
        return served

    # -- the picker -----------------------------------------------------------------------

    def _add_picker(self, served: Served, client: viser.ClientHandle) -> None:
        names = self.robots
        picker = client.gui.add_dropdown(
            "Robot",
            names,
            initial_value=served.robot,
            hint="Robots this station sees: choosing one opens its page (each has its own pilot)",
            order=-1.0,  # above the panel
        )
        served.pickers[client.client_id] = picker

        @picker.on_update
        def _(_event) -> None:
            chosen = picker.value
            target = self.pages.get(chosen)
            if chosen == served.robot or target is None:
                return
            run_script(
                client,
                "location.href = location.protocol + '//' + location.hostname + ':"
                f"{target.port}/?robot=' + encodeURIComponent({json.dumps(chosen)});",
            )

    def _publish_map(self) -> None:
        ports = {name: page.port for name, page in self.pages.items()}
        names = self.robots
        for page in list(self.pages.values()):
            run_script(page.station.server, picker_script(page.robot, ports))
            for picker in list(page.pickers.values()):
                try:
                    picker.options = names
                    picker.value = page.robot
                except Exception as exc:  # a browser that just left
                    print(f"ground station: picker update failed: {exc!r}", file=sys.stderr)

    # -- the loop ---------------------------------------------------------------------------

    def run(self) -> None:
        """Serve robots as they appear, until ``close()``."""
        while not self._stop.wait(RESCAN_S):
            with self._lock:
                new = sorted(self._seen - set(self.pages))
            for robot in new:
                served = self.add(robot)
                if served is not None:
                    self._say(f"Ground station for {robot}: {served.url}")

    def stop(self) -> None:
        self._stop.set()

    def close(self) -> None:
        self._stop.set()
        self._sub.undeclare()
        for page in self.pages.values():
            page.close()  # the station too, which ends its run() loop
            if page.thread is not None:
                page.thread.join(timeout=5)
