"""Explicit, versioned serialization of the typed messages (core/messages.py).

Every message type has a schema here: its name, a version and its fields in order, each
with a kind (f64, i64, bool, str, an enum, or a float64 array of fixed shape). The wire
form (format 1, little endian) is

    b"CM" | u8 format | u8 len(name) | name | u16 schema version | fields in order

with numbers as IEEE-754 / two's complement, str as u32 length + UTF-8, arrays as raw
float64 in row-major order and enums as their string value. A receiver refuses a message
of another format, name or version, so a changed message needs a new schema version. The
same schemas give the JSON form and the JSON Schema that MCAP files carry (Foxglove reads
both).
"""

from __future__ import annotations

import enum
import math
import struct
from dataclasses import dataclass, fields
from typing import Any, TypeVar

import numpy as np

from comanip.core import messages as m
from comanip.errors import ComanipError

FORMAT = 1
MAGIC = b"CM"
M = TypeVar("M")

_U8, _U16, _U32 = struct.Struct("<B"), struct.Struct("<H"), struct.Struct("<I")
_F64, _I64, _BOOL = struct.Struct("<d"), struct.Struct("<q"), struct.Struct("<?")


class CodecError(ComanipError, ValueError):
    """Bytes that are not a message of the expected type, format or schema version."""


@dataclass(frozen=True)
class Array:
    """A float64 array field of a fixed shape."""

    shape: tuple[int, ...]

    @property
    def size(self) -> int:
        """Number of elements."""
        return math.prod(self.shape)


Kind = str | Array | type[enum.Enum]  # "f64" | "i64" | "bool" | "str" | Array | an enum
F64, I64, BOOL, STR = "f64", "i64", "bool", "str"


@dataclass(frozen=True)
class Schema:
    """A message type's wire name, version and fields (name, kind) in order."""

    cls: type
    version: int
    fields: tuple[tuple[str, Kind], ...]

    @property
    def name(self) -> str:
        """The name on the wire and in recordings, e.g. 'comanip.Reply'."""
        return f"comanip.{self.cls.__name__}"


def _vec(n: int) -> Array:
    return Array((n,))


SCHEMAS: dict[type, Schema] = {
    s.cls: s
    for s in (
        Schema(m.Reply, 1, (("t", F64), ("text", STR), ("kind", m.ReplyKind), ("urgent", BOOL))),
        Schema(m.WristPose, 1, (("stamp", F64), ("position", _vec(3)), ("confidence", F64),
                                ("latency_s", F64), ("track_state", STR))),
        Schema(m.PersonTrack, 1, (("stamp", F64), ("track_id", I64), ("position", _vec(3)),
                                  ("is_operator", BOOL))),
        Schema(m.SafetyEvent, 1, (("t", F64), ("cause", STR), ("active", BOOL), ("text", STR),
                                  ("urgent", BOOL))),
        Schema(m.CommandRequest, 1, (("stamp", F64), ("text", STR), ("command", STR),
                                     ("source", STR))),
        Schema(m.RobotStateSample, 1, (
            ("seq", I64), ("t", F64), ("dt", F64), ("q", _vec(7)), ("dq", _vec(7)),
            ("tcp_position", _vec(3)), ("tcp_orientation_xyzw", _vec(4)),
            ("jacobian", Array((6, 7))), ("gripper_width", F64), ("gripper_status", STR),
            ("gripper_message", STR), ("wrench", _vec(6)))),
        Schema(m.ControllerSetpoint, 1, (
            ("seq", I64), ("t", F64), ("controller", STR), ("reference_position", _vec(3)),
            ("reference_orientation_xyzw", _vec(4)), ("stiffness", _vec(6)),
            ("nullspace_stiffness", F64), ("nullspace_q", _vec(7)), ("wrench", _vec(6)),
            ("feedforward", _vec(7)), ("filters", _vec(4)), ("joint_q", _vec(7)),
            ("joint_dq", _vec(7)), ("joint_ddq", _vec(7)), ("gripper", STR))),
        Schema(m.ClockTick, 1, (("t", F64), ("period", F64))),
        Schema(m.ClockAck, 2, (("t", F64), ("node", STR), ("done", BOOL), ("sent", I64))),
        Schema(m.Shutdown, 1, (("t", F64), ("reason", STR))),
    )
}  # fmt: skip


def schema_of(cls: type) -> Schema:
    """The schema of a message type, or a CodecError naming the types that have one."""
    try:
        return SCHEMAS[cls]
    except KeyError:
        known = ", ".join(sorted(c.__name__ for c in SCHEMAS))
        raise CodecError(f"{cls.__name__} has no wire schema; known: {known}") from None


def _header(schema: Schema) -> bytes:
    name = schema.name.encode()
    return MAGIC + _U8.pack(FORMAT) + _U8.pack(len(name)) + name + _U16.pack(schema.version)


_SCALARS = {I64: _I64, BOOL: _BOOL}


@dataclass(frozen=True)
class _Floats:
    """Consecutive f64 and array fields: one buffer on decode, sliced into the fields."""

    fields: tuple[tuple[str, Kind, int], ...]  # name, kind, index of the first float
    count: int


_Step = _Floats | tuple[str, Kind, struct.Struct | None]


def _plan(schema: Schema) -> tuple[_Step, ...]:
    """The fields in order: float runs, scalars with their struct, strings and enums."""
    plan: list[_Step] = []
    run: list[tuple[str, Kind, int]] = []
    count = 0
    for name, kind in schema.fields:
        if kind is F64 or isinstance(kind, Array):
            run.append((name, kind, count))
            count += kind.size if isinstance(kind, Array) else 1
            continue
        if run:
            plan.append(_Floats(tuple(run), count))
            run, count = [], 0
        plan.append((name, kind, _SCALARS.get(kind) if isinstance(kind, str) else None))
    if run:
        plan.append(_Floats(tuple(run), count))
    return tuple(plan)


_HEADERS = {cls: _header(s) for cls, s in SCHEMAS.items()}
_PLANS = {cls: _plan(s) for cls, s in SCHEMAS.items()}


def _encode_floats(step: _Floats, message: object, out: list[bytes]) -> None:
    for name, kind, _ in step.fields:
        value = getattr(message, name)
        if kind is F64:
            out.append(_F64.pack(value))
            continue
        arr = np.asarray(value, dtype="<f8")
        if arr.shape != kind.shape:  # type: ignore[union-attr]
            raise CodecError(f"{name}: expected an array of shape {kind.shape}, "  # type: ignore[union-attr]
                             f"got {arr.shape}")
        out.append(arr.tobytes())


def encode(message: object) -> bytes:
    """The wire bytes of a message."""
    cls = type(message)
    schema = schema_of(cls)
    out = [_HEADERS[cls]]
    for step in _PLANS[cls]:
        try:
            if isinstance(step, _Floats):
                _encode_floats(step, message, out)
                continue
            name, kind, packer = step
            value = getattr(message, name)
            if packer is not None:
                out.append(packer.pack(value))
            else:
                data = (value if kind is STR else value.value).encode()
                out.append(_U32.pack(len(data)))
                out.append(data)
        except (struct.error, AttributeError, TypeError, ValueError) as exc:
            raise CodecError(f"{schema.name}: {exc}") from None
    return b"".join(out)


def decode(cls: type[M], payload: bytes | bytearray | memoryview) -> M:
    """The message of type cls in payload; CodecError when it is anything else."""
    schema = schema_of(cls)
    header = _HEADERS[cls]
    if payload[: len(header)] != header:
        raise CodecError(f"not a {schema.name} v{schema.version} (format {FORMAT}): "
                         f"got {describe(payload)}")
    at, size = len(header), len(payload)
    values: dict[str, Any] = {}
    try:
        for step in _PLANS[cls]:
            if isinstance(step, _Floats):
                # One owned copy of the run; the arrays are views of it.
                floats = np.frombuffer(payload, "<f8", step.count, at).astype(np.float64)
                at += 8 * step.count
                for name, kind, i in step.fields:
                    if isinstance(kind, Array):
                        values[name] = floats[i : i + kind.size].reshape(kind.shape)
                    else:
                        values[name] = float(floats[i])
                continue
            name, kind, packer = step
            if packer is not None:
                values[name] = packer.unpack_from(payload, at)[0]
                at += packer.size
                continue
            (n,) = _U32.unpack_from(payload, at)
            end = at + 4 + n
            if end > size:
                raise CodecError(f"truncated field {name!r}")
            text = bytes(payload[at + 4 : end]).decode()
            values[name] = text if kind is STR else kind(text)  # type: ignore[operator]
            at = end
    except (struct.error, ValueError) as exc:
        raise CodecError(f"{schema.name}: {exc}") from None
    if at != size:
        raise CodecError(f"{schema.name}: {size - at} bytes after the last field")
    return cls(**values)


def describe(payload: bytes | bytearray | memoryview) -> str:
    """'comanip.Reply v1 (format 1)' for a payload's header, or what is wrong with it."""
    data = bytes(payload[:260])
    if len(data) < 4 or data[:2] != MAGIC:
        return "no comanip header"
    n = data[3]
    if len(data) < 6 + n:
        return "a truncated header"
    (version,) = _U16.unpack_from(data, 4 + n)
    return f"{data[4 : 4 + n].decode(errors='replace')} v{version} (format {data[2]})"


# --- JSON and JSON Schema (MCAP, Foxglove) ---------------------------------------------
def to_json(message: object) -> dict[str, Any]:
    """A JSON-ready dict of a message (arrays as nested lists, enums as their values)."""
    schema = schema_of(type(message))
    out: dict[str, Any] = {}
    for name, kind in schema.fields:
        value = getattr(message, name)
        if isinstance(kind, Array):
            value = np.asarray(value, dtype=np.float64).tolist()
        elif isinstance(kind, type):
            value = value.value
        out[name] = value
    return out


def from_json(cls: type[M], data: dict[str, Any]) -> M:
    """Inverse of to_json."""
    schema = schema_of(cls)
    values: dict[str, Any] = {}
    for name, kind in schema.fields:
        value = data[name]
        if isinstance(kind, Array):
            value = np.asarray(value, dtype=np.float64).reshape(kind.shape)
        elif isinstance(kind, type):
            value = kind(value)
        values[name] = value
    return cls(**values)


def _json_type(kind: Kind) -> dict[str, Any]:
    if kind is F64:
        return {"type": "number"}
    if kind is I64:
        return {"type": "integer"}
    if kind is BOOL:
        return {"type": "boolean"}
    if kind is STR:
        return {"type": "string"}
    if isinstance(kind, Array):
        inner: dict[str, Any] = {"type": "number"}
        for n in reversed(kind.shape):
            inner = {"type": "array", "items": inner, "minItems": n, "maxItems": n}
        return inner
    return {"type": "string", "enum": [e.value for e in kind]}  # type: ignore[union-attr]


def json_schema(cls: type) -> dict[str, Any]:
    """The JSON Schema of a message type's JSON form."""
    schema = schema_of(cls)
    return {
        "title": schema.name,
        "description": f"{(cls.__doc__ or '').strip()} (schema version {schema.version})",
        "type": "object",
        "properties": {name: _json_type(kind) for name, kind in schema.fields},
        "required": [name for name, _ in schema.fields],
    }


def check_schemas() -> list[str]:
    """Differences between the schemas and core/messages.py's dataclasses (empty: they agree)."""
    problems = []
    for cls in _dataclasses_of(m):
        if cls not in SCHEMAS:
            problems.append(f"{cls.__name__} has no schema")
            continue
        want = [f.name for f in fields(cls)]
        have = [name for name, _ in SCHEMAS[cls].fields]
        if want != have:
            problems.append(f"{cls.__name__}: fields {want}, schema {have}")
    return problems


def _dataclasses_of(module: Any) -> list[type]:
    return [
        obj for obj in vars(module).values()
        if isinstance(obj, type) and obj.__module__ == module.__name__
        and hasattr(obj, "__dataclass_fields__")
    ]
