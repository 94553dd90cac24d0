"""The Parameters folder of every page: the robot's live parameters (docs/parameters.md).

The station asks the robot's ``params/list`` until it answers, then draws one input per
parameter in a sub-folder per group (label ``name *`` when changed since the robot side
started; the hint gives meaning, unit and range). The pilot's edit goes out as a signed
ParamSet from a thread of its own; the page's status line shows the robot's answer:
pending, then applied (from the ParamChanged event), clamped (the input shows the value the
robot took) or refused with the reason (the input goes back to the value in force). Every
page follows every change, whoever made it. Watchers see the values, disabled.

In front of a replay (``hopper replay``) the folder is read only: a list of the values in
force at the replay's cursor, as the replay answers ``params/list`` (asked every
``REPLAY_ASK_S``), each parameter marked ``*`` when changed since the recorded robot side
started.
"""

from __future__ import annotations

import collections
import threading
import time
from collections.abc import Callable
from typing import Any

import viser
import zenoh

from groundstation._params_file import FileControls
from robot_link import ParamAnswer, ParamChanged, ParamStatus

__all__ = ["ParamsPanel"]

REPLAY_TEXT = "Parameters: none in this recording (a replay)"
REPLAY_ASK_S = 0.5
"""How often a station in front of a replay asks for the parameters at its cursor, s."""
REPLAY_SILENT_S = 3.0
"""No answer from the replay for this long: the folder stops showing its last list, s."""
NONE_TEXT = (
    "Parameters: the robot side serves none (no answer on params/list: a radio robot or the "
    "reference controller); asked again every 2 s"
)

RETRY_S = 2.0
"""How often the station asks for the list while the robot has not answered, s."""


def _fmt(value: float) -> str:
    return f"{value:.6g}"


class _Page:
    """One browser's Parameters folder."""

    def __init__(
        self,
        gui: viser.GuiApi,
        folder: viser.GuiFolderHandle,
        status: viser.GuiMarkdownHandle,
        client: viser.ClientHandle | None = None,
    ) -> None:
        self.gui = gui
        self.client = client
        self.file: FileControls | None = None
        self.folder = folder
        self.status = status
        self.inputs: dict[str, Any] = {}
        self.built = False
        self.pending: dict[str, float] = {}


class ParamsPanel:
    """Parameters for all pages of one station. ``link``: the RobotLink; ``credentials(id)``
    what a browser's commands carry (the lease's); ``is_pilot(id)``."""

    def __init__(
        self,
        link,
        *,
        credentials: Callable[[int], dict[str, Any]],
        is_pilot: Callable[[int], bool],
    ) -> None:
        self.link = link
        self._credentials = credentials
        self._is_pilot = is_pilot
        self.listing: dict | None = None
        self._specs: dict[str, dict] = {}
        self._lock = threading.Lock()
        self._pages: dict[int, _Page] = {}
        self._events: collections.deque[ParamChanged] = collections.deque(maxlen=256)
        self._answers: collections.deque[tuple[int, str, float, ParamAnswer | None]] = (
            collections.deque(maxlen=256)
        )
        self._next_ask = 0.0
        self._asking = False
        self._unanswered = 0
        """Asks for the list that got no answer so far."""
        self.replay_text: str | None = None
        """A replay: the folder's read-only text for the newest answer (None: no answer)."""
        self._replay_answered = 0.0
        """When the replay last answered its list (monotonic s)."""
        link.listeners["param"].append(self._events.append)  # the Zenoh thread: queue only

    # -- pages ----------------------------------------------------------------------------

    def build(
        self, gui: viser.GuiApi, client_id: int, client: viser.ClientHandle | None = None
    ) -> None:
        """The folder of one browser (its inputs come when the robot's list is known);
        ``client``: the browser, to which Save sends its file."""
        folder = gui.add_folder("Parameters", expand_by_default=False)
        with folder:
            status = gui.add_markdown("Parameters: waiting for the robot's list...")
        with self._lock:
            self._pages[client_id] = _Page(gui, folder, status, client)

    def forget(self, client_id: int) -> None:
        with self._lock:
            self._pages.pop(client_id, None)

    def _build_inputs(self, page: _Page, client_id: int) -> None:
        listing = self.listing
        assert listing is not None
        groups: dict[str, list[dict]] = {}
        for p in listing["params"]:
            groups.setdefault(p["group"], []).append(p)
        with page.folder:
            for group, params in groups.items():
                with page.gui.add_folder(group, expand_by_default=group == "shove"):
                    for p in params:
                        page.inputs[p["name"]] = self._add_input(page, client_id, p)
            page.file = FileControls(
                page.gui,
                page.client,
                robot=self.link.topics.robot,
                listing=lambda: self.listing,
                is_pilot=lambda: self._is_pilot(client_id),
                send=lambda changes: self._send_many(client_id, changes),
            )
        page.status.content = "Parameters: edit a value to set it (the pilot only)"
        page.built = True

    def _add_input(self, page: _Page, client_id: int, p: dict):
        gui = page.gui
        hint = (
            f"{p['doc']}. Unit {p['unit'] or 'switch'}, range [{_fmt(p['minimum'])}, "
            f"{_fmt(p['maximum'])}], at start {_fmt(p['default'])}; applies at the "
            f"{p['applies']}"
        )
        label = self._label(p)
        if p["kind"] == "bool":
            handle = gui.add_checkbox(label, bool(p["value"]), hint=hint)
        else:
            step = (p["maximum"] - p["minimum"]) / 1000.0 or 0.001
            handle = gui.add_number(
                label,
                initial_value=float(p["value"]),
                min=float(p["minimum"]),
                max=float(p["maximum"]),
                step=step,
                hint=hint,
            )
        handle.disabled = not self._is_pilot(client_id)
        name = p["name"]
        handle.on_update(lambda event: self._edited(client_id, name, event))
        return handle

    @staticmethod
    def _label(p: dict) -> str:
        return f"{p['name']} *" if p["value"] != p["default"] else p["name"]

    # -- sets -----------------------------------------------------------------------------

    def _edited(self, client_id: int, name: str, event) -> None:
        if event.client is None:  # the station moved it (a change the robot reported)
            return
        value = float(event.target.value)
        with self._lock:
            page = self._pages.get(client_id)
        if page is None or not self._is_pilot(client_id):
            return
        page.pending[name] = value
        page.status.content = f"**{name}**: asking {_fmt(value)}..."
        threading.Thread(
            target=self._send, args=(client_id, name, value), name="param-set", daemon=True
        ).start()

    def _send(self, client_id: int, name: str, value: float) -> None:
        answer = self.link.set_param(name, value, **self._credentials(client_id))
        self._answers.append((client_id, name, value, answer))

    def _send_many(self, client_id: int, changes: dict[str, float]) -> None:
        """A loaded file's or a reset's changes, one set after the other (viser's thread)."""
        with self._lock:
            page = self._pages.get(client_id)
        if page is None or not self._is_pilot(client_id):
            return
        page.pending.update(changes)
        names = ", ".join(changes)
        page.status.content = f"**{names}**: asking {len(changes)} value(s)..."

        def send_all() -> None:
            for name, value in changes.items():
                self._send(client_id, name, value)

        threading.Thread(target=send_all, name="param-set", daemon=True).start()

    # -- the station's loop ---------------------------------------------------------------

    def update(self) -> None:
        """From the station's loop: ask for the list until known, build pages, show answers
        and changes, keep inputs enabled for the pilot only."""
        now = time.monotonic()
        if self.link.read_only:  # a replay: the values at its cursor, nothing to tune
            if not self._asking and now >= self._next_ask:
                self._next_ask = now + REPLAY_ASK_S
                self._asking = True
                threading.Thread(target=self._ask_replay, name="param-list", daemon=True).start()
            text = self.replay_text or REPLAY_TEXT
            with self._lock:
                for page in self._pages.values():
                    if page.status.content != text:
                        page.status.content = text
            return
        if self.listing is None and not self._asking and now >= self._next_ask:
            self._next_ask = now + RETRY_S
            self._asking = True
            threading.Thread(target=self._ask, name="param-list", daemon=True).start()
        with self._lock:
            pages = dict(self._pages)
        if self.listing is None and self._unanswered:
            for page in pages.values():
                if page.status.content != NONE_TEXT:
                    page.status.content = NONE_TEXT
        if self.listing is not None:
            for client_id, page in pages.items():
                if not page.built:
                    self._build_inputs(page, client_id)
                pilot = self._is_pilot(client_id)
                for handle in page.inputs.values():
                    if handle.disabled == pilot:
                        handle.disabled = not pilot
        while self._answers:
            client_id, name, value, answer = self._answers.popleft()
            page = pages.get(client_id)
            if page is not None:
                self._show_answer(page, name, value, answer)
        while self._events:
            self._apply_event(self._events.popleft(), pages)

    def _ask(self) -> None:
        try:
            try:
                listing = self.link.list_params()
            except zenoh.ZError:  # the session closed under the query: the station is stopping
                return
            if listing is not None and "replay" in listing:
                return  # a replay's (its info not read yet): no inputs, the read-only list
            if listing is not None:
                self._specs = {p["name"]: p for p in listing["params"]}
                self.listing = listing
            else:
                self._unanswered += 1
        finally:
            self._asking = False

    def _ask_replay(self) -> None:
        try:
            try:
                listing = self.link.list_params(timeout_s=1.0)
            except zenoh.ZError:  # the session closed under the query: the station is stopping
                return
            now = time.monotonic()
            if listing is not None:
                self.replay_text, self._replay_answered = replay_text(listing), now
            elif now - self._replay_answered > REPLAY_SILENT_S:  # one late answer: keep it
                self.replay_text = None
        finally:
            self._asking = False

    def _show_answer(
        self, page: _Page, name: str, value: float, answer: ParamAnswer | None
    ) -> None:
        handle = page.inputs.get(name)
        if answer is None:
            page.pending.pop(name, None)
            page.status.content = f"**{name}**: no answer from the robot in 2 s (not set)"
            return
        note = f" ({answer.reason})" if answer.reason else ""
        if answer.status is ParamStatus.REFUSED:
            page.pending.pop(name, None)
            page.status.content = f"**{name}**: refused: {answer.reason}"
        elif answer.status is ParamStatus.PENDING:
            page.status.content = f"**{name}**: pending {_fmt(answer.value)}{note}"
            return  # the ParamChanged says when it is in force
        else:
            page.pending.pop(name, None)
            word = "applied" if answer.status is ParamStatus.APPLIED else "unchanged"
            page.status.content = f"**{name}** = {_fmt(answer.value)}: {word}{note}"
        if handle is not None and answer.status is not ParamStatus.APPLIED:
            handle.value = answer.value  # the value in force (clamped, or refused: the old)

    def _apply_event(self, e: ParamChanged, pages: dict[int, _Page]) -> None:
        spec = self._specs.get(e.name)
        if spec is not None:
            spec["value"] = e.new
        for page in pages.values():
            handle = page.inputs.get(e.name)
            if handle is not None:
                handle.value = bool(e.new) if isinstance(handle.value, bool) else e.new
                if spec is not None:
                    handle.label = self._label(spec)
            if page.pending.pop(e.name, None) is not None or not page.pending:
                page.status.content = (
                    f"**{e.name}** = {_fmt(e.new)}: applied at t={e.t:.3f} s "
                    f"(was {_fmt(e.old)}, by {e.by or 'unnamed'})"
                )


def replay_text(listing: dict) -> str:
    """The read-only folder of a replay: the values in force at its cursor, by group."""
    rows = [p for p in listing.get("params", []) if isinstance(p, dict) and "name" in p]
    n = (listing.get("replay") or {}).get("changes", 0)
    lines = [
        f"**At the replay's cursor** (read only): version {listing.get('version', 0)}, "
        f"{n} recorded change{'s' if n != 1 else ''} so far",
        "",
    ]
    for p in rows:
        changed = " *" if p.get("value") != p.get("default") else ""
        unit = f" {p['unit']}" if p.get("unit") else ""
        lines.append(f"- `{p['name']}{changed}` = {_fmt(float(p.get('value', 0.0)))}{unit}")
    return "\n".join(lines)
