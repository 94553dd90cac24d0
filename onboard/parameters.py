"""The robot's tunable parameters: one declaration each, generated from the parameter
dataclasses (their defaults and their attribute docstrings), with the unit, range and safe
point declared here beside them. Pure: no I/O; the robot side serves them
(``robot_link.robot_side.params``), ``hopper param`` and the station edit them.

A name is ``GROUP.FIELD`` (``shove.k_x``: :class:`~onboard.shove.ShoveParams`' ``k_x``, the
SHOVE gain K_x of thesis section 3.2). :func:`values_of` reads the values in force from a
:class:`~onboard.brain.BrainParams`; :func:`with_values` returns the BrainParams with some
changed (frozen dataclasses: a new object, swapped in by the caller at a safe point).
"""

from __future__ import annotations

import ast
import dataclasses
import enum
import inspect
import math
import re
import textwrap
from dataclasses import dataclass
from functools import cache

from .brain import BrainParams
from .shove import ShoveParams

__all__ = [
    "PARAMETERS",
    "Applies",
    "ParamError",
    "ParamSpec",
    "by_name",
    "check_value",
    "values_of",
    "with_values",
]


class Applies(enum.Enum):
    """When a new value takes effect."""

    NEXT_FLIGHT = "next flight"
    """At the next flight phase (or now, when the robot is not hopping): never mid-stance."""
    RESTART = "restart"
    """Read once at start: shown, not settable live."""


class ParamError(ValueError):
    """An unknown name or a value that is not a number of the parameter's kind."""


@dataclass(frozen=True, kw_only=True)
class ParamSpec:
    """One tunable parameter."""

    name: str
    """``group.field``, e.g. ``shove.k_x``."""
    group: str
    """The group (the dataclass it lives in): ``shove``, ``brain``."""
    kind: str
    """``float``, ``int`` or ``bool`` (a bool travels as 0 or 1)."""
    unit: str
    """SI unit, ``1`` for a ratio, ``''`` for a switch."""
    minimum: float
    maximum: float
    """The range a set is clamped to (inclusive)."""
    default: float
    """The dataclass default."""
    doc: str
    """One line: what it is, with its thesis section (from the attribute's docstring)."""
    applies: Applies

    def to_json(self) -> dict:
        d = dataclasses.asdict(self)
        d["applies"] = self.applies.value
        return d


@cache
def _attribute_docs(cls: type) -> dict[str, str]:
    """Attribute docstrings of a dataclass (the string literal under each field)."""
    tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
    body = tree.body[0].body  # type: ignore[attr-defined]
    docs: dict[str, str] = {}
    for node, after in zip(body, body[1:], strict=False):
        if (
            isinstance(node, ast.AnnAssign)
            and isinstance(node.target, ast.Name)
            and isinstance(after, ast.Expr)
            and isinstance(after.value, ast.Constant)
            and isinstance(after.value.value, str)
        ):
            docs[node.target.id] = " ".join(after.value.value.split())
    return docs


def _first_sentence(text: str) -> str:
    head = re.split(r"(?<!Fig)(?<!eq)\.\s+", text, maxsplit=1)[0].rstrip(".")
    return head if len(head) <= 160 else head[:157] + "..."


def _declare(
    cls: type,
    group: str,
    ranges: dict[str, tuple[str, float, float, str]],
    applies: Applies,
) -> tuple[ParamSpec, ...]:
    """Specs of ``cls``' fields named in ``ranges``: ``field -> (unit, minimum, maximum,
    thesis section)``; default and meaning come from the dataclass."""
    defaults = {f.name: f.default for f in dataclasses.fields(cls)}
    docs = _attribute_docs(cls)
    out = []
    for field_name, (unit, lo, hi, thesis) in ranges.items():
        default = defaults[field_name]
        kind = "bool" if isinstance(default, bool) else type(default).__name__
        out.append(
            ParamSpec(
                name=f"{group}.{field_name}",
                group=group,
                kind=kind,
                unit=unit,
                minimum=lo,
                maximum=hi,
                default=float(default),
                doc=f"{_first_sentence(docs.get(field_name, field_name))} ({thesis})",
                applies=applies,
            )
        )
    return tuple(out)


PARAMETERS: tuple[ParamSpec, ...] = _declare(
    ShoveParams,
    "shove",
    {
        "k_x": ("rad/(m/s)", 0.0, math.radians(5.0), "section 3.2"),
        "k_y": ("rad/(m/s)", 0.0, math.radians(5.0), "section 3.2"),
        "k_e": ("1", 0.0, 1.0, "section 3.2"),
        "velocity_error_max": ("m/s", 0.0, 2.0, "section 3.2"),
        "correction_max": ("rad", 0.0, math.radians(3.0), "section 3.2"),
        "deadbeat_fraction": ("1", 0.0, 1.5, "section 3.2"),
    },
    Applies.NEXT_FLIGHT,
) + _declare(
    BrainParams,
    "brain",
    {
        "raibert_k": ("s", 0.0, 0.06, "section 2.3"),
        "td_pitch_max": ("rad", math.radians(5.0), math.radians(45.0), "section 2.2"),
        "plan_stance_time": ("s", 0.0, 0.12, "section 2.3"),
        "vx_per_vz": ("1", 0.0, 1.0, "section 3.3"),
        "shove_enabled": ("", 0.0, 1.0, "section 3.2"),
    },
    Applies.NEXT_FLIGHT,
)
"""Every parameter the robot side serves, in display order."""


def by_name() -> dict[str, ParamSpec]:
    """PARAMETERS by name."""
    return {p.name: p for p in PARAMETERS}


def check_value(spec: ParamSpec, value: float) -> tuple[float, bool]:
    """``(value in range, clamped?)``: a bool is 0 or 1, an int rounds; NaN is an error."""
    if not math.isfinite(value):
        raise ParamError(f"{spec.name}: {value} is not a finite number")
    if spec.kind == "bool":
        if value not in (0.0, 1.0):
            raise ParamError(f"{spec.name} is a switch: 0 or 1, not {value:g}")
        return value, False
    if spec.kind == "int":
        value = float(round(value))
    inside = min(spec.maximum, max(spec.minimum, value))
    return inside, inside != value


def values_of(params: BrainParams) -> dict[str, float]:
    """The value in force of every parameter, by name."""
    out = {}
    for spec in PARAMETERS:
        owner = params.shove if spec.group == "shove" else params
        out[spec.name] = float(getattr(owner, spec.name.split(".", 1)[1]))
    return out


def with_values(params: BrainParams, values: dict[str, float]) -> BrainParams:
    """``params`` with the parameters named in ``values`` changed (names must be known)."""
    known = by_name()
    shove: dict[str, object] = {}
    brain: dict[str, object] = {}
    for name, value in values.items():
        spec = known.get(name)
        if spec is None:
            raise ParamError(f"unknown parameter {name!r}")
        field_name = name.split(".", 1)[1]
        typed: object = bool(value) if spec.kind == "bool" else value
        (shove if spec.group == "shove" else brain)[field_name] = typed
    if shove:
        brain["shove"] = dataclasses.replace(params.shove, **shove)
    return dataclasses.replace(params, **brain)
