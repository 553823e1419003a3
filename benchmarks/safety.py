"""Microseconds per tick of the safety layer: its parts alone, and in the loop.

  filter      the compiled torque filter (kernel.filter_torque through SafetyLayer.filter)
  supervise   the per-tick supervisor: watchdogs, mode, singularity, scale ramps
  supervise+2 the same with two tracked people in view (SSM on)
  filter + after_step  the filter, then the overrun watchdog and, every 5th tick, the
              force guard's external-wrench read (what the loop pays after the controllers)
  loop        a whole tick of the robot-only world holding under impedance control and
              running a 0.2 m/s line in position mode, with the layer and with a null layer
              that passes the torque through (the difference is the layer's share)

    .venv/bin/python benchmarks/safety.py [--repeats 5]

Allocation: `tests/control/test_safety.py::test_the_filter_allocates_nothing` checks the
filter; the supervisor allocates no arrays on the common path (Python floats only).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import gc  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402

import numpy as np  # noqa: E402

from comanip.control.loop import ControlLoop  # noqa: E402
from comanip.control.manager import ControllerManager  # noqa: E402
from comanip.control.motions import LinearMotion  # noqa: E402
from comanip.control.safety import SafetyLayer  # noqa: E402
from comanip.core.messages import PersonTrack  # noqa: E402
from comanip.planning.trajectory import PathLimits  # noqa: E402
from comanip.robot.backend import RobotBackend, RobotState  # noqa: E402
from comanip.sim.backend import SimRobot  # noqa: E402
from comanip.sim.world import build_robot_world  # noqa: E402


class NullSafety(SafetyLayer):
    """Passes the controllers' torque through: the loop without the safety layer."""

    def supervise(self, state: RobotState, manager: ControllerManager) -> None:
        """Nothing."""

    def filter(self, state: RobotState, tau: np.ndarray, out: np.ndarray) -> int:
        """out = tau."""
        out[:] = tau
        return 0

    def after_step(self, backend: RobotBackend, compute_s: float) -> None:
        """Nothing."""


def _per_call(fn: Callable[[], None], n: int) -> float:
    for _ in range(100):
        fn()
    gc.collect()
    t0 = time.perf_counter_ns()
    for _ in range(n):
        fn()
    return (time.perf_counter_ns() - t0) / n / 1e3


def _parts(repeats: int) -> list[tuple[str, float]]:
    robot = SimRobot(build_robot_world())
    loop = ControlLoop(robot, ControllerManager(dt=robot.dt, active="compliance"))
    loop.run_for(0.05)
    layer, state, manager = loop.safety, loop.state, loop.manager
    tau, out = np.zeros(7), np.zeros(7)
    rows = [
        ("filter", lambda: layer.filter(state, tau, out)),
        ("supervise", lambda: layer.supervise(state, manager)),
    ]
    crowded = SafetyLayer(dt=robot.dt)
    crowded.on_people(1e9, [PersonTrack(1e9, i, np.array([x, y, 1.0]))
                            for i, (x, y) in enumerate(((1.5, 0.0), (0.3, -1.4)))])
    rows.append(("supervise+2 people", lambda: crowded.supervise(state, manager)))

    def filter_and_after() -> None:  # after_step reads the wrench on every 5th filtered tick
        layer.filter(state, tau, out)
        layer.after_step(robot, 1e-4)

    rows.append(("filter + after_step", filter_and_after))
    return [(name, statistics.median(_per_call(fn, 20000) for _ in range(repeats)))
            for name, fn in rows]


def _loop(safety: type[SafetyLayer], active: str, line: bool, ticks: int) -> float:
    robot = SimRobot(build_robot_world())
    loop = ControlLoop(robot, ControllerManager(dt=robot.dt, active=active),
                       safety(dt=robot.dt))
    if line:
        goal = loop.state.tcp_position + np.array([0.1, 0.1, -0.1])
        loop.manager.start(LinearMotion(goal, limits=PathLimits(velocity=0.2)), loop.state)
    tick = loop.tick
    gc.collect()
    t0 = time.perf_counter_ns()
    for _ in range(ticks):
        tick()
    return (time.perf_counter_ns() - t0) / ticks / 1e3


def main() -> None:
    """Print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5, help="runs per figure (median)")
    args = ap.parse_args()
    repeats = max(1, args.repeats)
    _loop(SafetyLayer, "position", True, 200)  # numba caches, imports
    print("safety layer, us per call (median of", repeats, "runs)")
    for name, us in _parts(repeats):
        print(f"  {name:22s} {us:7.2f}")
    print("whole tick, us (robot-only world)        with layer   null layer   layer share")
    for name, active, line, ticks in (("hold (impedance)", "compliance", False, 3000),
                                      ("linear (position)", "position", True, 1600)):
        with_layer = statistics.median(_loop(SafetyLayer, active, line, ticks)
                                       for _ in range(repeats))
        without = statistics.median(_loop(NullSafety, active, line, ticks)
                                    for _ in range(repeats))
        print(f"  {name:38s} {with_layer:10.1f} {without:12.1f} {with_layer - without:12.1f}")


if __name__ == "__main__":
    main()
