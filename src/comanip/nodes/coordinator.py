"""`comanip node coordinator`: the controller node in its own process.

It runs the controller node on a ControlLoop whose backend is the control process
(nodes.split.RemoteRobot): one tick per received robot state, one setpoint back. Commands
and wrist poses from perception are handed to the node at their stamps on the simulated
clock (so a distributed run equals an in-process one), at once on the wall clock. With
`sync`, the simulated clock waits every `SYNC_PERIOD_S` until those nodes have published
what falls before the next sync point (ClockTick / ClockAck).

Safe state: a perception node that goes away (liveliness) stops the running command and
holds, announced; a lost control process ends the coordinator (the control side holds).
"""

from __future__ import annotations

import bisect
import itertools
import json
import signal
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from comanip.control.loop import ControlLoop
from comanip.control.safety import SafetyConfig, SafetyLayer
from comanip.coordinator.config import NodeConfig
from comanip.coordinator.node import ControllerNode
from comanip.coordinator.requests import command_of
from comanip.coordinator.script import session_summary
from comanip.core import topics
from comanip.core.messages import (
    ClockAck,
    ClockTick,
    CommandRequest,
    ControllerSetpoint,
    Reply,
    ReplyKind,
    RobotStateSample,
    SafetyEvent,
    Shutdown,
    WristPose,
)
from comanip.language.commands import StopCommand
from comanip.nodes.split import NodeLost, RemoteRobot
from comanip.transport.zenoh_bus import Peers, ZenohBus

SYNC_PERIOD_S = 0.01  # simulated time between clock handshakes with synced nodes
SETTLE_S = 0.2  # after the last command, as `comanip console --script` does
GRIPPER_SETTLE_S = 0.25  # wall clock: robot time a gripper op may take to reach control
CLOCKS = ("sim", "wall")


def submit_request(node: ControllerNode, request: CommandRequest) -> None:
    """Hand a request to the node."""
    node.submit(command_of(request), source=request.source)


@dataclass(order=True)
class _Due:
    t: float
    n: int
    deliver: Callable[[], None] = field(compare=False)


class InputRelease:
    """Perception's messages reach the node before the first tick at or after their time.

    On the simulated clock a command counts from its stamp and a wrist pose from its stamp
    plus its latency (when the camera pipeline published it); on the wall clock at once.
    """

    def __init__(self, by_time: bool) -> None:
        self.by_time = by_time
        self.node: ControllerNode | None = None
        self._due: list[_Due] = []
        self._count = itertools.count()
        self._now = 0.0  # the time of the latest release

    def add(self, t: float, deliver: Callable[[], None]) -> None:
        """Deliver at the first tick at or after t (stable for equal times)."""
        bisect.insort(self._due, _Due(t if self.by_time else -1.0, next(self._count), deliver))

    def command(self, request: CommandRequest) -> None:
        """Queue a command request."""
        self.add(request.stamp, lambda: submit_request(self._the_node, request))

    def wrist_pose(self, pose: WristPose) -> None:
        """Queue a wrist detection. On the wall clock its stamp is the publisher's clock:
        it is restamped on release as captured its latency before this node's time (the
        hop itself takes a fraction of a millisecond, benchmarks/transport.py)."""
        if self.by_time:
            self.add(pose.stamp + pose.latency_s, lambda: self._the_node.on_wrist_pose(pose))
            return
        self.add(0.0, lambda: self._the_node.on_wrist_pose(
            replace(pose, stamp=self._now - pose.latency_s)))

    @property
    def _the_node(self) -> ControllerNode:
        assert self.node is not None
        return self.node

    @property
    def empty(self) -> bool:
        """Nothing waits for its time."""
        return not self._due

    def release(self, t: float) -> None:
        """Deliver what is due by time t (between ticks, as typed input is)."""
        self._now = t
        while self._due and self._due[0].t <= t + 1e-9:
            self._due.pop(0).deliver()


def warm_up_controller_node(config: NodeConfig | None = None) -> None:
    """Run the controller node's per-tick paths (both controllers, a motion, wrist
    following) once on a throwaway simulated arm, so that their compiled kernels are
    loaded before the wall clock runs: a first use costs tens to hundreds of ms, and the
    control process holds when setpoints stop for 50 ms."""
    from comanip.sim.backend import SimRobot
    from comanip.sim.world import build_robot_world

    loop = ControlLoop(SimRobot(build_robot_world()))
    node = ControllerNode(loop, config)
    offset = np.asarray(node.cfg.wrist_offset_m)
    for text in ("move up 1 cm", "activate compliance controller", "follow my hand"):
        node.submit(text)
        loop.run_until(lambda: not node.busy, 2.0)
    for i in range(60):
        if i % 10 == 0:
            node.on_wrist_pose(WristPose(loop.time, loop.state.tcp_position + offset))
        loop.tick()
    node.submit("stop following")
    loop.run_for(0.01)


def print_line(data: dict[str, Any]) -> None:
    """One JSON line on stdout (what tests and tools read)."""
    print(json.dumps(data), flush=True)


class Coordinator:
    """The controller node over the Zenoh bus (see the module docstring)."""

    def __init__(self, bus: ZenohBus, clock: str = "sim", sync: tuple[str, ...] = (),
                 config: NodeConfig | None = None,
                 emit: Callable[[dict[str, Any]], None] = print_line,
                 wall_timeout_s: float = 0.5, safety: SafetyConfig | None = None) -> None:
        if clock not in CLOCKS:
            raise ValueError(f"`clock` must be one of {CLOCKS}, got {clock!r}")
        self.bus, self.clock, self.emit = bus, clock, emit
        self.sync = {name: -1.0 for name in sync}  # node -> last acknowledged clock time
        self._sent = {name: 0 for name in sync}  # node -> inputs it says it has published
        self._received = 0  # inputs (commands, wrist poses) arrived
        self.done: set[str] = set()
        self.release = InputRelease(by_time=clock == "sim")
        self.shutdown: Shutdown | None = None
        self.interrupted = False  # Ctrl+C or SIGTERM: end the session at the next tick
        self._samples: dict[int, RobotStateSample] = {}
        self._newest = -1
        self._wall_timeout_s = wall_timeout_s
        bus.subscribe(topics.ROBOT_STATE, self._on_sample)
        bus.subscribe(topics.COMMANDS, self._counted(self.release.command))
        bus.subscribe(topics.WRIST_POSE, self._counted(self.release.wrist_pose))
        bus.subscribe(topics.CLOCK_ACK, self._on_ack)
        bus.subscribe(topics.SHUTDOWN, self._on_shutdown)
        bus.subscribe(topics.SAFETY, self._on_safety)
        self._reflex_stopping = False
        self.peers = Peers(bus, on_lost=self._on_lost)
        bus.announce()
        # Called with every setpoint sent (the ROS 2 publisher, recorders).
        self.setpoint_listeners: list[Callable[[ControllerSetpoint], None]] = []
        self.robot = RemoteRobot(self._receive, self._send)
        self.robot.wall_clock = clock == "wall"
        if clock == "wall":  # states already on their way do not know a new gripper op yet
            self.robot.mirror.settle_s = GRIPPER_SETTLE_S
        layer = None if safety is None else SafetyLayer(safety, dt=self.robot.dt,
                                                        tau_max=self.robot.tau_max)
        self.loop = ControlLoop(self.robot, safety=layer)  # waits for the first state
        self.robot.manager = self.loop.manager
        self.node = ControllerNode(self.loop, config)
        self.release.node = self.node
        self.node.subscribers.append(self._on_reply)
        self._next_sync = 0.0
        self.ticks = 0
        self._wall0 = time.monotonic()

    def timing(self) -> dict[str, float]:
        """Ticks run, their wall time and rate."""
        wall = time.monotonic() - self._wall0
        rate = self.ticks / wall if wall > 0 else 0.0
        return {"ticks": self.ticks, "wall_s": round(wall, 3), "tick_rate_hz": round(rate, 1),
                "tick_us": round(1e6 / rate, 1) if rate else 0.0}

    # --- inputs ---------------------------------------------------------------------
    def _on_sample(self, sample: RobotStateSample) -> None:
        if sample.seq > self.robot.seq:
            self._samples[sample.seq] = sample
            self._newest = max(self._newest, sample.seq)

    def _receive(self, expected: int) -> RobotStateSample | None:
        deadline = time.monotonic() + self._wall_timeout_s
        while True:
            if self.clock == "sim":
                sample = self._samples.pop(expected, None)
            else:  # the newest state; older ones are past
                sample = self._samples.get(self._newest) if self._newest >= expected else None
            if sample is not None:
                self._samples = {k: v for k, v in self._samples.items() if k > sample.seq}
                return sample
            if "control" in self.peers.lost or self.shutdown is not None:
                raise NodeLost("control")
            if self.clock == "wall" and self.robot.seq >= 0 and time.monotonic() > deadline:
                raise NodeLost("control")  # no state for longer than the robot can go unheld
            self.bus.spin(0.05)

    def _send(self, sp: ControllerSetpoint) -> None:
        self.bus.publish(topics.SETPOINT, sp)
        for listener in self.setpoint_listeners:
            listener(sp)

    def _counted(self, on_input: Callable[[Any], None]) -> Callable[[Any], None]:
        def count(message: Any) -> None:
            self._received += 1
            on_input(message)
        return count

    def _on_ack(self, ack: ClockAck) -> None:
        if ack.node in self.sync:
            self.sync[ack.node] = max(self.sync[ack.node], ack.t)
            self._sent[ack.node] = max(self._sent[ack.node], ack.sent)
            if ack.done:
                self.done.add(ack.node)

    def _on_safety(self, event: SafetyEvent) -> None:
        if event.cause == "reflex" and event.active and hasattr(self, "node"):
            self.announce(f"the robot stopped: {event.text}", urgent=True)
            self.node.submit(StopCommand())
            self._reflex_stopping = True

    def _on_shutdown(self, message: Shutdown) -> None:
        self.shutdown = message

    def _on_lost(self, role: str) -> None:
        if role == "control" or role in self.done:
            return  # control: _receive ends the run; a node that finished its script may go
        self.sync.pop(role, None)
        node: ControllerNode | None = getattr(self, "node", None)
        if node is not None:
            self.announce(f"lost {role}: stopping and holding", urgent=True)
            node.submit(StopCommand())

    # --- outputs --------------------------------------------------------------------
    def _on_reply(self, reply: Reply) -> None:
        self.bus.publish(topics.REPLIES, reply)
        self.emit({"reply": reply.to_json()})

    def announce(self, text: str, urgent: bool = False) -> None:
        """A reply of the coordinator itself (not the node's): published and emitted."""
        self._on_reply(Reply(self.loop.time, text, ReplyKind.INFO, urgent))
        print(f"comanip node coordinator: {text}", file=sys.stderr)

    # --- the clock ------------------------------------------------------------------
    def _synced(self, t: float) -> bool:
        """Every synced node acknowledged t, and what they say they sent has arrived."""
        acked = all(at >= t - 1e-9 or name in self.done for name, at in self.sync.items())
        return acked and self._received >= sum(self._sent[name] for name in self.sync)

    def _sync(self, t: float, timeout_s: float) -> None:
        tick = ClockTick(t, SYNC_PERIOD_S)
        start = time.monotonic()
        while True:
            self.bus.publish(topics.CLOCK, tick)  # again after a while: a peer may join late
            if self.bus.wait_until(lambda: self._synced(t) or self.shutdown is not None, 0.2):
                return
            if time.monotonic() - start > timeout_s:
                for name in [n for n, acked in self.sync.items() if acked < t - 1e-9]:
                    self._on_lost(name)  # alive but silent counts as gone

    def before_tick(self, sync_timeout_s: float = 60.0) -> None:
        """The clock handshake when one is due, then the inputs due by the coming tick."""
        t = self.loop.time
        waiting = any(n not in self.done for n in self.sync)
        if self.clock == "sim" and waiting and t >= self._next_sync - 1e-9:
            self._sync(self._next_sync, sync_timeout_s)
            self._next_sync += SYNC_PERIOD_S
        if self.clock == "wall":
            self.bus.spin()
        if self._reflex_stopping and not self.node.busy:
            self._reflex_stopping = False  # stopped: the control process may follow again
            self.bus.publish(topics.SAFETY, SafetyEvent(t, "reflex", False, "stopped, holding"))
        self.release.release(t)

    @property
    def idle(self) -> bool:
        """Every synced node is done, nothing waits for its time and no command runs."""
        return (all(n in self.done for n in self.sync) and self.release.empty
                and not self.node.busy)

    def run(self, until_idle: bool = False, sync_timeout_s: float = 60.0) -> dict[str, Any]:
        """Tick until shutdown (or, with until_idle, until idle plus SETTLE_S); the summary."""
        settle_ticks = -1  # as `comanip console --script`: idle, then SETTLE_S more
        while self.shutdown is None and not self.interrupted:
            self.before_tick(sync_timeout_s)
            if until_idle:
                if settle_ticks < 0 and self.idle:
                    settle_ticks = round(SETTLE_S / self.robot.dt)
                if settle_ticks == 0:
                    break
                settle_ticks -= settle_ticks > 0
            if self.ticks == 0:
                self._wall0 = time.monotonic()  # after the start-up handshakes
            self.loop.tick()
            self.ticks += 1
        return session_summary(self.loop, self.node)

    def finish(self, reason: str) -> None:
        """Tell every node the session is over."""
        self.bus.publish(topics.SHUTDOWN, Shutdown(self.loop.time, reason))


def main(bus: ZenohBus, clock: str, sync: tuple[str, ...], until_idle: bool,
         sync_timeout_s: float = 60.0, ros2: dict[str, Any] | None = None,
         record: str | None = None, safety: SafetyConfig | None = None) -> int:
    """Run the coordinator; 0 when the session ended, 3 when the control process went away.

    ros2: publish the impedance targets for ROS 2 (Ros2Publisher's keyword arguments).
    record: an MCAP file of the node's inputs, replies, robot state and setpoints, with
    the effective safety config in its metadata.
    safety: the supervisor's limits (default: the packaged ones).
    """
    if clock == "wall":
        warm_up_controller_node()
    try:
        coordinator = Coordinator(bus, clock, sync, safety=safety)
    except NodeLost as exc:
        print(f"comanip node coordinator: lost {exc} before the first tick", file=sys.stderr)
        return 3
    if ros2 is not None:
        from comanip.transport.ros2 import Ros2Publisher

        publisher = Ros2Publisher(bus.session, dt=coordinator.robot.dt, **ros2)
        coordinator.setpoint_listeners.append(publisher.on_setpoint)
    recorder = None
    if record is not None:
        from comanip.core.bus import LocalBus
        from comanip.core.yaml_config import to_mapping
        from comanip.recording.mcap import McapRecorder
        from comanip.recording.tap import NodeTap

        local = LocalBus()
        config = {"safety": to_mapping(coordinator.loop.safety.cfg)}
        recorder = McapRecorder(record, lambda: coordinator.loop.time,
                                {"kind": "session", "world": "robot", "clock": clock,
                                 "config": config})
        recorder.attach(local)
        NodeTap(local).attach(coordinator.loop, coordinator.node)
    # Ctrl+C and SIGTERM end the loop between ticks: a KeyboardInterrupt raised wherever
    # the main thread happens to be (inside the bus's locks, a library's call) can leave
    # that half done (the coordinator of the franky-sim test once hung after Ctrl+C).
    def interrupt(*_: object) -> None:
        coordinator.interrupted = True

    previous = {s: signal.signal(s, interrupt) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        summary = coordinator.run(until_idle, sync_timeout_s)
    except NodeLost as exc:
        coordinator.emit({"lost": str(exc), "t": round(coordinator.loop.time, 4)})
        print(f"comanip node coordinator: lost {exc}; the control process holds", file=sys.stderr)
        return 3
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        if recorder is not None:
            recorder.close(summary=session_summary(coordinator.loop, coordinator.node))
    coordinator.finish("coordinator finished")
    coordinator.emit({"timing": coordinator.timing()})
    coordinator.emit({"summary": summary})
    time.sleep(0.2)  # let the shutdown reach the others before the session closes
    return 0
