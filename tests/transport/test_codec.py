"""The wire format: byte layout, versions, round trips of every message, JSON and schemas."""

from __future__ import annotations

import dataclasses
import struct

import numpy as np
import pytest

from comanip.core import messages as m
from comanip.transport import codec


def random_message(cls: type, rng: np.random.Generator) -> object:
    """A message of cls with random field values of the schema's kinds."""
    values = {}
    for name, kind in codec.SCHEMAS[cls].fields:
        if kind is codec.F64:
            values[name] = float(rng.normal())
        elif kind is codec.I64:
            values[name] = int(rng.integers(-2**62, 2**62))
        elif kind is codec.BOOL:
            values[name] = bool(rng.integers(2))
        elif kind is codec.STR:
            values[name] = "".join(rng.choice(list("ab é✓\n"), size=int(rng.integers(0, 9))))
        elif isinstance(kind, codec.Array):
            values[name] = rng.normal(size=kind.shape)
        else:
            values[name] = list(kind)[int(rng.integers(len(kind)))]
    return cls(**values)


def assert_same(a: object, b: object) -> None:
    for f in dataclasses.fields(a):  # type: ignore[arg-type]
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray):
            assert np.array_equal(x, y) and y.dtype == np.float64, f.name
        else:
            assert x == y and type(x) is type(y), f.name


def test_every_message_round_trips_exactly() -> None:
    rng = np.random.default_rng(8)
    for cls in codec.SCHEMAS:
        for _ in range(50):
            message = random_message(cls, rng)
            assert_same(codec.decode(cls, codec.encode(message)), message)
            assert_same(codec.from_json(cls, codec.to_json(message)), message)


def test_reply_bytes_are_the_documented_layout() -> None:
    got = codec.encode(m.Reply(1.5, "ok", m.ReplyKind.DONE, True))
    name = b"comanip.Reply"
    want = (b"CM" + bytes([1, len(name)]) + name + struct.pack("<H", 1) + struct.pack("<d", 1.5)
            + struct.pack("<I", 2) + b"ok" + struct.pack("<I", 4) + b"done" + b"\x01")
    assert got == want


def test_decoded_arrays_are_owned_and_writable() -> None:
    sample = m.RobotStateSample(3, 0.003, 0.001, q=np.arange(7.0))
    back = codec.decode(m.RobotStateSample, codec.encode(sample))
    back.q[0] = 9.0
    assert back.jacobian.shape == (6, 7) and sample.q[0] == 0.0


def test_other_type_version_or_garbage_is_refused_by_name() -> None:
    payload = codec.encode(m.ClockTick(0.5, 0.01))
    wrong = r"not a comanip.ClockAck v2 .* got comanip.ClockTick v1"
    with pytest.raises(codec.CodecError, match=wrong):
        codec.decode(m.ClockAck, payload)
    newer = payload.replace(struct.pack("<H", 1), struct.pack("<H", 2), 1)
    with pytest.raises(codec.CodecError, match="got comanip.ClockTick v2"):
        codec.decode(m.ClockTick, newer)
    with pytest.raises(codec.CodecError, match="no comanip header"):
        codec.decode(m.ClockTick, b"hello")
    with pytest.raises(codec.CodecError, match="bytes after the last field"):
        codec.decode(m.ClockTick, payload + b"\x00")
    with pytest.raises(codec.CodecError):
        codec.decode(m.ClockTick, payload[:-3])
    with pytest.raises(codec.CodecError, match=r"shape \(3,\)"):
        codec.encode(m.WristPose(0.0, np.zeros(4)))


def test_schemas_agree_with_the_message_dataclasses() -> None:
    assert codec.check_schemas() == []
    schema = codec.json_schema(m.RobotStateSample)
    assert schema["properties"]["jacobian"]["minItems"] == 6
    assert schema["properties"]["jacobian"]["items"]["maxItems"] == 7
    kinds = codec.json_schema(m.Reply)["properties"]["kind"]["enum"]
    assert kinds == [k.value for k in m.ReplyKind]
    with pytest.raises(codec.CodecError, match="has no wire schema; known: ClockAck"):
        codec.schema_of(int)
