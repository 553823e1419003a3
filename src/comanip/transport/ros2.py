"""ROS 2 over Zenoh (rmw_zenoh, ROS 2 Jazzy): the controller node's targets as ROS 2 messages.

A ROS 2 Cartesian impedance controller (Mayr and Salt-Ducaju's, the one comanip's law
ports) takes its reference pose as geometry_msgs/PoseStamped and its stiffness and
feed-forward wrench as geometry_msgs/WrenchStamped (stiffness in the force and torque
fields: N/m, Nm/rad). `Ros2Publisher` publishes those three from the coordinator's
setpoints the way rmw_zenoh does, so a ROS 2 node with RMW_IMPLEMENTATION=rmw_zenoh_cpp
on the same Zenoh network receives them:

- key `<domain>/<topic without the outer />/<DDS type name>/<RIHS01 type hash>`,
- payload: CDR, little endian (XCDR1 encapsulation 00 01 00 00), fields aligned to their
  size counted from after the 4-byte encapsulation header,
- attachment: int64 sequence number, int64 source timestamp [ns], then the 16-byte
  publisher GID as a Zenoh-serialized sequence (length byte 16, 16 bytes),
- liveliness tokens for the node (NN) and each publisher (MP), so `ros2 topic list` sees them.

Type hashes are computed here from the type descriptions as REP-2011 specifies (sha256
of their JSON), and checked in the tests against the hashes ROS 2 publishes.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import os
import struct
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from comanip.core.messages import ControllerSetpoint

ENCAPSULATION_CDR_LE = b"\x00\x01\x00\x00"
DEFAULT_NAMESPACE = "cartesian_impedance_controller"
FRAME_ID = "fr3_link0"

# Message definitions: type -> fields (name, type). Types are ROS 2 primitives or messages.
TYPES: dict[str, tuple[tuple[str, str], ...]] = {
    "builtin_interfaces/msg/Time": (("sec", "int32"), ("nanosec", "uint32")),
    "std_msgs/msg/Header": (("stamp", "builtin_interfaces/msg/Time"), ("frame_id", "string")),
    "std_msgs/msg/String": (("data", "string"),),
    "geometry_msgs/msg/Point": (("x", "float64"), ("y", "float64"), ("z", "float64")),
    "geometry_msgs/msg/Vector3": (("x", "float64"), ("y", "float64"), ("z", "float64")),
    "geometry_msgs/msg/Quaternion": tuple((n, "float64") for n in "xyzw"),
    "geometry_msgs/msg/Pose": (("position", "geometry_msgs/msg/Point"),
                               ("orientation", "geometry_msgs/msg/Quaternion")),
    "geometry_msgs/msg/PoseStamped": (("header", "std_msgs/msg/Header"),
                                      ("pose", "geometry_msgs/msg/Pose")),
    "geometry_msgs/msg/Wrench": (("force", "geometry_msgs/msg/Vector3"),
                                 ("torque", "geometry_msgs/msg/Vector3")),
    "geometry_msgs/msg/WrenchStamped": (("header", "std_msgs/msg/Header"),
                                        ("wrench", "geometry_msgs/msg/Wrench")),
}
# rosidl's FieldType ids (type_description_interfaces/msg/FieldType).
_FIELD_TYPE_IDS = {"nested": 1, "int32": 6, "uint32": 7, "float64": 11, "string": 17}


def _references(type_name: str, seen: set[str] | None = None) -> set[str]:
    seen = set() if seen is None else seen
    for _, field_type in TYPES[type_name]:
        if field_type in TYPES and field_type not in seen:
            seen.add(field_type)
            _references(field_type, seen)
    return seen


def _description(type_name: str) -> dict[str, Any]:
    fields = []
    for name, field_type in TYPES[type_name]:
        nested = field_type if field_type in TYPES else ""
        fields.append({"name": name, "type": {
            "type_id": _FIELD_TYPE_IDS["nested" if nested else field_type],
            "capacity": 0, "string_capacity": 0, "nested_type_name": nested}})
    return {"type_name": type_name, "fields": fields}


def type_hash(type_name: str) -> str:
    """The RIHS01 hash of a message type (REP-2011), e.g. 'RIHS01_10f3...' for PoseStamped."""
    data = {"type_description": _description(type_name),
            "referenced_type_descriptions": [_description(t)
                                             for t in sorted(_references(type_name))]}
    text = json.dumps(data, ensure_ascii=True, separators=(", ", ": "))
    return "RIHS01_" + hashlib.sha256(text.encode()).hexdigest()


def dds_type_name(type_name: str) -> str:
    """'geometry_msgs/msg/PoseStamped' -> 'geometry_msgs::msg::dds_::PoseStamped_'."""
    package, kind, name = type_name.split("/")
    return f"{package}::{kind}::dds_::{name}_"


def topic_key(domain: int, topic: str, type_name: str) -> str:
    """rmw_zenoh's data key of a topic."""
    return f"{domain}/{topic.strip('/')}/{dds_type_name(type_name)}/{type_hash(type_name)}"


def msg_definition(type_name: str) -> str:
    """The ROS 2 concatenated .msg text of a type and its dependencies (MCAP 'ros2msg')."""

    def short(t: str) -> str:
        package, _, name = t.split("/")
        return f"{package}/{name}"

    def body(t: str) -> str:
        return "\n".join(f"{short(ft) if ft in TYPES else ft} {n}" for n, ft in TYPES[t])

    parts = [body(type_name)]
    for dep in sorted(_references(type_name)):
        parts.append("=" * 80 + f"\nMSG: {short(dep)}\n" + body(dep))
    return "\n".join(parts) + "\n"


class CdrWriter:
    """Little-endian CDR (XCDR1): primitives aligned to their size after the header."""

    def __init__(self) -> None:
        self._parts = [ENCAPSULATION_CDR_LE]
        self._size = 0  # bytes after the encapsulation header

    def _align(self, n: int) -> None:
        pad = -self._size % n
        if pad:
            self._parts.append(b"\x00" * pad)
            self._size += pad

    def _put(self, fmt: str, value: Any, n: int) -> None:
        self._align(n)
        self._parts.append(struct.pack("<" + fmt, value))
        self._size += n

    def int32(self, value: int) -> None:
        """Write an int32."""
        self._put("i", value, 4)

    def uint32(self, value: int) -> None:
        """Write a uint32."""
        self._put("I", value, 4)

    def float64(self, value: float) -> None:
        """Write a float64."""
        self._put("d", value, 8)

    def string(self, value: str) -> None:
        """Write a string: uint32 length with the NUL, the bytes, the NUL."""
        data = value.encode() + b"\x00"
        self.uint32(len(data))
        self._parts.append(data)
        self._size += len(data)

    def getvalue(self) -> bytes:
        """The serialized message."""
        return b"".join(self._parts)


def _header(w: CdrWriter, stamp_s: float, frame_id: str) -> None:
    sec = int(np.floor(stamp_s))
    w.int32(sec)
    w.uint32(min(int(round((stamp_s - sec) * 1e9)), 999_999_999))
    w.string(frame_id)


def _stamped_float64s(stamp_s: float, frame_id: str, *parts: ArrayLike) -> bytes:
    """A std_msgs/Header followed by float64 fields, in CDR (PoseStamped, WrenchStamped)."""
    w = CdrWriter()
    _header(w, stamp_s, frame_id)
    for v in np.concatenate([np.ravel(part) for part in parts]).tolist():
        w.float64(v)
    return w.getvalue()


def pose_stamped(stamp_s: float, position: ArrayLike, orientation_xyzw: ArrayLike,
                 frame_id: str = FRAME_ID) -> bytes:
    """geometry_msgs/PoseStamped in CDR."""
    return _stamped_float64s(stamp_s, frame_id, position, orientation_xyzw)


def wrench_stamped(stamp_s: float, force: ArrayLike, torque: ArrayLike,
                   frame_id: str = FRAME_ID) -> bytes:
    """geometry_msgs/WrenchStamped in CDR."""
    return _stamped_float64s(stamp_s, frame_id, force, torque)


def attachment(sequence_number: int, source_timestamp_ns: int, gid: bytes) -> bytes:
    """rmw_zenoh's sample attachment."""
    if len(gid) != 16:
        raise ValueError(f"a publisher GID has 16 bytes, got {len(gid)}")
    return struct.pack("<qq", sequence_number, source_timestamp_ns) + b"\x10" + gid


# rmw_zenoh's QoS in key form: reliable, volatile, keep last 10, no deadline/lifespan/liveliness.
QOS_KEY = "::,10:,:,:,,"


def _mangle(name: str) -> str:
    return name.replace("/", "%") or "%"


@dataclass(frozen=True)
class RosTopic:
    """One ROS 2 topic comanip publishes."""

    name: str  # fully qualified, e.g. /cartesian_impedance_controller/reference_pose
    type_name: str


def impedance_topics(namespace: str = DEFAULT_NAMESPACE) -> dict[str, RosTopic]:
    """The controller's reference pose, stiffness and wrench topics."""
    ns = "/" + namespace.strip("/")
    return {
        "reference_pose": RosTopic(f"{ns}/reference_pose", "geometry_msgs/msg/PoseStamped"),
        "stiffness": RosTopic(f"{ns}/set_cartesian_stiffness", "geometry_msgs/msg/WrenchStamped"),
        "wrench": RosTopic(f"{ns}/set_cartesian_wrench", "geometry_msgs/msg/WrenchStamped"),
    }


def impedance_messages(sp: ControllerSetpoint, frame_id: str = FRAME_ID) -> dict[str, bytes]:
    """A setpoint's reference pose, stiffness and wrench, in CDR (keys as impedance_topics)."""
    return {
        "reference_pose": pose_stamped(sp.t, sp.reference_position,
                                       sp.reference_orientation_xyzw, frame_id),
        "stiffness": wrench_stamped(sp.t, sp.stiffness[:3], sp.stiffness[3:], frame_id),
        "wrench": wrench_stamped(sp.t, sp.wrench[:3], sp.wrench[3:], frame_id),
    }


class Ros2Publisher:
    """Publishes setpoints as rmw_zenoh does, on a Zenoh session (the node's own)."""

    def __init__(self, session: Any, domain: int = 0, namespace: str = DEFAULT_NAMESPACE,
                 node_name: str = "comanip_coordinator", rate_hz: float = 100.0,
                 dt: float = 0.001) -> None:
        self.session, self.domain = session, domain
        self.topics = impedance_topics(namespace)
        self.every = max(1, round(1.0 / (rate_hz * dt)))
        zid = str(session.info.zid())
        enclave, ns = "%", "%"
        self._tokens = [session.liveliness().declare_token(
            f"@ros2_lv/{domain}/{zid}/0/0/NN/{enclave}/{ns}/{node_name}")]
        self._publishers: dict[str, tuple[Any, bytes]] = {}
        for entity, (key, topic) in enumerate(self.topics.items(), start=1):
            data_key = topic_key(domain, topic.name, topic.type_name)
            gid = hashlib.md5(f"{zid}/{entity}".encode()).digest()  # 16 bytes, stable per entity
            self._publishers[key] = (session.declare_publisher(data_key), gid)
            self._tokens.append(session.liveliness().declare_token(
                f"@ros2_lv/{domain}/{zid}/0/{entity}/MP/{enclave}/{ns}/{node_name}/"
                f"{_mangle(topic.name)}/{dds_type_name(topic.type_name)}/"
                f"{type_hash(topic.type_name)}/{QOS_KEY}"))
        self._sequence = itertools.count(1)
        self._ticks = 0
        self.published = 0

    def on_setpoint(self, sp: ControllerSetpoint) -> None:
        """Publish every `every`-th setpoint (compliance mode: the impedance law's targets)."""
        self._ticks += 1
        if sp.controller != "compliance" or self._ticks % self.every:
            return
        sequence = next(self._sequence)
        stamp_ns = int(round(sp.t * 1e9))
        for key, payload in impedance_messages(sp).items():
            publisher, gid = self._publishers[key]
            publisher.put(payload, attachment=attachment(sequence, stamp_ns, gid))
        self.published += 1


def ros_domain() -> int:
    """ROS_DOMAIN_ID from the environment (0 when unset), as ROS 2 reads it."""
    return int(os.environ.get("ROS_DOMAIN_ID", "0"))
