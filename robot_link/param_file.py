"""Parameter files (docs/parameters.md): flat YAML, one ``name: value`` per line with the
parameter's meaning as a comment above it, readable without a YAML library. Shared by
``hopper param save|load|diff`` and the station's Parameters folder."""

from __future__ import annotations

from collections.abc import Mapping

__all__ = ["ParamFileError", "diff_lines", "fmt", "format_param_file", "parse_param_file"]


class ParamFileError(ValueError):
    """A parameter file line that is not ``name: number``."""


def fmt(value: float) -> str:
    """A parameter value as people read it (6 significant digits)."""
    return f"{value:.6g}"


def parse_param_file(text: str) -> dict[str, float]:
    """``name: value`` lines (blank lines and ``#`` comments skipped) -> values."""
    out: dict[str, float] = {}
    for n, raw in enumerate(text.splitlines(), 1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        name, sep, value = line.partition(":")
        name, value = name.strip(), value.strip()
        if not sep or not name or not value:
            raise ParamFileError(f"line {n}: {raw.strip()!r} is not 'name: value'")
        if value.lower() in ("true", "false"):
            out[name] = 1.0 if value.lower() == "true" else 0.0
            continue
        try:
            out[name] = float(value)
        except ValueError:
            raise ParamFileError(f"line {n}: {value!r} is not a number") from None
    return out


def format_param_file(listing: Mapping, robot: str) -> str:
    """A ``params/list`` object as a file: every digit, so loading it back changes nothing."""
    lines = [f"# hopper param save: {robot}, parameter version {listing['version']}"]
    for p in listing["params"]:
        lines.append(f"# {p['doc']} [{p['unit'] or 'switch'}]")
        lines.append(f"{p['name']}: {p['value']!r}")
    return "\n".join(lines) + "\n"


def diff_lines(
    current: Mapping[str, Mapping], wanted: Mapping[str, float]
) -> tuple[list[str], list[str]]:
    """What loading ``wanted`` would change against ``current`` (``params/list`` rows by
    name): lines ``  name: now -> wanted unit``, and the names that are not parameters."""
    lines, unknown = [], []
    for name, value in wanted.items():
        p = current.get(name)
        if p is None:
            unknown.append(name)
        elif value != p["value"]:
            lines.append(f"  {name}: {fmt(p['value'])} -> {fmt(value)} {p['unit']}".rstrip())
    return lines, unknown
