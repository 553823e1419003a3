"""`comanip node control`: the robot backend and its 1 kHz laws in their own process.

Every tick: sense, publish the state, take the coordinator's setpoint, compute the torque
with this process's own laws (nodes.split.SetpointFollower), actuate. On the simulated
clock it waits for the setpoint of each tick (lockstep: the run equals one process); on
the wall clock it uses the newest setpoint and never waits. The gripper operations a
setpoint carries start once each, also when a newer setpoint overtook it.

Safe state: a coordinator that goes away (liveliness) makes it hold the measured pose
with the active controller, announced on the replies topic, until the session ends;
setpoints older than `stale_s` (wall clock) hold until fresh ones come again. A reflex of
the real robot (RobotReflexError) is announced as a SafetyEvent; the robot's errors are
cleared and it holds until the coordinator has stopped its command and says so (the same
event, inactive); before any setpoint came, it holds as it did, waiting for one.
"""

from __future__ import annotations

import functools
import gc
import json
import signal
import sys
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from comanip.control.safety import SafetyConfig
from comanip.control.snapshot import sample_of
from comanip.core import topics
from comanip.core.messages import ControllerSetpoint, Reply, ReplyKind, SafetyEvent, Shutdown
from comanip.nodes.split import SetpointFollower, run_gripper_ops
from comanip.robot.backend import RobotBackend
from comanip.robot.franka import RobotReflexError
from comanip.transport.zenoh_bus import Peers, ZenohBus


class ControlNode:
    """The control process (see the module docstring)."""

    def __init__(self, bus: ZenohBus, backend: RobotBackend, clock: str = "sim",
                 stale_s: float = 0.05, pace: bool | None = None,
                 emit: Callable[[dict[str, Any]], None] | None = None,
                 safety: SafetyConfig | None = None) -> None:
        self.bus, self.backend, self.clock = bus, backend, clock
        self.follower = SetpointFollower(backend.dt, backend.tau_max, safety)
        self.stale_ticks = max(1, round(stale_s / backend.dt))
        # A simulated robot on the wall clock is paced here, to real time. A real robot
        # (wall_clock) paces the loop itself: its sense() waits for the robot's next state,
        # and a sleep on top only delays the torque (franky's 50 ms watchdog).
        self.pace = (clock == "wall" and not backend.wall_clock) if pace is None else pace
        self.emit = emit or (lambda data: print(json.dumps(data), flush=True))
        self.setpoint: ControllerSetpoint | None = None
        self.shutdown: str | None = None
        self.holding: str | None = None  # why, while holding
        self.coordinator_lost = False
        self.reflex = False  # holding after a reflex until the coordinator has stopped
        self.reflexes = 0
        self.ticks = 0
        self._gripper_ops: list[str] = []  # gripper operations received, not yet started
        bus.subscribe(topics.SETPOINT, self._on_setpoint)
        bus.subscribe(topics.SAFETY, self._on_safety)
        bus.subscribe(topics.SHUTDOWN, self._on_shutdown)
        self.peers = Peers(bus, on_lost=self._on_lost)
        bus.announce()

    def _on_setpoint(self, sp: ControllerSetpoint) -> None:
        if sp.gripper:  # once each, also from a setpoint a newer one overtakes (wall clock)
            self._gripper_ops.append(sp.gripper)
        if self.setpoint is None or sp.seq > self.setpoint.seq:
            self.setpoint = sp

    def _on_safety(self, event: SafetyEvent) -> None:
        if event.cause == "reflex" and not event.active:
            self.reflex = False  # the coordinator stopped its command: follow it again

    def _reflex(self, state: Any, error: RobotReflexError) -> None:
        self.reflexes += 1
        # Hold until the coordinator has stopped its command, if one runs: before the
        # first setpoint there is none, and no coordinator to answer.
        self.reflex = self.setpoint is not None
        self.bus.publish(topics.SAFETY, SafetyEvent(state.t, "reflex", True, str(error)))
        self.holding = None  # announce this hold even while another one was on
        self._hold("the robot stopped (reflex)", state)
        recover = getattr(self.backend, "recover", None)
        if recover is not None:
            recover()

    def _on_shutdown(self, message: Shutdown) -> None:
        self.shutdown = message.reason

    def _on_lost(self, role: str) -> None:
        if role == "coordinator" and self.shutdown is None:
            self.coordinator_lost = True

    def _hold(self, reason: str, state: Any) -> None:
        if self.holding == reason:
            return
        self.holding = reason
        self.follower.hold(state)
        text = f"{reason}: holding"
        self.bus.publish(topics.REPLIES, Reply(state.t, text, ReplyKind.INFO, urgent=True))
        self.emit({"hold": reason, "t": round(state.t, 4)})
        print(f"comanip node control: {text}", file=sys.stderr)

    def _setpoint_for(self, seq: int, publish_again: Callable[[], None]
                      ) -> ControllerSetpoint | None:
        """This tick's setpoint, or None to hold."""
        if self.reflex:
            self.bus.spin()
            if self.reflex:
                return None
        if self.clock == "sim" and not self.coordinator_lost and self.holding is None:
            waited = 0
            while self.setpoint is None or self.setpoint.seq < seq:
                if self.coordinator_lost or self.shutdown is not None:
                    return None
                if self.bus.spin(0.1) == 0:
                    waited += 1
                    if waited % 2 == 0:  # the coordinator may have missed it while starting
                        publish_again()
            return self.setpoint
        self.bus.spin()
        sp = self.setpoint
        if self.coordinator_lost or sp is None or sp.seq < seq - self.stale_ticks:
            return None
        return sp

    def run(self) -> dict[str, Any]:
        """Tick until the session ends (Shutdown, SIGTERM or Ctrl+C); the final state."""
        backend = self.backend
        stop = []
        signal.signal(signal.SIGTERM, lambda *_: stop.append(True))
        # What the process has built (libraries, models, compiled kernels: ~140k objects)
        # leaves the collector's view: a full pass over it takes 100-150 ms on a busy
        # 2-core machine, over franky's 50 ms watchdog; the young generations stay cheap.
        gc.collect()
        gc.freeze()
        wall0, t0 = time.monotonic(), backend.time
        try:
            while self.shutdown is None and not stop:
                state = backend.sense()
                sample = sample_of(self.ticks, backend, state, backend.external_wrench())
                self.bus.publish(topics.ROBOT_STATE, sample)
                sp = self._setpoint_for(self.ticks, functools.partial(
                    self.bus.publish, topics.ROBOT_STATE, sample))
                if sp is None:
                    if self.reflex:
                        pass  # held since the reflex
                    elif self.coordinator_lost:
                        self._hold("lost the coordinator", state)
                    elif self.setpoint is None:
                        self._hold("waiting for the coordinator", state)
                    elif self.shutdown is None:
                        self._hold("setpoints stopped", state)
                else:
                    if self.holding is not None:
                        self.emit({"resume": self.holding, "t": round(state.t, 4)})
                        self.holding = None
                    for ops in self._gripper_ops:
                        run_gripper_ops(backend.gripper, ops)
                    self._gripper_ops.clear()
                    self.follower.apply(sp, state)
                try:
                    backend.actuate(self.follower.torque(state))
                except RobotReflexError as exc:
                    self._reflex(state, exc)
                self.ticks += 1
                if self.pace or (self.holding is not None and not backend.wall_clock):
                    # Holding in simulation: the robot keeps being held in real time.
                    ahead = (backend.time - t0) - (time.monotonic() - wall0)
                    if ahead > 0:
                        time.sleep(ahead)
                    else:
                        wall0, t0 = time.monotonic(), backend.time  # never catch up in bursts
        except KeyboardInterrupt:
            pass
        state = backend.sense()
        speed = float(np.linalg.norm(state.jacobian[:3] @ state.dq))
        return {"t": round(state.t, 4), "ticks": self.ticks,
                "tcp": [round(float(x), 6) for x in state.tcp_position],
                "tcp_speed": round(speed, 6), "holding": self.holding,
                "reflexes": self.reflexes, "shutdown": self.shutdown}


def main(bus: ZenohBus, backend: RobotBackend, clock: str, stale_s: float,
         safety: SafetyConfig | None = None) -> int:
    """Run the control process (safety: its torque filter's limits, default the packaged
    ones); prints its final state as one JSON line."""
    node = ControlNode(bus, backend, clock, stale_s, safety=safety)
    try:
        node.emit({"exit": node.run()})
    finally:
        close = getattr(backend, "close", None)
        if close is not None:
            close()  # the real robot: stop the torque motion, disconnect
    return 0
