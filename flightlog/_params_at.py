"""The live parameters in force at any time of a flight log (docs/parameters.md): what
``hopper replay`` answers on ``params/list`` at its cursor.

A log holds the parameter set when the recording began (the ``hopper.params`` metadata
record: ``{name: value}`` and ``version``; since the sets were recorded, also
``hopper.params.list``: the robot's whole ``params/list`` object, with units, ranges and
meanings) and every change after it (``ParamChanged`` on ``hopper/{robot}/params/event``,
at its log time). :class:`ParamsInLog` folds the changes up to a time onto the start set.
"""

from __future__ import annotations

import bisect
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from flightlog._format import LIST_METADATA_NAME, PARAMS_METADATA_NAME, read_metadata

__all__ = ["Change", "ParamsInLog"]


@dataclass(frozen=True)
class Change:
    """One recorded ParamChanged: log time (ns), the parameter, its new value, the version."""

    log_ns: int
    name: str
    new: float
    version: int


def _float(value: Any) -> float | None:
    try:
        v = float(value)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


@dataclass(frozen=True)
class ParamsInLog:
    """The start set (``start``: a ``params/list`` object) and the changes in log-time order."""

    start: dict[str, Any]
    changes: tuple[Change, ...]

    @classmethod
    def from_parts(
        cls, metadata: dict[str, dict[str, str]], events: list[tuple[int, Any]]
    ) -> ParamsInLog | None:
        """From a log's metadata records and its ``params/event`` messages ((log ns, JSON
        form)); None when the log holds no parameter set (recorded from a robot without
        live parameters). Malformed entries are skipped, never raised on."""
        values = metadata.get(PARAMS_METADATA_NAME)
        if not values:
            return None
        start_values = {
            k: v for k in values if k != "version" if (v := _float(values[k])) is not None
        }
        version = int(_float(values.get("version")) or 0)
        rows: list[dict[str, Any]] = []
        listing = None
        text = metadata.get(LIST_METADATA_NAME, {}).get("json")
        if text:
            try:
                listing = json.loads(text)
            except ValueError:
                listing = None
        if isinstance(listing, dict) and isinstance(listing.get("params"), list):
            rows = [dict(p) for p in listing["params"] if isinstance(p, dict) and "name" in p]
        known = {p["name"] for p in rows}
        rows += [  # only the value is known: a log from before the whole list was recorded
            {"name": name, "group": name.split(".", 1)[0], "value": v, "default": v}
            for name, v in start_values.items()
            if name not in known
        ]
        for p in rows:
            if p["name"] in start_values:
                p["value"] = start_values[p["name"]]
        changes = []
        for log_ns, d in events:
            if not isinstance(d, dict) or not isinstance(d.get("name"), str):
                continue
            new, ver = _float(d.get("new")), _float(d.get("version"))
            if new is None:
                continue
            changes.append(Change(int(log_ns), d["name"], new, int(ver or 0)))
        changes.sort(key=lambda c: (c.log_ns, c.version))  # ties (one log time): by version
        start = {"format": 1, "version": version, "params": rows}
        return cls(start, tuple(changes))

    @classmethod
    def from_log(cls, path: str | Path, robot: str) -> ParamsInLog | None:
        """Read the parameter set and changes of ROBOT from the log at PATH."""
        from mcap.reader import make_reader

        events = []
        with open(path, "rb") as f:
            for _s, _c, message in make_reader(f).iter_messages(
                topics=[f"hopper/{robot}/params/event"]
            ):
                try:
                    events.append((message.log_time, json.loads(message.data)))
                except ValueError:
                    continue
        return cls.from_parts(read_metadata(path), events)

    def _upto(self, log_ns: int) -> int:
        """How many changes took effect at or before LOG_NS."""
        return bisect.bisect_right([c.log_ns for c in self.changes], log_ns)

    def version_at(self, log_ns: int) -> int:
        """The robot side's parameter version in force at LOG_NS."""
        n = self._upto(log_ns)
        if n == 0:
            return int(self.start["version"])
        return self.changes[n - 1].version or int(self.start["version"]) + n

    def at(self, log_ns: int) -> dict[str, Any]:
        """The ``params/list`` object in force at log time LOG_NS (ns), marked
        ``"replay": {"changes": n}`` (n: the recorded changes folded in)."""
        n = self._upto(log_ns)
        values: dict[str, float] = {}
        for c in self.changes[:n]:
            values[c.name] = c.new
        rows = [
            p | ({"value": values[p["name"]]} if p["name"] in values else {})
            for p in self.start["params"]
        ]
        return {
            "format": self.start["format"],
            "version": self.version_at(log_ns),
            "replay": {"changes": n},
            "params": rows,
        }
