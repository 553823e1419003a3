"""Motions: timed setpoint generators with the shape of a control loop (ruckig-like).

A motion is started on the measured state, then `update(t, state)` once per tick returns
its status and leaves a setpoint in `setpoint`: joint (q, dq, ddq) or Cartesian (pose and
velocity). The controller manager routes that setpoint to whichever controller is active.
`stop(t)` turns the rest of the motion into a jerk-limited stop, after which it reports
STOPPED. Every end carries a reason.
"""

from __future__ import annotations

import enum
import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from comanip.core.spatial import quat_angle_between
from comanip.planning.trajectory import (
    DynamicsScale,
    JointStop,
    JointTrajectory,
    LinearPath,
    PathLimits,
    PathStop,
)
from comanip.robot.backend import RobotState

Array = NDArray[np.float64]


@njit(cache=True, nogil=True)
def _max_abs_diff(a: np.ndarray, b: np.ndarray) -> float:
    """float(np.max(np.abs(a - b))) of two vectors (a NaN gives NaN, as np.max)."""
    out = -math.inf
    for i in range(a.shape[0]):
        x = abs(a[i] - b[i])
        if x != x:
            return x
        if x > out:
            out = x
    return out


@njit(cache=True, nogil=True)
def _max_abs(a: np.ndarray) -> float:
    """float(np.max(np.abs(a))) of a vector (a NaN gives NaN, as np.max)."""
    out = -math.inf
    for i in range(a.shape[0]):
        x = abs(a[i])
        if x != x:
            return x
        if x > out:
            out = x
    return out


@njit(cache=True, nogil=True)
def _quat_usable(q: np.ndarray) -> bool:
    """Whether quat_angle_between accepts q: 4 finite entries, not ~zero."""
    n2 = 0.0
    for i in range(q.shape[0]):
        if not math.isfinite(q[i]):
            return False
        n2 += q[i] * q[i]
    return q.shape[0] == 4 and n2 > 1e-22


class MotionStatus(enum.Enum):
    """Where a motion is (ruckig's Result, for motions)."""

    WORKING = "working"
    FINISHED = "finished"
    STOPPED = "stopped"
    FAILED = "failed"
    TIMEOUT = "timeout"

    @property
    def done(self) -> bool:
        """True for every status but WORKING."""
        return self is not MotionStatus.WORKING


@dataclass(frozen=True)
class MotionResult:
    """How a motion ended."""

    status: MotionStatus
    message: str
    duration_s: float
    # How far [m] the TCP ended from the goal: linear motions that finished or timed out;
    # None for the others (joint goals, stops, cancelled motions).
    residual_m: float | None = None

    @property
    def success(self) -> bool:
        """True when the motion reached its goal."""
        return self.status is MotionStatus.FINISHED


@dataclass
class JointSetpoint:
    """Desired joint state of one tick."""

    q: Array = field(default_factory=lambda: np.zeros(7))
    dq: Array = field(default_factory=lambda: np.zeros(7))
    ddq: Array = field(default_factory=lambda: np.zeros(7))


@dataclass
class CartesianSetpoint:
    """Desired TCP pose and linear velocity of one tick (base frame)."""

    position: Array = field(default_factory=lambda: np.zeros(3))
    orientation_xyzw: Array = field(default_factory=lambda: np.array([0.0, 0.0, 0.0, 1.0]))
    velocity: Array = field(default_factory=lambda: np.zeros(3))


class Motion(ABC):
    """A timed motion; subclasses fill `setpoint` on each update."""

    name = "motion"

    def __init__(self, timeout_s: float) -> None:
        if not timeout_s > 0.0:
            raise ValueError(f"`timeout_s` must be > 0, got {timeout_s}")
        self.timeout_s = float(timeout_s)
        self.t_start = 0.0
        self.status = MotionStatus.WORKING
        self.message = ""
        self.residual_m: float | None = None  # the last TCP distance from the goal [m]
        self.setpoint: JointSetpoint | CartesianSetpoint

    def start(self, t: float, state: RobotState) -> None:
        """Plan from the measured state at time t."""
        self.t_start = t
        self._plan(state)

    @abstractmethod
    def _plan(self, state: RobotState) -> None: ...

    @abstractmethod
    def update(self, t: float, state: RobotState) -> MotionStatus:
        """Advance to time t; write this tick's setpoint; return the status."""

    @abstractmethod
    def stop(self, t: float) -> None:
        """Decelerate to rest as fast as the limits allow, then report STOPPED."""

    def result(self, t: float) -> MotionResult:
        """The motion's end as a result (call once done)."""
        ended_at_goal = self.status in (MotionStatus.FINISHED, MotionStatus.TIMEOUT)
        residual = self.residual_m if ended_at_goal else None
        return MotionResult(self.status, self.message, t - self.t_start, residual)

    def _end(self, status: MotionStatus, message: str) -> MotionStatus:
        self.status, self.message = status, message
        return status


class JointMotion(Motion):
    """Jerk-limited motion to a joint goal, tracked to a tolerance."""

    name = "move_to_joints"
    setpoint: JointSetpoint

    def __init__(
        self,
        q_goal: ArrayLike,
        *,
        scale: DynamicsScale = DynamicsScale(),
        tolerance_rad: float = 2e-3,
        timeout_s: float = 30.0,
    ) -> None:
        super().__init__(timeout_s)
        self.q_goal = np.array(q_goal, dtype=np.float64)
        self.scale = scale
        self.tolerance_rad = tolerance_rad
        self.setpoint = JointSetpoint()
        self._traj: JointTrajectory | JointStop | None = None
        self._t0 = 0.0
        self._stopping = False

    def _plan(self, state: RobotState) -> None:
        self._traj = JointTrajectory(state.q, self.q_goal, scale=self.scale)
        self._t0 = self.t_start
        self.setpoint.q[:] = state.q

    def update(self, t: float, state: RobotState) -> MotionStatus:
        assert self._traj is not None, "start() first"
        local = t - self._t0
        q, dq, ddq = self._traj._sample_lists(local)
        sp = self.setpoint
        sp.q[:], sp.dq[:], sp.ddq[:] = q, dq, ddq
        if local < self._traj.duration:
            if t - self.t_start > self.timeout_s:
                return self._end(MotionStatus.TIMEOUT, f"not done after {self.timeout_s:.1f} s")
            return MotionStatus.WORKING
        if self._stopping:
            return self._end(MotionStatus.STOPPED, "stopped")
        error = _max_abs_diff(self.q_goal, state.q)
        if error < self.tolerance_rad and _max_abs(state.dq) < 0.02:
            return self._end(MotionStatus.FINISHED, f"reached the goal ({error:.4f} rad)")
        if t - self.t_start > self.timeout_s:
            return self._end(
                MotionStatus.TIMEOUT,
                f"goal not reached after {self.timeout_s:.1f} s: {error:.4f} rad off",
            )
        return MotionStatus.WORKING

    def stop(self, t: float) -> None:
        if self._traj is None or self._stopping:
            return
        q, dq, ddq = self._traj.sample(t - self._t0)
        self._traj, self._t0, self._stopping = JointStop(q, dq, ddq), t, True


class LinearMotion(Motion):
    """Straight TCP line at a given speed (the paper's stepwise moves: 0.2 m/s)."""

    name = "move_linear"
    setpoint: CartesianSetpoint

    def __init__(
        self,
        goal_position: ArrayLike,
        goal_quat_xyzw: ArrayLike | None = None,
        *,
        limits: PathLimits = PathLimits(),
        position_tolerance_m: float = 2e-3,
        angle_tolerance_rad: float = 0.02,
        timeout_s: float = 15.0,
    ) -> None:
        super().__init__(timeout_s)
        self.goal_position = np.array(goal_position, dtype=np.float64)
        self.goal_quat = None if goal_quat_xyzw is None else np.array(goal_quat_xyzw, float)
        self.limits = limits
        self.position_tolerance_m = position_tolerance_m
        self.angle_tolerance_rad = angle_tolerance_rad
        self.setpoint = CartesianSetpoint()
        self.path: LinearPath | None = None
        self._stop: PathStop | None = None
        self._t_stop = 0.0

    def _plan(self, state: RobotState) -> None:
        quat = state.tcp_orientation_xyzw if self.goal_quat is None else self.goal_quat
        self.path = LinearPath(
            state.tcp_position, state.tcp_orientation_xyzw, self.goal_position, quat, self.limits
        )
        self.setpoint.position[:] = state.tcp_position
        self.setpoint.orientation_xyzw[:] = state.tcp_orientation_xyzw

    def update(self, t: float, state: RobotState) -> MotionStatus:
        path = self.path
        assert path is not None, "start() first"
        sp = self.setpoint
        if self._stop is not None:
            s, ds, _ = self._stop._sample_scalar(t - self._t_stop)
            path._pose_into(s, sp.position, sp.orientation_xyzw)
            direction = path.goal_position - path.start_position
            sp.velocity[:] = direction / max(path.length, 1e-12) * ds
            if t - self._t_stop >= self._stop.duration:
                return self._end(MotionStatus.STOPPED, "stopped")
            return MotionStatus.WORKING
        local = t - self.t_start
        path._sample_into(local, sp.position, sp.orientation_xyzw, sp.velocity)
        if local < path.duration:
            if local > self.timeout_s:
                self.residual_m = float(np.linalg.norm(path.goal_position - state.tcp_position))
                return self._end(MotionStatus.TIMEOUT, f"not done after {self.timeout_s:.1f} s")
            return MotionStatus.WORKING
        error = float(np.linalg.norm(path.goal_position - state.tcp_position))
        self.residual_m = error
        quat = state.tcp_orientation_xyzw
        if not _quat_usable(quat):
            quat_angle_between(path.goal_quat, quat)  # raises, naming the bad quaternion
        # Speed and angle only when they decide something (same numbers when they do).
        if (
            error < self.position_tolerance_m
            and float(np.linalg.norm(state.jacobian[:3] @ state.dq)) < 0.005
            and quat_angle_between(path.goal_quat, quat) < self.angle_tolerance_rad
        ):
            return self._end(MotionStatus.FINISHED, f"reached the goal ({error * 1000:.1f} mm)")
        if local > self.timeout_s:
            return self._end(
                MotionStatus.TIMEOUT,
                f"goal not reached after {self.timeout_s:.1f} s: {error * 1000:.1f} mm off",
            )
        return MotionStatus.WORKING

    def stop(self, t: float) -> None:
        if self.path is None or self._stop is not None:
            return
        _, _, _, s, ds, dds = self.path.sample(t - self.t_start)
        self._stop, self._t_stop = PathStop(s, ds, dds, self.limits), t
