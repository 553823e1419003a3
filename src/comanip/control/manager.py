"""Controller manager: the active controller, the running motion, bumpless switching.

Two controllers, named as the paper's voice commands name them: "compliance" (the
Cartesian impedance controller) and "position" (the joint trajectory controller). A
motion's setpoint reaches whichever is active: joint setpoints go to the impedance
controller as the FK pose (and as its nullspace configuration), Cartesian setpoints go to
the joint controller through differential IK. Cartesian setpoints in compliance mode also
run through the IK so that the nullspace configuration follows the motion: a stale
nullspace posture leaks through the damped projector and pulls the TCP off its reference.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from comanip.control.impedance import CartesianImpedanceController
from comanip.control.joint_trajectory import JointTrajectoryController, _rate_limit
from comanip.control.motions import (
    CartesianSetpoint,
    JointSetpoint,
    Motion,
    MotionResult,
    MotionStatus,
)
from comanip.core.dls import dls_velocity, pose_error
from comanip.errors import ComanipError
from comanip.robot import fr3
from comanip.robot.backend import RobotState
from comanip.robot.kinematics import ArmModel

Array = NDArray[np.float64]
CONTROLLER_NAMES = ("compliance", "position")


class ControllerError(ComanipError):
    """A controller request that cannot be carried out."""


@njit(cache=True, nogil=True)
def _clip(x: float, lo: float, hi: float) -> float:
    """np.clip of one value (NaN stays NaN)."""
    if x != x:
        return x
    x = x if x > lo else lo
    return x if x < hi else hi


# Layout of DifferentialIK's scratch buffer (one array, so the kernel unboxes one).
_ERR, _V, _POSTURE, _DQ, _QUAT, _JAC, _WORK, _SCRATCH = 0, 6, 12, 19, 26, 30, 72, 120
_LIMITS = np.stack([fr3.DQ_MAX, fr3.Q_MIN, fr3.Q_MAX]).astype(np.float64)


@njit(cache=True, nogil=True)
def _track_step(
    jac_full: np.ndarray,
    tcp: np.ndarray,
    wxyz: np.ndarray,
    p_des: np.ndarray,
    q_des: np.ndarray,
    velocity: np.ndarray,
    q_posture: np.ndarray,
    limits: np.ndarray,
    posture_gain: float,
    inv_dt: float,
    dt: float,
    damping2: float,
    scratch: np.ndarray,
    q: np.ndarray,
    dq_state: np.ndarray,
) -> None:
    """`DifferentialIK.track` after the arm's kinematics at q: the same operations in the
    same order, so the same numbers. limits rows: DQ_MAX, Q_MIN, Q_MAX."""
    err = scratch[_ERR : _ERR + 6]
    v = scratch[_V : _V + 6]
    posture = scratch[_POSTURE : _POSTURE + 7]
    dq = scratch[_DQ : _DQ + 7]
    quat = scratch[_QUAT : _QUAT + 4]
    jac = scratch[_JAC : _JAC + 42].reshape((6, 7))
    work = scratch[_WORK : _WORK + 48]
    sign = -1.0 if wxyz[0] < 0.0 else 1.0  # ArmModel.tcp_pose's w >= 0
    quat[0] = wxyz[1] * sign
    quat[1] = wxyz[2] * sign
    quat[2] = wxyz[3] * sign
    quat[3] = wxyz[0] * sign
    for r in range(6):
        for c in range(7):
            jac[r, c] = jac_full[r, c]
    pose_error(p_des, q_des, tcp, quat, err)
    for i in range(6):
        v[i] = err[i] * inv_dt
    for i in range(3):
        v[i] += velocity[i]
    for i in range(7):
        posture[i] = (q_posture[i] - q[i]) * posture_gain
    dls_velocity(jac, v, posture, damping2, work, dq)
    for i in range(7):
        dq[i] = _clip(dq[i], -limits[0, i], limits[0, i])
        q[i] = _clip(q[i] + dq[i] * dt, limits[1, i], limits[2, i])
        dq_state[i] = dq[i]


def _scale_setpoint(sp: JointSetpoint | CartesianSetpoint, scale: float, rate: float) -> None:
    """A setpoint of a motion whose clock runs at `scale`, changing at `rate` [1/s]:
    q(s(t)) has velocity q' s and acceleration q'' s^2 + q' ds/dt."""
    if isinstance(sp, JointSetpoint):
        sp.ddq *= scale * scale
        sp.ddq += sp.dq * rate
        sp.dq *= scale
    else:
        sp.velocity *= scale


def _f64(a: ArrayLike) -> Array:
    return a if type(a) is np.ndarray and a.dtype == np.float64 else np.asarray(a, np.float64)


class DifferentialIK:
    """Streams a joint setpoint that tracks a Cartesian setpoint (damped least squares)."""

    def __init__(
        self, arm: ArmModel, dt: float, damping: float = 0.05, posture_gain: float = 1.0
    ) -> None:
        self.arm, self.dt = arm, dt
        self.damping2 = damping**2
        self.posture_gain = posture_gain
        self.q = np.zeros(7)
        self.dq = np.zeros(7)
        self.q_posture = np.array(fr3.HOME_Q)
        self._scratch = np.zeros(_SCRATCH)
        sc = self._scratch
        self._err = sc[_ERR : _ERR + 6]
        self._v = sc[_V : _V + 6]
        self._posture = sc[_POSTURE : _POSTURE + 7]
        self._dq = sc[_DQ : _DQ + 7]
        self._jac = sc[_JAC : _JAC + 42].reshape(6, 7)

    def reset(self, q: ArrayLike) -> None:
        """Start from configuration q at rest, keeping q as the preferred posture."""
        self.q[:] = q
        self.dq[:] = 0.0
        self.q_posture[:] = q

    def track(self, sp: CartesianSetpoint) -> None:
        """One tick: move q towards the setpoint pose with the setpoint velocity."""
        arm = self.arm
        arm._update_q(self.q)
        wxyz = arm._tcp_quat_wxyz()
        jac_full = arm._jacobian_full()
        _track_step(
            jac_full, arm._tcp_xpos, wxyz, _f64(sp.position), _f64(sp.orientation_xyzw),
            _f64(sp.velocity), self.q_posture, _LIMITS, self.posture_gain, 1.0 / self.dt,
            self.dt, self.damping2, self._scratch, self.q, self.dq,
        )


class ControllerManager:
    """Owns both controllers; one is active; motions feed it setpoints tick by tick."""

    def __init__(
        self,
        impedance: CartesianImpedanceController | None = None,
        joint: JointTrajectoryController | None = None,
        *,
        dt: float = 0.001,
        active: str = "position",
    ) -> None:
        self.arm = ArmModel()
        self.impedance = impedance or CartesianImpedanceController()
        self.joint = joint or JointTrajectoryController(arm=ArmModel(), dt=dt)
        self.dt = dt
        self.ik = DifferentialIK(self.arm, dt)
        self._check_name(active)
        self.active = active
        self.motion: Motion | None = None
        self.last_result: MotionResult | None = None
        self._tau = np.zeros(7)
        # Joint torque added to the impedance controller's output (e.g. friction
        # feed-forward while following a moving reference); zero unless a node sets it.
        self.feedforward = np.zeros(7)
        # The safety layer's speed scale: the running motion's own clock advances at this
        # rate, so 0 pauses it on its path (holding the setpoint) and a negative value backs
        # it along the path; velocities and accelerations are scaled with it.
        self.speed_scale = 1.0
        self._motion_t = 0.0
        self._last_t = 0.0
        self._stopping = False
        self._last_scale = 1.0
        # TCP speed [m/s] the running motion asks for at scale 1 (0 without a motion): the
        # safety layer slows the motion's clock where this exceeds its TCP speed limit.
        self.nominal_speed = 0.0
        self._v3 = np.zeros(3)
        self._fk = ArmModel()
        self._started = False

    @staticmethod
    def _check_name(name: str) -> None:
        if name not in CONTROLLER_NAMES:
            raise ControllerError(f"unknown controller {name!r}; known: {list(CONTROLLER_NAMES)}")

    @property
    def last_torque(self) -> Array:
        """The last torque the manager commanded (7,)."""
        return self._tau.copy()

    def _seed(self, name: str, state: RobotState) -> None:
        # Bumpless: the new controller starts from the measured pose and the last torque,
        # and its torque-rate limit spreads any difference over several ticks.
        if name == "compliance":
            imp = self.impedance
            imp.init_reference_pose(state.tcp_position, state.tcp_orientation_xyzw)
            imp.init_nullspace_config(state.q)
            imp.reset_torque(self._tau)
        else:
            self.joint.activate(state, self._tau)

    def switch(self, name: str, state: RobotState) -> None:
        """Activate a controller, bumplessly; a running motion is stopped first."""
        self._check_name(name)
        if self.motion is not None:
            self.cancel(state, "controller switched")
        self.active = name
        self._seed(name, state)

    def start(self, motion: Motion, state: RobotState) -> None:
        """Start a motion from the measured state (a running one is replaced)."""
        if self.motion is not None:
            self.cancel(state, f"replaced by {motion.name}")
        motion.start(state.t, state)
        self.ik.reset(state.q)
        self.motion = motion
        self._motion_t = self._last_t = state.t
        self._stopping = False
        self._last_scale = self.speed_scale

    def stop(self, t: float) -> None:
        """Bring the running motion to a jerk-limited stop (planned on its own clock)."""
        if self.motion is not None:
            self.motion.stop(self._motion_t)
            self._stopping = True

    def cancel(self, state: RobotState, reason: str) -> None:
        """End the running motion at once and hold the measured pose."""
        if self.motion is not None:
            self.motion.status, self.motion.message = MotionStatus.FAILED, reason
            self.last_result = self.motion.result(state.t)
            self.motion = None
        self.hold(state)

    def hold(self, state: RobotState) -> None:
        """Hold the measured pose with the active controller (stiffness unchanged)."""
        if self.active == "compliance":
            self.impedance.set_reference_pose(state.tcp_position, state.tcp_orientation_xyzw)
            self.impedance.set_nullspace_config(state.q)
        else:
            self.joint.hold(state.q)

    def update(self, state: RobotState, out: Array | None = None) -> Array:
        """One tick: advance the motion, route its setpoint, compute the torque."""
        if not self._started:
            self._seed(self.active, state)
            self._started = True
        motion = self.motion
        if motion is not None and self._stopping and self.speed_scale <= 0.0:
            # Told to stop while paused: the arm already rests on the setpoint, which stays.
            motion.status, motion.message = MotionStatus.STOPPED, "stopped"
            self.last_result = motion.result(state.t)
            self.motion = motion = None
        if motion is not None and self.speed_scale == 0.0 == self._last_scale:
            # Paused: the setpoint stays as it is (tracking it again would let the IK's
            # posture term wander in the nullspace, which the damping leaks to the TCP).
            self.nominal_speed = 0.0
        elif motion is not None:
            scale = self.speed_scale
            elapsed = state.t - self._last_t
            self._motion_t = max(motion.t_start, self._motion_t + scale * elapsed)
            status = motion.update(self._motion_t, state)
            self.nominal_speed = self._setpoint_speed(motion.setpoint, state)
            if scale != 1.0 or self._last_scale != 1.0:
                rate = (scale - self._last_scale) / elapsed if elapsed > 0.0 else 0.0
                _scale_setpoint(motion.setpoint, scale, rate)
            self._last_scale = scale
            self._route(motion.setpoint)
            if status.done:
                self.last_result = motion.result(state.t)
                self.motion = None
                if status in (MotionStatus.FAILED, MotionStatus.TIMEOUT):
                    self.hold(state)
        else:
            self.nominal_speed = 0.0
        self._last_t = state.t
        tau = self._tau if out is None else out
        if self.active == "compliance":
            self.impedance.compute(
                state.q,
                state.dq,
                state.tcp_position,
                state.tcp_orientation_xyzw,
                state.jacobian,
                out=tau,
            )
            tau += self.feedforward
            if out is not None and self.feedforward.any():
                # The law limits the rate of its own torque; the sum with the feed-forward
                # must keep the same limit (Franka's 1000 Nm/s), or the robot clips it.
                _rate_limit(tau, self._tau, self.impedance.max_torque_delta, tau)
        else:
            self.joint.compute(state, tau)
        if out is not None:
            self._tau[:] = out
        return tau

    def _setpoint_speed(self, sp: JointSetpoint | CartesianSetpoint, state: RobotState) -> float:
        """TCP speed of a setpoint [m/s]; a joint one through the measured Jacobian."""
        v = self._v3
        if isinstance(sp, JointSetpoint):
            np.dot(state.jacobian[:3], sp.dq, out=v)
        else:
            v[:] = sp.velocity
        return float(np.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]))

    def _route(self, sp: JointSetpoint | CartesianSetpoint) -> None:
        if isinstance(sp, JointSetpoint):
            if self.active == "position":
                self.joint.set_setpoint(sp.q, sp.dq, sp.ddq)
            else:
                self._fk._update_q(sp.q)
                position, quat = self._fk.tcp_pose()
                self.impedance.set_reference_pose(position, quat)
                self.impedance.set_nullspace_config(sp.q)
            return
        self.ik.track(sp)
        if self.active == "position":
            self.joint._stream(self.ik.q, self.ik.dq)  # ddq zero
        else:
            self.impedance.set_reference_pose(sp.position, sp.orientation_xyzw)
            self.impedance.set_nullspace_config(self.ik.q)
