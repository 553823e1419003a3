"""The joint controller's integral action: loaded steps end on their goal, a blocked motion
cannot wind it up, switching to it under a load neither sags nor jumps. Real MuJoCo
physics (the FR3 on a table) where the arm moves; the kernel's rules on plain numbers."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from comanip.control.joint_trajectory import (
    INTEGRAL_CLAMP_NM,
    INTEGRAL_TIME_S,
    PAPER_KP,
    JointTrajectoryController,
)
from comanip.control.loop import ControlLoop
from comanip.control.manager import ControllerManager
from comanip.control.motions import LinearMotion, MotionStatus
from comanip.control.safety import SafetyLayer, load_safety_config
from comanip.planning.trajectory import PathLimits
from comanip.robot import fr3
from comanip.robot.backend import RobotState
from comanip.robot.kinematics import ArmModel
from comanip.sim.backend import SimRobot
from comanip.sim.world import build_robot_world, robot_world_spec

# The ply on the gripper, about: pulled towards the person (+x) and its weight.
PLY_LOAD_N = (10.0, 0.0, -5.0)


def position_loop(robot: SimRobot, safety: SafetyLayer | None = None,
                  **joint_kwargs: object) -> tuple[ControlLoop, JointTrajectoryController]:
    joint = JointTrajectoryController(arm=ArmModel(), dt=robot.dt, **joint_kwargs)  # type: ignore[arg-type]
    manager = ControllerManager(joint=joint, dt=robot.dt, active="position")
    return ControlLoop(robot, manager, safety), joint


def loaded_step(direction: tuple[float, float, float], integral_time_s: float | None
                ) -> tuple[LinearMotion, float, float]:
    """A 10 cm step at 0.2 m/s under the ply's load: (the motion, its TCP residual [m]
    1 s after the trajectory's end, when it ended [s after the trajectory's end])."""
    robot = SimRobot(build_robot_world())
    loop, _ = position_loop(robot, integral_time_s=integral_time_s)
    robot.push(PLY_LOAD_N)
    loop.run_for(1.0)  # the load taken up, at rest
    goal = loop.state.tcp_position + 0.1 * np.asarray(direction)
    motion = LinearMotion(goal, loop.state.tcp_orientation_xyzw.copy(),
                          limits=PathLimits(velocity=0.2))
    loop.manager.start(motion, loop.state)
    assert motion.path is not None
    t_end = motion.t_start + motion.path.duration
    ended = np.inf
    while loop.time < t_end + 1.0:
        loop.tick()
        if motion.status.done and ended == np.inf:
            ended = loop.time - t_end
    return motion, float(np.linalg.norm(goal - loop.state.tcp_position)), ended


@pytest.mark.parametrize("direction", [(0.0, 0.0, 1.0), (1.0, 0.0, 0.0)], ids=["up", "forward"])
def test_a_loaded_10_cm_step_ends_within_1_mm_soon_after_its_trajectory(
        direction: tuple[float, float, float]) -> None:
    # Measured: up and forward 0.5 mm off 1 s after the trajectory; the motion ends (2 mm,
    # at rest) 0.18 s after it.
    motion, residual, ended = loaded_step(direction, INTEGRAL_TIME_S)
    assert motion.status is MotionStatus.FINISHED, motion.message
    assert ended < 1.0
    assert residual < 1e-3
    # Without the integral the load leaves load / Kp: 4.4 mm short, and still waiting.
    motion, residual, _ = loaded_step(direction, None)
    assert motion.status is MotionStatus.WORKING
    assert residual > 3e-3


def blocked_move(clamp: tuple[float, ...], seconds: float
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, LinearMotion, float]:
    """A 10 cm move down onto a fixed block 1 cm above its goal, for `seconds`: per tick
    (time from the start [s], the integral [Nm], the commanded torque [Nm]), the motion,
    and when it ended [s from the start] (inf if it did not)."""
    spec = robot_world_spec()
    home = ArmModel()
    home.update(fr3.HOME_Q, finger_q=0.04)
    tcp = home.tcp_position()
    # The fingertips reach 5 mm below the TCP: they touch the block's top 1 cm early.
    block = spec.worldbody.add_body(name="block", pos=[tcp[0], tcp[1], tcp[2] - 0.1 - 0.055])
    block.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.05, 0.05, 0.05])
    robot = SimRobot(spec.compile())
    # The force monitor would hold the arm at 35 N; raised, the bound is the controller's.
    cfg = load_safety_config()
    cfg = dataclasses.replace(cfg, force=dataclasses.replace(cfg.force, limit_n=150.0,
                                                             release_n=140.0))
    loop, joint = position_loop(robot, SafetyLayer(cfg, dt=robot.dt, tau_max=robot.tau_max),
                                integral_clamp=clamp)
    loop.run_for(0.2)
    goal = loop.state.tcp_position + [0.0, 0.0, -0.1]
    motion = LinearMotion(goal, loop.state.tcp_orientation_xyzw.copy(),
                          limits=PathLimits(velocity=0.1), timeout_s=3.0)
    loop.manager.start(motion, loop.state)
    t0 = loop.time
    t, integral, tau = [], [], []
    ended = np.inf
    while loop.time < t0 + seconds:
        state = loop.tick()
        t.append(state.t - t0)
        integral.append(joint.integral.copy())
        tau.append(loop.manager.last_torque)
        if motion.status.done and ended == np.inf:
            ended = state.t - t0
    return np.array(t), np.array(integral), np.array(tau), motion, ended


def test_the_clamp_bounds_the_integral_of_a_blocked_motion() -> None:
    clamp = np.array(INTEGRAL_CLAMP_NM)
    t, integral, tau, motion, ended = blocked_move(INTEGRAL_CLAMP_NM, 6.0)
    # Blocked: it times out, 5.9 mm off.
    assert motion.status is MotionStatus.TIMEOUT and motion.residual_m is not None
    assert motion.residual_m > 5e-3 and ended < 5.0
    assert np.all(np.abs(integral) <= clamp + 1e-12)
    blocked = (t > 2.0) & (t < ended)
    np.testing.assert_array_equal(np.abs(integral[blocked, 3]), clamp[3])  # saturated
    # Pushing with the P term and the clamped integral: joint 4 peaks at 15.4 Nm; held
    # where it is after the timeout, the torque does not grow.
    assert np.abs(tau[:, 3]).max() < 20.0
    held = t > ended + 0.1
    assert np.abs(tau[held]).max(axis=0).max() <= np.abs(tau[blocked]).max(axis=0).max()
    # Without the clamp the same block winds it up until the timeout: 33 Nm on joint 4,
    # pushing with 37 Nm.
    _, integral, tau, _, _ = blocked_move((1e3,) * 7, 3.5)
    assert np.abs(integral[:, 3]).max() > 3.0 * clamp[3]
    assert np.abs(tau[:, 3]).max() > 30.0


def test_switching_to_position_under_a_load_neither_sags_nor_jumps() -> None:
    robot = SimRobot(build_robot_world())
    loop = ControlLoop(robot, ControllerManager(dt=robot.dt, active="compliance"))
    robot.push(PLY_LOAD_N)
    loop.run_for(2.0)  # held by the impedance spring, at rest
    before = loop.state.tcp_position.copy()
    taus, moved = [], []

    def log(state: RobotState, command: object) -> None:
        taus.append(command.tau.copy())  # type: ignore[attr-defined]
        moved.append(float(np.linalg.norm(state.tcp_position - before)))

    loop.observers.append(log)
    loop.manager.switch("position", loop.state)
    loop.run_for(1.0)
    # The integral starts at the spring's torque, the load it held: the TCP moves 0.15 mm
    # at most (from zero it would sag 2.3 mm first, as the integral refills).
    assert max(moved) < 5e-4
    assert np.abs(np.diff(np.array(taus), axis=0)).max() <= 1.0 + 1e-9


def kernel_controller() -> tuple[JointTrajectoryController, RobotState, np.ndarray]:
    joint = JointTrajectoryController()  # no arm: no inertial feed-forward
    state = RobotState()
    state.q[:] = fr3.HOME_Q
    joint.activate(state, np.zeros(7))
    return joint, state, np.zeros(7)


def test_the_integral_advances_by_ki_dt_and_stops_at_the_clamp() -> None:
    joint, state, out = kernel_controller()
    e = 1e-3
    joint.q_d[:] = state.q + e
    joint.compute(state, out)
    ki_dt = np.array(PAPER_KP) / INTEGRAL_TIME_S * 1e-3
    np.testing.assert_allclose(joint.integral, ki_dt * e, rtol=1e-12)
    for _ in range(20000):  # 20 s: far past the clamp
        joint.compute(state, out)
    np.testing.assert_array_equal(joint.integral, INTEGRAL_CLAMP_NM)


def test_a_moving_joint_or_a_non_finite_state_leaves_the_integral_as_it_is() -> None:
    joint, state, out = kernel_controller()
    joint.integral[:] = 1.0
    joint.q_d[:] = state.q + 1e-3
    state.dq[:] = [0.03, -0.03, 0.1, -0.1, 0.5, -0.5, 0.021]  # moving: lag and friction
    joint.compute(state, out)
    np.testing.assert_array_equal(joint.integral, 1.0)
    state.dq[:] = 0.0
    state.q[2] = np.nan
    joint.compute(state, out)
    assert joint.integral[2] == 1.0 and np.all(joint.integral[[0, 1, 3, 4, 5, 6]] > 1.0)
    assert np.all(np.isfinite(out))


def test_activation_starts_the_integral_at_the_last_torque_clamped() -> None:
    joint, state, _ = kernel_controller()
    last = np.array([5.0, -40.0, 0.5, 20.0, -1.0, 8.0, np.nan])
    joint.activate(state, last)
    np.testing.assert_array_equal(joint.integral, 0.0)  # a non-finite torque: from zero
    last[6] = 0.1
    joint.activate(state, last)
    np.testing.assert_array_equal(joint.integral, [5.0, -10.0, 0.5, 10.0, -1.0, 4.0, 0.1])
