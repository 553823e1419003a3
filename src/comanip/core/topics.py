"""Every topic of comanip, in one place: its name and the message type it carries."""

from __future__ import annotations

from comanip.core import messages as m
from comanip.core.bus import Topic

# Perception -> controller node.
COMMANDS = Topic("perception/commands", m.CommandRequest)
WRIST_POSE = Topic("perception/wrist_pose", m.WristPose)
PERSON_TRACKS = Topic("perception/person_tracks", m.PersonTrack)
# Controller node -> speech (TTS) and people.
REPLIES = Topic("coordinator/replies", m.Reply)
SAFETY = Topic("control/safety", m.SafetyEvent)
# The 1 kHz split between the controller node and the control process (one message a tick).
ROBOT_STATE = Topic("control/robot_state", m.RobotStateSample)
SETPOINT = Topic("coordinator/setpoint", m.ControllerSetpoint)
# Simulated time and the session.
CLOCK = Topic("clock/tick", m.ClockTick)
CLOCK_ACK = Topic("clock/ack", m.ClockAck)
SHUTDOWN = Topic("session/shutdown", m.Shutdown)

ALL: tuple[Topic[object], ...] = (
    COMMANDS, WRIST_POSE, PERSON_TRACKS, REPLIES, SAFETY, ROBOT_STATE, SETPOINT, CLOCK,
    CLOCK_ACK, SHUTDOWN,
)  # type: ignore[assignment]  # fmt: skip


def by_name(name: str) -> Topic[object]:
    """The topic of that name, or a KeyError listing the names that exist."""
    for topic in ALL:
        if topic.name == name:
            return topic
    raise KeyError(f"no topic {name!r}; topics: {', '.join(t.name for t in ALL)}")
