"""`comanip node control --robot franka` through the real franky-control to franky-sim,
with a `comanip node coordinator` process, on the wall clock, over Zenoh on loopback.

This runs on franky-sim, not the fake: the control process is the one a user starts at
the robot (libfranka's protocol, its 1 kHz thread, franky's watchdog, a fresh process
whose first torque must come within 50 ms). The test process plays perception: it
publishes commands and a wrist pose stream and reads the robot's state and the replies.
The reflex path with a reflex's own reason runs on the fake (test_control_reflex.py);
here the stall that trips franky's watchdog is real (SIGSTOP of the control process).
"""

from __future__ import annotations

import importlib.util
import os
import signal
import socket
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from tests.nodes.node_process import NodeProcess, ScriptedBus

from comanip.control.manager import ControllerManager
from comanip.control.snapshot import setpoint_of
from comanip.coordinator.config import NodeConfig
from comanip.core import topics
from comanip.core.messages import CommandRequest, Reply, RobotStateSample, Shutdown, WristPose
from comanip.nodes.control import ControlNode

pytest.importorskip("zenoh")


def _support() -> Any:
    path = Path(__file__).parents[1] / "robot" / "franka_sim_support.py"
    spec = importlib.util.spec_from_file_location("franka_sim_support", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def franky_sim() -> Iterator[Any]:
    """franky-sim for this module (one client: the control process)."""
    yield from _support().franky_sim_server()


@pytest.fixture
def port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_the_control_node_leaves_the_pace_to_the_robot(franky_sim: Any) -> None:
    """The robot's clock runs while the control process starts (warm-up, Zenoh), so robot
    time is ahead of the node's start on the wall clock. The robot paces the loop itself
    (sense() waits for its next state): a node that slept to line the two clocks up
    stopped the torque past franky's 50 ms watchdog at its first ticks, and again and
    again while the gap decayed (issue #29). In-process, with a coordinator's setpoints."""
    from comanip.robot.franka import FrankaRobot

    robot = FrankaRobot(franky_sim.address, realtime="ignore")
    try:
        coordinator = ControllerManager(dt=0.001, active="position")
        coordinator.switch("position", robot.state)

        def script() -> None:
            if node.ticks == 300:
                bus.publish(topics.SHUTDOWN, Shutdown(robot.state.t, "test over"))
            bus.publish(topics.SETPOINT, setpoint_of(coordinator, node.ticks, robot.state.t, []))

        bus = ScriptedBus(script)
        node = ControlNode(bus, robot, clock="wall", emit=lambda _: None)
        time.sleep(0.5)  # the rest of the node's start-up; the robot's clock runs on
        final = node.run()
    finally:
        robot.close()
    assert final["reflexes"] == 0 and final["shutdown"] == "test over", final
    assert final["holding"] is None and final["tcp_speed"] < 1e-2


REFLEX = "the robot stopped: "  # the coordinator's report of a reflex


class Perception:
    """The test's end of the bus: commands and wrist poses out; states and replies in."""

    def __init__(self, port: int) -> None:
        from comanip.transport.config import TransportConfig
        from comanip.transport.zenoh_bus import ZenohBus

        self.bus = ZenohBus(TransportConfig(connect=(f"tcp/127.0.0.1:{port}",)), "perception")
        self.sample: RobotStateSample | None = None
        self.replies: list[Reply] = []
        self.seen: list[tuple[float, str, str]] = []
        self.speeds: list[tuple[float, float]] = []  # (robot time, TCP speed) of every state
        self.bus.subscribe(topics.ROBOT_STATE, self._on_sample)
        self.bus.subscribe(topics.REPLIES, self.replies.append)
        self.bus.announce()

    def _on_sample(self, sample: RobotStateSample) -> None:
        self.sample = sample
        self.speeds.append((sample.t, float(np.linalg.norm(sample.jacobian[:3] @ sample.dq))))
        key = (sample.gripper_status, sample.gripper_message)
        if not self.seen or self.seen[-1][1:] != key:
            self.seen.append((sample.t, *key))

    @property
    def tcp(self) -> np.ndarray:
        assert self.sample is not None
        return self.sample.tcp_position.copy()

    @property
    def speed(self) -> float:
        """The TCP's speed [m/s] in the newest state."""
        s = self.sample
        assert s is not None
        return float(np.linalg.norm(s.jacobian[:3] @ s.dq))

    def reflexes(self) -> list[str]:
        """The reflex reports so far."""
        return [r.text for r in self.replies if r.text.startswith(REFLEX)]

    def wait(self, done: Callable[[], bool], timeout_s: float, what: str) -> None:
        if not self.bus.wait_until(done, timeout_s):
            said = [r.text for r in self.replies]
            raise AssertionError(f"no {what} within {timeout_s} s; replies: {said}; {self.seen}")

    def say(self, text: str, reply: str, timeout_s: float = 30.0) -> Reply:
        """Publish a command; the first reply `reply` that comes after it (failing at once
        when a reflex report comes first)."""
        seen, reflexes = len(self.replies), len(self.reflexes())
        self.bus.publish(topics.COMMANDS, CommandRequest(time.monotonic(), text=text))
        self.wait(lambda: any(r.text == reply for r in self.replies[seen:])
                  or len(self.reflexes()) > reflexes, timeout_s, reply)
        assert len(self.reflexes()) == reflexes, f"a reflex during {text!r}: {self.reflexes()}"
        return next(r for r in self.replies[seen:] if r.text == reply)

    def settle(self, seconds: float) -> None:
        self.bus.wait_until(lambda: False, seconds)

@pytest.mark.slow
def test_the_control_process_drives_franky_sim(franky_sim: Any, port: int) -> None:
    """The whole system on franky-sim: "move forward", STOP, the gripper, wrist following,
    and a stall past franky's watchdog (SIGSTOP), which is the only reflex: the robot
    paces the control loop (no stop at the first torque, none from the machine's load)."""
    # Started together, as a user would: the coordinator's start-up (imports, its warm-up:
    # a few seconds of a core) overlaps the control process's, and its torque motion.
    coordinator = NodeProcess("coordinator", port, "--clock", "wall")
    control = NodeProcess("control", port, "--robot", "franka", "--robot-ip", franky_sim.address,
                          "--clock", "wall", "--realtime", "ignore")
    me = Perception(port)
    try:
        me.wait(lambda: me.sample is not None, 90.0, "robot state")
        me.wait(lambda: any(e.get("resume") == "waiting for the coordinator"
                            for e in control.json()), 60.0, "coordinator's setpoints")
        me.settle(0.3)

        def forward() -> None:  # "move forward": 0.10 m along x, nothing else
            start = me.tcp
            me.say("move forward", "moved forward ten centimeters")
            me.settle(0.5)
            moved = me.tcp - start
            assert abs(moved[0] - 0.10) < 0.005 and np.linalg.norm(moved[1:]) < 0.005, moved

        def stop() -> None:  # STOP while moving: at rest within 0.3 s of the robot's clock
            before = me.tcp
            me.say("move left 30 cm", "moving left thirty centimeters")
            me.wait(lambda: me.speed > 0.05, 10.0, "motion")
            # From the coordinator taking the STOP (its reply's robot time) to the first state
            # at rest: this process's own lag behind the states, under load, is not the robot's.
            stop_at = me.say("stop", "stopping").t
            me.wait(lambda: me.speed < 0.01, 5.0, "rest")
            rest_at = next(t for t, speed in me.speeds if t > stop_at and speed < 0.01)
            assert rest_at - stop_at < 0.3, (stop_at, rest_at)
            me.wait(lambda: me.replies[-1].text == "stopped, holding", 5.0, "stopped")
            assert 0.01 < (me.tcp - before)[1] < 0.25  # well short of the 30 cm

        def gripper() -> None:  # closes on nothing (franky-sim's hand stops at 0) and opens
            me.say("close the gripper", "gripper closed")
            assert me.sample is not None and me.sample.gripper_width < 0.005
            me.say("open the gripper", "gripper open")
            assert me.sample is not None and me.sample.gripper_width > 0.075

        def follow() -> None:
            # A published wrist stream, 30 Hz, 8 cm to the left in 1.6 s of the robot's
            # clock (the simulator's pace varies with the machine's load), then still for
            # 1.4 s; the TCP follows at the configured offset.
            home = me.tcp
            offset = np.asarray(NodeConfig().wrist_offset_m)
            me.say("follow my hand", "following your wrist")
            travel = np.array([0.0, 0.08, 0.0])
            assert me.sample is not None
            t0 = me.sample.t
            halfway = None
            reflexes = len(me.reflexes())
            while (t := me.sample.t - t0) < 3.0:
                pose = WristPose(time.monotonic(), home + offset + min(1.0, t / 1.6) * travel,
                                 0.95, 0.03)
                me.bus.publish(topics.WRIST_POSE, pose)
                if halfway is None and t >= 0.8:
                    halfway = me.tcp - home
                me.settle(1 / 30)
            assert len(me.reflexes()) == reflexes, me.reflexes()
            followed = me.tcp - home
            assert halfway is not None and 0.01 < halfway[1] < 0.07, halfway  # on its way
            # At the hand's offset up to what the follower's soft spring (50 N/m) leaves
            # against franky-sim's joint friction (up to 1.1 Nm): within 3 cm.
            assert np.linalg.norm(followed - travel) < 0.03, followed
            me.say("stop following", "stopping wrist following")

        forward()
        stop()
        gripper()
        me.say("activate compliance controller", "changing controller succeeded")
        me.settle(0.3)
        follow()
        me.say("activate position controller", "changing controller succeeded")

        # A stall longer than franky's watchdog: the control process stopped for 0.4 s of
        # wall time (the coordinator gives it up after 0.5 s without a state). The
        # watchdog counts robot time, which the simulator advances by 0.15-0.35 s
        # meanwhile, and by under 50 ms when other jobs starve it: then nothing tripped,
        # and the stall comes again. The reflex path reports it, recover() clears it, and
        # the next command works.
        reflexes = len(me.reflexes())
        for _ in range(3):
            os.kill(control.proc.pid, signal.SIGSTOP)
            time.sleep(0.4)
            os.kill(control.proc.pid, signal.SIGCONT)
            if me.bus.wait_until(lambda: len(me.reflexes()) > reflexes, 5.0):
                break
        assert len(me.reflexes()) == reflexes + 1, me.reflexes()
        assert "TorqueSignalTimeoutException" in me.reflexes()[reflexes]
        me.wait(lambda: me.replies[-1].text == "stopped, holding", 10.0, "hold after it")
        me.settle(0.5)

        def up() -> None:
            before = me.tcp
            me.say("move up 5 cm", "moved up five centimeters")
            me.settle(0.3)
            assert abs((me.tcp - before)[2] - 0.05) < 0.005

        up()
        coordinator.proc.send_signal(signal.SIGINT)  # Ctrl+C: it ends the session for all
        coordinator.finish(20.0)
        control.finish(20.0)
        assert coordinator.proc.returncode == 0 and control.proc.returncode == 0
    finally:
        me.bus.close()
        for node in (control, coordinator):
            node.close()
    final = next(e["exit"] for e in control.json() if "exit" in e)
    assert final["shutdown"] == "coordinator finished" and final["holding"] is None
    holds = [(e["hold"], e["t"]) for e in control.json() if "hold" in e]
    stops = [t for why, t in holds if why == "the robot stopped (reflex)"]
    assert holds[0][0] == "waiting for the coordinator", holds
    assert final["reflexes"] == len(stops) == len(me.reflexes()) == 1, holds  # the stall's


def test_a_bad_address_is_refused_by_the_control_node(port: int) -> None:
    """Runs on neither: no robot answers. The process says what to check and exits 2."""
    pytest.importorskip("franky")
    node = NodeProcess("control", port, "--robot", "franka", "--robot-ip", "127.0.77.254",
                "--clock", "wall", "--realtime", "ignore")
    node.finish(60.0)
    assert node.proc.returncode == 2
    text = node.stderr()
    assert ("comanip node: no FR3 reachable at '127.0.77.254': port 1337 refused the "
            "connection; check the IP and that FCI is enabled in Desk") in text
