"""The FR3 backend without hardware: refusals, reflexes and recovery, on the fake franky."""

from __future__ import annotations

import sys
from types import ModuleType

import numpy as np
import pytest

from comanip.control.loop import ControlLoop
from comanip.control.manager import ControllerManager
from comanip.errors import MissingDependencyError
from comanip.robot.franka import FrankaError, FrankaRobot, RobotReflexError, import_franky


def connect(fake: ModuleType, **world: object) -> tuple[FrankaRobot, object]:
    franky, w = fake.make_franky()
    for key, value in world.items():
        setattr(w, key, value)
    robot = FrankaRobot("fake", franky=franky, clock=w.clock.now, sleep=w.clock.sleep)
    return robot, w


def test_refuses_clearly_without_library_or_robot(fake_franky: ModuleType,
                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "franky", None)  # not installed
    with pytest.raises(MissingDependencyError, match=r"pip install 'comanip\[franka\]'"):
        import_franky()
    with pytest.raises(MissingDependencyError):
        FrankaRobot("172.16.0.2")
    franky, _ = fake_franky.make_franky()
    with pytest.raises(FrankaError, match=r"no FR3 reachable at 'unreachable' \(NetworkException"):
        FrankaRobot("unreachable", franky=franky)


def test_refuses_an_end_effector_other_than_the_hand(fake_franky: ModuleType) -> None:
    with pytest.raises(FrankaError, match="is 5.0 cm from comanip's TCP"):
        connect(fake_franky, tcp_offset=np.array([0.0, 0.0, 0.05]))


def test_torque_every_period_and_the_robots_watchdog(fake_franky: ModuleType) -> None:
    robot, world = connect(fake_franky)
    loop = ControlLoop(robot, ControllerManager(dt=0.001, active="compliance"))
    loop.run_for(0.2)
    motion = robot.robot.motion
    assert motion.set_count == 200 and np.all(np.abs(motion.torque) < 1.0)
    assert robot.state.t == pytest.approx(0.200, abs=1e-9)
    world.clock.sleep(0.08)  # the Python side stalls longer than the 50 ms watchdog
    with pytest.raises(RobotReflexError, match="torque signal timeout"):
        loop.tick()


def test_a_reflex_surfaces_and_recovery_resumes_control(fake_franky: ModuleType) -> None:
    robot, _ = connect(fake_franky)
    loop = ControlLoop(robot, ControllerManager(dt=0.001, active="compliance"))
    loop.run_for(0.1)
    start = loop.state.tcp_position.copy()
    robot.robot.trigger_reflex("cartesian_reflex")
    with pytest.raises(RobotReflexError, match=r"cartesian_reflex.*recover\(\) to go on"):
        loop.tick()
    assert robot.reflexes == 1
    robot.recover()
    loop.run_for(0.5)
    assert robot.robot.recoveries == 2  # at connection, and now
    assert np.linalg.norm(loop.state.tcp_position - start) < 1e-3  # held again
