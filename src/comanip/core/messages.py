"""Typed messages that cross node boundaries (one module, as the topics' schema)."""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


class ReplyKind(enum.StrEnum):
    """What a spoken reply is about."""

    ACCEPTED = "accepted"  # a command was accepted and starts now
    DONE = "done"  # a command finished
    REFUSED = "refused"  # a command was refused, nothing moved
    FAILED = "failed"  # a command started but did not reach its goal
    INFO = "info"  # status, warnings (lost hand, holding ...)


@dataclass(frozen=True)
class Reply:
    """Spoken feedback from the controller node (text for the TTS node)."""

    t: float
    text: str
    kind: ReplyKind
    urgent: bool = False  # cuts into what the TTS is saying (stop, faults)

    def to_json(self) -> dict[str, object]:
        """JSON-ready dict."""
        return {
            "t": round(self.t, 4),
            "text": self.text,
            "kind": self.kind.value,
            "urgent": self.urgent,
        }


@dataclass(frozen=True)
class WristPose:
    """The operator's wrist in the robot base frame, as the camera pipeline reports it."""

    stamp: float  # time the frame was captured [s] (node clock)
    position: Array = field(default_factory=lambda: np.zeros(3))
    confidence: float = 1.0
    latency_s: float = 0.0  # capture -> publish
    track_state: str = "tracking"  # tracking | lost | reacquired


@dataclass(frozen=True)
class PersonTrack:
    """A tracked person's nearest body point in the robot base frame, for the SSM monitor."""

    stamp: float  # time the frame was captured [s] (node clock)
    track_id: int
    position: Array = field(default_factory=lambda: np.zeros(3))
    # The collaborating operator who holds the ply: expected at the ply's distance, so
    # the speed and separation monitor lets them come that close.
    is_operator: bool = False


@dataclass(frozen=True)
class SafetyEvent:
    """A change of the safety layer's state, with the reason to say aloud."""

    t: float
    cause: str  # e.g. "ssm", "force", "commands" (stale), "heartbeat:speech"
    active: bool  # True: the cause began; False: it cleared
    text: str
    urgent: bool = True


# --- between processes (comanip.transport): the controller node's inputs and the 1 kHz split --


@dataclass(frozen=True)
class CommandRequest:
    """What a person asked the controller node: words to parse, or an already parsed command."""

    stamp: float  # when it was said or typed [s] (node clock)
    text: str = ""  # words; the node parses them (a parse error is refused aloud)
    command: str = ""  # or a parsed command: the JSON text of Command.to_json()
    source: str = "text"  # text | voice (not listening ignores voice, never STOP)


@dataclass(frozen=True)
class RobotStateSample:
    """One control tick's measured state, as the control process publishes it."""

    seq: int  # tick number since the control process started
    t: float  # robot clock [s]
    dt: float  # control period [s]
    q: Array = field(default_factory=lambda: np.zeros(7))
    dq: Array = field(default_factory=lambda: np.zeros(7))
    tcp_position: Array = field(default_factory=lambda: np.zeros(3))
    tcp_orientation_xyzw: Array = field(default_factory=lambda: np.array([0.0, 0.0, 0.0, 1.0]))
    jacobian: Array = field(default_factory=lambda: np.zeros((6, 7)))
    gripper_width: float = 0.0
    gripper_status: str = "idle"  # a GripperStatus value
    gripper_message: str = ""
    wrench: Array = field(default_factory=lambda: np.zeros(6))  # external, at the TCP, base frame


@dataclass(frozen=True)
class ControllerSetpoint:
    """The 1 kHz laws' inputs for one tick, as the controller node set them (see nodes.split)."""

    seq: int  # the tick of the state they were computed from
    t: float
    controller: str  # compliance | position: a change makes the control side switch bumplessly
    reference_position: Array = field(default_factory=lambda: np.zeros(3))
    reference_orientation_xyzw: Array = field(
        default_factory=lambda: np.array([0.0, 0.0, 0.0, 1.0]))
    stiffness: Array = field(default_factory=lambda: np.zeros(6))  # [N/m, Nm/rad] targets
    nullspace_stiffness: float = 0.0
    nullspace_q: Array = field(default_factory=lambda: np.zeros(7))
    wrench: Array = field(default_factory=lambda: np.zeros(6))  # feed-forward at the TCP
    feedforward: Array = field(default_factory=lambda: np.zeros(7))  # joint torque [Nm]
    # Impedance filter parameters: nullspace, stiffness, pose, wrench (see impedance.py).
    filters: Array = field(default_factory=lambda: np.ones(4))
    joint_q: Array = field(default_factory=lambda: np.zeros(7))
    joint_dq: Array = field(default_factory=lambda: np.zeros(7))
    joint_ddq: Array = field(default_factory=lambda: np.zeros(7))
    gripper: str = ""  # gripper operations started this tick: a JSON list, or empty


@dataclass(frozen=True)
class ClockTick:
    """Simulated time from the node that runs it; synced peers answer with a ClockAck."""

    t: float
    period: float  # the next tick comes at t + period


@dataclass(frozen=True)
class ClockAck:
    """A node has published everything stamped before t + period; done: nothing more follows.

    sent counts the inputs (commands, wrist poses) it has published so far: the clock
    waits until that many have arrived, as an ack may overtake them on another route.
    """

    t: float
    node: str
    done: bool = False
    sent: int = 0


@dataclass(frozen=True)
class Shutdown:
    """The session is over: every node exits."""

    t: float
    reason: str
