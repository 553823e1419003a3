"""The control process on the FR3 backend (fake franky): a reflex is announced, the robot
recovers and holds, and it follows the coordinator again once that has stopped."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from typing import Any

import numpy as np
from tests.nodes.node_process import ScriptedBus

from comanip.control.manager import ControllerManager
from comanip.control.snapshot import setpoint_of
from comanip.core import topics
from comanip.core.messages import SafetyEvent, Shutdown
from comanip.nodes.control import ControlNode


def load_fake_franky() -> Any:
    path = Path(__file__).parents[1] / "robot" / "fake_franky.py"
    spec = importlib.util.spec_from_file_location("fake_franky", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def test_reflex_is_announced_recovered_and_held_until_the_coordinator_stopped() -> None:
    robot, _ = load_fake_franky().fake_robot()
    coordinator = ControllerManager(dt=0.001, active="position")  # a coordinator that holds
    coordinator.switch("position", robot.state)
    seen: dict[str, list[Any]] = {"safety": [], "replies": [], "emit": []}
    node: ControlNode

    def script() -> None:
        tick = node.ticks
        if tick == 300:
            robot.robot.trigger_reflex("cartesian_reflex")
        if tick == 600:
            bus.publish(topics.SAFETY, SafetyEvent(robot.state.t, "reflex", False, "stopped"))
        if tick == 900:
            bus.publish(topics.SHUTDOWN, Shutdown(robot.state.t, "test over"))
        bus.publish(topics.SETPOINT, setpoint_of(coordinator, tick, robot.state.t, []))

    bus = ScriptedBus(script)
    bus.subscribe(topics.SAFETY, seen["safety"].append)
    bus.subscribe(topics.REPLIES, seen["replies"].append)
    node = ControlNode(bus, robot, clock="wall", pace=False,  # type: ignore[arg-type]
                       emit=seen["emit"].append)
    start = robot.state.tcp_position.copy()
    final = node.run()
    reflex = [e for e in seen["safety"] if e.active]
    assert len(reflex) == 1 and "cartesian_reflex" in reflex[0].text
    assert 0.299 < reflex[0].t < 0.303  # at the 300th tick
    texts = [r.text for r in seen["replies"]]
    assert "the robot stopped (reflex): holding" in texts
    assert not any("setpoints stopped" in t for t in texts)
    assert {"resume": "the robot stopped (reflex)"} == {
        k: v for e in seen["emit"] for k, v in e.items() if k == "resume"}
    assert final["reflexes"] == 1 and robot.robot.recoveries == 2 and final["holding"] is None
    assert final["shutdown"] == "test over" and 0.89 < final["t"] < 0.92
    assert np.linalg.norm(np.array(final["tcp"]) - start) < 2e-3  # held through it all
