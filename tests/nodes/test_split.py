"""The controller node / control split in one process equals the unsplit loop, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from comanip.control.loop import ControlLoop
from comanip.control.snapshot import sample_of
from comanip.coordinator.node import ControllerNode
from comanip.coordinator.script import session_summary
from comanip.core.messages import ControllerSetpoint, RobotStateSample
from comanip.nodes.coordinator import InputRelease
from comanip.nodes.split import MirroredGripper, RemoteRobot, SetpointFollower, run_gripper_ops
from comanip.robot.backend import GripperStatus
from comanip.sim.backend import SimRobot
from comanip.sim.session import run_script
from comanip.sim.world import build_robot_world

SCRIPT = [
    (0.0, "move forward 5 cm"),
    (0.05, "close the gripper"),
    (1.2, "open the gripper"),
    (2.0, "activate compliance controller"),
    (2.2, "allow compliance only in z"),
    (2.5, "end hand guiding"),
]


def split_loop() -> tuple[ControlLoop, list[np.ndarray]]:
    """A loop whose laws run on the far side of RemoteRobot (no transport between)."""
    robot = SimRobot(build_robot_world())
    follower = SetpointFollower(robot.dt)
    taus: list[np.ndarray] = []

    def receive(seq: int) -> RobotStateSample:
        return sample_of(seq, robot, robot.sense(), np.zeros(6))

    def send(sp: ControllerSetpoint) -> None:
        run_gripper_ops(robot.gripper, sp.gripper)
        follower.apply(sp, robot.state)
        tau = follower.torque(robot.state)
        taus.append(tau.copy())
        robot.actuate(tau)

    remote = RemoteRobot(receive, send)
    loop = ControlLoop(remote)
    remote.manager = loop.manager
    return loop, taus


def drive(loop: ControlLoop, script: list[tuple[float, str]]) -> ControllerNode:
    """The console's script driver, through InputRelease as the coordinator does it."""
    node = ControllerNode(loop)
    release = InputRelease(by_time=True)
    release.node = node
    for t, text in script:
        release.add(t, lambda text=text: node.submit(text))
    while not release.empty:
        release.release(loop.time)
        loop.tick()
    loop.run_until(lambda: not node.busy, 60.0)
    loop.run_for(0.2)
    return node


def test_split_equals_one_process_bit_for_bit() -> None:
    split, taus = split_loop()
    split_node = drive(split, SCRIPT)
    whole = ControlLoop(SimRobot(build_robot_world()))
    whole_node = drive(whole, SCRIPT)
    assert split_node.replies == whole_node.replies
    assert [r.text for r in whole_node.replies][1:4] == [
        "moved forward five centimeters", "closing the gripper", "gripper closed"]
    for name in ("q", "dq", "tcp_position", "tcp_orientation_xyzw"):
        assert np.array_equal(getattr(split.state, name), getattr(whole.state, name)), name
    assert split.state.gripper_width == whole.state.gripper_width
    assert split.time == pytest.approx(whole.time, abs=1e-12) and len(taus) == 2757
    # The console's own run of the script ends the same way.
    console = run_script(SCRIPT)
    assert console["replies"] == session_summary(split, split_node)["replies"]


def test_mirrored_gripper_reads_moving_at_once_then_follows_reports() -> None:
    g = MirroredGripper()
    g.grasp(0.0, 0.1, 20.0)
    assert g.status is GripperStatus.MOVING and g.message == "grasping"
    assert g.take_ops() == [{"op": "grasp", "width": 0.0, "speed": 0.1, "force": 20.0,
                             "epsilon_inner": 0.005, "epsilon_outer": 0.005}]
    g.report("succeeded", "holding at 2.0 cm", 0.02)
    assert g.status is GripperStatus.SUCCEEDED and g.width == 0.02
    with pytest.raises(ValueError, match="`width` must be in"):
        g.move(0.2)
    g.move(0.08)
    g.stop()
    assert g.status is GripperStatus.FAILED and [o["op"] for o in g.take_ops()] == ["move", "stop"]
