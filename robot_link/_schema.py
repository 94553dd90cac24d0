"""Message declarations -> compact binary codec and JSON form.

Every message is a frozen dataclass whose fields are declared with :func:`wire`, naming the
wire type, the unit and the frame. From that one declaration come

* the binary codec (:func:`encode`, :func:`decode`): a 2-byte header ``[version u8, type u8]``
  followed by the fields little-endian in declaration order; strings and lists carry a u8
  length prefix. Sized for one XBee frame (<= 100 bytes payload) for the telemetry messages.
* the JSON form (:func:`to_json_dict`, :func:`from_json_dict`) used by ``hopper echo/pub``.
* the protocol table (:func:`describe`).

Encoding and JSON parsing raise :class:`MessageError`; decoding bytes raises only
:class:`DecodeError`, whatever the bytes are.
"""

from __future__ import annotations

import dataclasses
import enum
import math
import struct
from collections.abc import Callable, Mapping
from typing import Any, TypeVar

PROTOCOL_VERSION = 6
"""Version byte at the start of every encoded message; bump on any layout change (2: LinkStats
gained the ignored-frame counts and the serial error; 3: the commands carry a pilot lease token
and their sender, Ack says what and whom it answers and gives the token, LeaseRequest and
LeaseState added; 4: HopEvent gained the commanded takeoff velocity, the stance time
and the slip of the stance before its flight; 5: ModeCommand names the E-stop epoch it clears,
RobotState reports the epoch in force; commands and LeaseRequest are signed (lease, auth_seq,
auth); LeaseGrant, the reply to a lease query, carries the grant's key; 6: HopEvent carries
the parameter version in force; ParamSet, ParamAnswer and ParamChanged added)."""

_HEADER = struct.Struct("<BB")

_SCALAR_FORMATS = {
    "f32": "f",
    "f64": "d",
    "u8": "B",
    "u16": "H",
    "u32": "I",
    "bool": "?",
    "enum": "B",
}
_INT_RANGES = {"u8": (0, 0xFF), "u16": (0, 0xFFFF), "u32": (0, 0xFFFFFFFF)}
_MAX_LIST = 255
_MAX_STR = 255
_F32_MAX = struct.unpack("<f", b"\xff\xff\x7f\x7f")[0]


class MessageError(ValueError):
    """A message value, or its JSON form, is not valid (wrong type, range, non-finite...)."""


class DecodeError(MessageError):
    """Bytes that are not a valid encoded message. The only error :func:`decode` raises."""


def wire(
    kind: str,
    *,
    unit: str = "",
    doc: str,
    default: Any = dataclasses.MISSING,
    enum_type: type[enum.IntEnum] | None = None,
    item: type | None = None,
) -> Any:
    """Declare a message field: its wire type, unit, frame/meaning and default.

    ``kind`` is one of f32, f64, u8, u16, u32, bool, enum (with ``enum_type``), str, or list
    (with ``item``, a message-like dataclass of scalar fields).
    """
    if kind not in _SCALAR_FORMATS and kind not in ("str", "list"):
        raise ValueError(f"unknown wire kind {kind!r}")
    meta = {"kind": kind, "unit": unit, "doc": doc, "enum": enum_type, "item": item}
    if kind == "list":
        return dataclasses.field(default_factory=tuple, metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


@dataclasses.dataclass(frozen=True)
class _FieldSpec:
    name: str
    kind: str
    unit: str
    doc: str
    enum_type: type[enum.IntEnum] | None
    item: type | None
    packer: struct.Struct | None = None
    """Little-endian layout of a scalar field, built once at declaration."""


@dataclasses.dataclass(frozen=True)
class MessageSpec:
    """What the codec knows about one message type."""

    cls: type
    type_id: int
    topic: str
    fields: tuple[_FieldSpec, ...]
    doc: str


CATALOGUE: dict[type, MessageSpec] = {}
"""Every declared message, by class."""
_BY_TYPE_ID: dict[int, MessageSpec] = {}
_ITEM_STRUCTS: dict[type, tuple[struct.Struct, tuple[_FieldSpec, ...]]] = {}

T = TypeVar("T")


def _field_specs(cls: type) -> tuple[_FieldSpec, ...]:
    specs = []
    for f in dataclasses.fields(cls):
        if "kind" not in f.metadata:
            raise TypeError(f"{cls.__name__}.{f.name} must be declared with wire()")
        m = f.metadata
        fmt = _SCALAR_FORMATS.get(m["kind"])
        packer = struct.Struct("<" + fmt) if fmt else None
        specs.append(
            _FieldSpec(f.name, m["kind"], m["unit"], m["doc"], m["enum"], m["item"], packer)
        )
    return tuple(specs)


def item(cls: type[T]) -> type[T]:
    """Register a dataclass of scalar fields usable as a list element."""
    specs = _field_specs(cls)
    if any(s.kind not in _SCALAR_FORMATS for s in specs):
        raise TypeError(f"{cls.__name__}: list items may hold scalar fields only")
    fmt = "<" + "".join(_SCALAR_FORMATS[s.kind] for s in specs)
    _ITEM_STRUCTS[cls] = (struct.Struct(fmt), specs)
    return cls


def message(*, type_id: int, topic: str) -> Callable[[type[T]], type[T]]:
    """Register a message dataclass in the catalogue under a wire ``type_id``.

    ``topic`` is the key suffix after ``hopper/{robot}/`` on which the message travels.
    """

    def register(cls: type[T]) -> type[T]:
        if type_id in _BY_TYPE_ID:
            raise TypeError(f"type id {type_id} used twice")
        spec = MessageSpec(cls, type_id, topic, _field_specs(cls), (cls.__doc__ or "").strip())
        CATALOGUE[cls] = spec
        _BY_TYPE_ID[type_id] = spec
        return cls

    return register


# --------------------------------------------------------------------------- validation


def _check_scalar(spec: _FieldSpec, value: Any, where: str) -> Any:
    kind = spec.kind
    if kind in ("f32", "f64"):
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise MessageError(f"{where}: expected a number, got {type(value).__name__}")
        value = float(value)
        if not math.isfinite(value):
            raise MessageError(f"{where}: must be finite, got {value}")
        if kind == "f32" and abs(value) > _F32_MAX:
            raise MessageError(f"{where}: {value} does not fit a 32-bit float")
        return value
    if kind in _INT_RANGES:
        if isinstance(value, bool) or not isinstance(value, int):
            raise MessageError(f"{where}: expected an integer, got {type(value).__name__}")
        lo, hi = _INT_RANGES[kind]
        if not lo <= value <= hi:
            raise MessageError(f"{where}: {value} outside {lo}..{hi}")
        return value
    if kind == "bool":
        if not isinstance(value, bool):
            raise MessageError(f"{where}: expected true or false, got {type(value).__name__}")
        return value
    if kind == "enum":
        assert spec.enum_type is not None
        if isinstance(value, spec.enum_type):
            return value
        raise MessageError(f"{where}: expected {spec.enum_type.__name__}, got {value!r}")
    raise AssertionError(kind)


def validate(msg: Any) -> None:
    """Raise :class:`MessageError` if any field of ``msg`` cannot be encoded."""
    spec = _spec_of(type(msg))
    for f in spec.fields:
        _check_value(f, getattr(msg, f.name), f"{spec.cls.__name__}.{f.name}")


def _check_value(f: _FieldSpec, value: Any, where: str) -> None:
    if f.kind == "str":
        if not isinstance(value, str):
            raise MessageError(f"{where}: expected a string")
        if len(value.encode()) > _MAX_STR:
            raise MessageError(f"{where}: longer than {_MAX_STR} bytes")
    elif f.kind == "list":
        if not isinstance(value, tuple | list) or len(value) > _MAX_LIST:
            raise MessageError(f"{where}: expected a list of at most {_MAX_LIST} items")
        _, item_specs = _ITEM_STRUCTS[f.item]
        for i, it in enumerate(value):
            if not isinstance(it, f.item):
                raise MessageError(f"{where}[{i}]: expected {f.item.__name__}")
            for s in item_specs:
                _check_scalar(s, getattr(it, s.name), f"{where}[{i}].{s.name}")
    else:
        _check_scalar(f, value, where)


def _spec_of(cls: type) -> MessageSpec:
    try:
        return CATALOGUE[cls]
    except KeyError:
        raise MessageError(f"{cls.__name__} is not a declared message") from None


# --------------------------------------------------------------------------- binary codec


def encode(msg: Any) -> bytes:
    """Encode a declared message to bytes; raises :class:`MessageError` on invalid values."""
    spec = _spec_of(type(msg))
    validate(msg)
    out = [_HEADER.pack(PROTOCOL_VERSION, spec.type_id)]
    for f in spec.fields:
        value = getattr(msg, f.name)
        if f.kind == "str":
            raw = value.encode()
            out.append(bytes([len(raw)]) + raw)
        elif f.kind == "list":
            st, item_specs = _ITEM_STRUCTS[f.item]
            out.append(bytes([len(value)]))
            for it in value:
                out.append(st.pack(*(getattr(it, s.name) for s in item_specs)))
        else:
            out.append(f.packer.pack(value))
    return b"".join(out)


def _decode_scalar(f: _FieldSpec, raw: Any, owner: str) -> Any:
    """Check one unpacked scalar; ``owner`` names the message (or list item) for errors."""
    if f.kind in ("f32", "f64") and not math.isfinite(raw):
        raise DecodeError(f"{owner}.{f.name}: non-finite value")
    if f.kind == "enum":
        try:
            return f.enum_type(raw)
        except ValueError:
            raise DecodeError(f"{owner}.{f.name}: {raw} is not a {f.enum_type.__name__}") from None
    return raw


_SEQ = struct.Struct("<I")


def peek_seq(payload: bytes | bytearray | memoryview) -> tuple[type, int] | None:
    """The message type and ``seq`` of encoded bytes, read from the header and the first
    field without decoding the rest (cheap enough for a Zenoh callback). None when the bytes
    are too short, of another protocol version or an unknown type, or of a type whose first
    field is not a u32 ``seq``. It never raises; :func:`decode` says what is wrong."""
    if len(payload) < _HEADER.size + _SEQ.size:
        return None
    version, type_id = _HEADER.unpack_from(payload)
    spec = _BY_TYPE_ID.get(type_id) if version == PROTOCOL_VERSION else None
    first = spec.fields[0] if spec is not None and spec.fields else None
    if first is None or first.name != "seq" or first.kind != "u32":
        return None
    return spec.cls, _SEQ.unpack_from(payload, _HEADER.size)[0]


def decode(payload: bytes | bytearray | memoryview, expected: type[T] | None = None) -> T:
    """Decode bytes made by :func:`encode`.

    Raises :class:`DecodeError` (and nothing else) for any bytes that are not exactly one
    valid message of a known type (or of ``expected`` when given).
    """
    data = bytes(payload)
    if len(data) < _HEADER.size:
        raise DecodeError(f"{len(data)} bytes is shorter than the header")
    version, type_id = _HEADER.unpack_from(data)
    if version != PROTOCOL_VERSION:
        raise DecodeError(f"protocol version {version}, expected {PROTOCOL_VERSION}")
    spec = _BY_TYPE_ID.get(type_id)
    if spec is None:
        raise DecodeError(f"unknown message type {type_id}")
    if expected is not None and spec.cls is not expected:
        raise DecodeError(f"got {spec.cls.__name__}, expected {expected.__name__}")
    pos = _HEADER.size
    values: dict[str, Any] = {}
    owner = spec.cls.__name__
    try:
        for f in spec.fields:
            if f.kind == "str":
                n = data[pos]
                raw = data[pos + 1 : pos + 1 + n]
                if len(raw) != n:
                    raise DecodeError(f"{owner}.{f.name}: truncated")
                values[f.name] = raw.decode()
                pos += 1 + n
            elif f.kind == "list":
                st, item_specs = _ITEM_STRUCTS[f.item]
                n = data[pos]
                pos += 1
                items = []
                for i in range(n):
                    raw_items = st.unpack_from(data, pos)
                    pos += st.size
                    item_owner = f"{owner}.{f.name}[{i}]"
                    kw = {
                        s.name: _decode_scalar(s, r, item_owner)
                        for s, r in zip(item_specs, raw_items, strict=True)
                    }
                    items.append(f.item(**kw))
                values[f.name] = tuple(items)
            else:
                (raw,) = f.packer.unpack_from(data, pos)
                pos += f.packer.size
                values[f.name] = _decode_scalar(f, raw, owner)
    except (struct.error, IndexError):
        raise DecodeError(f"{spec.cls.__name__}: truncated at byte {pos}") from None
    except UnicodeDecodeError as exc:
        raise DecodeError(f"{spec.cls.__name__}: bad UTF-8 ({exc.reason})") from None
    if pos != len(data):
        raise DecodeError(f"{spec.cls.__name__}: {len(data) - pos} trailing bytes")
    return spec.cls(**values)


# --------------------------------------------------------------------------- JSON form


def _scalar_to_json(f: _FieldSpec, value: Any) -> Any:
    return value.name.lower() if f.kind == "enum" else value


def to_json_dict(msg: Any) -> dict[str, Any]:
    """The JSON form: field name -> value; enums as lower-case names, lists as objects."""
    spec = _spec_of(type(msg))
    out: dict[str, Any] = {}
    for f in spec.fields:
        value = getattr(msg, f.name)
        if f.kind == "list":
            _, item_specs = _ITEM_STRUCTS[f.item]
            out[f.name] = [
                {s.name: _scalar_to_json(s, getattr(it, s.name)) for s in item_specs}
                for it in value
            ]
        else:
            out[f.name] = _scalar_to_json(f, value)
    return out


def _scalar_from_json(f: _FieldSpec, value: Any, where: str) -> Any:
    if f.kind == "enum" and isinstance(value, str):
        try:
            return f.enum_type[value.upper()]
        except KeyError:
            names = ", ".join(m.name.lower() for m in f.enum_type)
            raise MessageError(f"{where}: {value!r} is not one of {names}") from None
    if f.kind == "enum":
        raise MessageError(f"{where}: expected a name, got {value!r}")
    return _check_scalar(f, value, where)


def _fields_from_json(
    specs: tuple[_FieldSpec, ...], data: Any, where: str, make: Callable[..., Any]
) -> Any:
    if not isinstance(data, Mapping):
        raise MessageError(f"{where}: expected a JSON object, got {type(data).__name__}")
    known = {s.name: s for s in specs}
    unknown = sorted(set(data) - set(known))
    if unknown:
        raise MessageError(
            f"{where}: unknown field(s) {', '.join(unknown)}; known: {', '.join(known)}"
        )
    kwargs = {}
    for name, value in data.items():
        s = known[name]
        if s.kind == "list":
            if not isinstance(value, list):
                raise MessageError(f"{where}.{name}: expected a list")
            _, item_specs = _ITEM_STRUCTS[s.item]
            kwargs[name] = tuple(
                _fields_from_json(item_specs, v, f"{where}.{name}[{i}]", s.item)
                for i, v in enumerate(value)
            )
        elif s.kind == "str":
            if not isinstance(value, str):
                raise MessageError(f"{where}.{name}: expected a string")
            kwargs[name] = value
        else:
            kwargs[name] = _scalar_from_json(s, value, f"{where}.{name}")
    missing = [
        f.name
        for f in dataclasses.fields(make)
        if f.name not in kwargs
        and f.default is dataclasses.MISSING
        and f.default_factory is dataclasses.MISSING
    ]
    if missing:
        raise MessageError(f"{where}: missing field(s) " + ", ".join(_with_choices(known, missing)))
    return make(**kwargs)


def _with_choices(known: Mapping[str, _FieldSpec], names: list[str]) -> list[str]:
    """Field names, each enum one followed by the values it takes."""
    out = []
    for name in names:
        enum_type = known[name].enum_type
        if enum_type is None:
            out.append(name)
        else:
            out.append(f"{name} (one of {', '.join(m.name.lower() for m in enum_type)})")
    return out


def from_json_dict(cls: type[T], data: Any) -> T:
    """Build a message from its JSON form. Fields left out take their declared defaults.

    Raises :class:`MessageError` for unknown fields, wrong types, non-finite numbers or
    out-of-range integers, naming the field.
    """
    spec = _spec_of(cls)
    msg = _fields_from_json(spec.fields, data, cls.__name__, cls)
    validate(msg)
    return msg


def _field_schema(f: _FieldSpec) -> dict[str, Any]:
    desc = f.doc + (f" [{f.unit}]" if f.unit else "")
    if f.kind == "list":
        _, item_specs = _ITEM_STRUCTS[f.item]
        return {
            "type": "array",
            "description": desc,
            "maxItems": _MAX_LIST,
            "items": _object_schema(f.item.__name__, f.item.__doc__ or "", item_specs),
        }
    if f.kind == "enum":
        names = [m.name.lower() for m in f.enum_type]
        return {"type": "string", "enum": names, "description": desc}
    if f.kind == "str":
        return {"type": "string", "maxLength": _MAX_STR, "description": desc}
    if f.kind == "bool":
        return {"type": "boolean", "description": desc}
    if f.kind in _INT_RANGES:
        lo, hi = _INT_RANGES[f.kind]
        return {"type": "integer", "minimum": lo, "maximum": hi, "description": desc}
    return {"type": "number", "description": desc}  # f32/f64: finite (JSON has no NaN)


def _object_schema(title: str, doc: str, specs: tuple[_FieldSpec, ...]) -> dict[str, Any]:
    return {
        "title": title,
        "description": " ".join(doc.split()),
        "type": "object",
        "properties": {f.name: _field_schema(f) for f in specs},
        "required": [f.name for f in specs],
        "additionalProperties": False,
    }


def json_schema(cls: type) -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of a message's JSON form (:func:`to_json_dict`), from
    its declaration: every field with its unit in the description, enums by name, integer
    ranges, list and string limits. Used for the flight log's MCAP channels."""
    spec = _spec_of(cls)
    schema = _object_schema(cls.__name__, spec.doc, spec.fields)
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", **schema}


def describe(cls: type) -> list[dict[str, str]]:
    """Rows of the protocol table for one message: name, wire type, unit, meaning."""
    spec = _spec_of(cls)
    rows = []
    for f in spec.fields:
        kind = f.kind
        if f.enum_type is not None:
            kind = f"enum u8 ({', '.join(f'{m.value}={m.name.lower()}' for m in f.enum_type)})"
        if f.item is not None:
            kind = f"list of {f.item.__name__} (u8 count)"
        rows.append({"name": f.name, "wire": kind, "unit": f.unit, "doc": f.doc})
    return rows
