"""The Parameters folder's file and reset controls (docs/parameters.md): save the values in
force to a file (the browser downloads it, the format of ``hopper param save``), load a file
or reset to the start values with the diff shown first, applied only when the pilot presses
Apply (each change then a set whose answer the status line shows, as for an edit).

One :class:`FileControls` per browser; its callbacks run on viser's thread and only read
the panel's copy of the values in force (``current()``) and hand the sets to ``send``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import viser

from robot_link.param_file import ParamFileError, diff_lines, format_param_file, parse_param_file

__all__ = ["FileControls", "proposal_text"]


def proposal_text(title: str, current: Mapping[str, Mapping], wanted: Mapping[str, float]):
    """(markdown of the diff, the changes by name) of applying ``wanted`` to ``current``."""
    lines, unknown = diff_lines(current, wanted)
    changes = {n: v for n, v in wanted.items() if n in current and v != current[n]["value"]}
    noun = "change" if len(lines) == 1 else "changes"
    parts = [f"**{title}**: {len(lines)} {noun}"]
    parts += [f"- `{line.strip()}`" for line in lines]
    if unknown:
        parts.append("Not parameters of this robot (ignored): " + ", ".join(unknown))
    if not lines:
        parts.append("Nothing to apply: the robot has these values already.")
    return "\n".join(parts), changes


class FileControls:
    """Save, Load, Reset and the pending proposal (Apply / Cancel) of one browser."""

    def __init__(
        self,
        gui: viser.GuiApi,
        client: viser.ClientHandle | None,
        *,
        robot: str,
        listing: Callable[[], dict | None],
        is_pilot: Callable[[], bool],
        send: Callable[[dict[str, float]], None],
    ) -> None:
        self._client = client
        self._robot = robot
        self._listing = listing
        self._is_pilot = is_pilot
        self._send = send
        self.changes: dict[str, float] = {}
        """The proposal shown, waiting for Apply (empty: none)."""
        with gui.add_folder("File and reset", expand_by_default=True):
            self.save = gui.add_button("Save to file", hint="Download the values in force")
            self.load = gui.add_upload_button(
                "Load file", hint="A file of hopper param save: its diff is shown first"
            )
            self.reset = gui.add_button(
                "Reset to start values",
                hint="Every parameter back to the value the robot side started with: the "
                "diff is shown first",
            )
            self.diff = gui.add_markdown("")
            self.apply = gui.add_button("Apply", visible=False, color="green")
            self.cancel = gui.add_button("Cancel", visible=False)
        self.save.on_click(lambda _: self._save())
        self.load.on_upload(lambda e: self._loaded(e.target.value))
        self.reset.on_click(lambda _: self._reset())
        self.apply.on_click(lambda _: self._apply())
        self.cancel.on_click(lambda _: self._show("", {}))

    def _current(self) -> dict[str, dict]:
        listing = self._listing()
        return {p["name"]: p for p in listing["params"]} if listing is not None else {}

    def _save(self) -> None:
        listing = self._listing()
        if listing is None or self._client is None:
            return
        text = format_param_file(listing, self._robot)
        self._client.send_file_download(
            f"{self._robot}-params.yaml", text.encode(), save_immediately=True
        )
        self.diff.content = f"Saved {len(listing['params'])} parameters to a file."

    def _loaded(self, upload: Any) -> None:
        name = getattr(upload, "name", "the file")
        try:
            wanted = parse_param_file(bytes(upload.content).decode())
        except (ParamFileError, UnicodeDecodeError) as exc:
            self._show(f"**{name}**: not a parameter file ({exc})", {})
            return
        self._show(*proposal_text(f"{name} against the robot", self._current(), wanted))

    def _reset(self) -> None:
        current = self._current()
        wanted = {n: float(p["default"]) for n, p in current.items()}
        self._show(*proposal_text("Reset to the start values", current, wanted))

    def _show(self, text: str, changes: dict[str, float]) -> None:
        self.changes = changes
        self.diff.content = text
        pilot = self._is_pilot()
        self.apply.visible = bool(changes) and pilot
        self.cancel.visible = bool(text)
        if changes and not pilot:
            self.diff.content = text + "\n\nOnly the pilot may apply it."

    def _apply(self) -> None:
        changes, self.changes = self.changes, {}
        self.apply.visible = self.cancel.visible = False
        if changes and self._is_pilot():
            n = len(changes)
            self.diff.content = f"Applying {n} change{'s' if n != 1 else ''}: see below."
            self._send(changes)
