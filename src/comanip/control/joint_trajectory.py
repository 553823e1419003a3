"""Joint trajectory controller: effort PID around a joint setpoint, with feed-forward.

tau = Kp (q_d - q) + Kd (dq_d - dq) + I + M(q) ddq_d, on top of the robot's gravity
compensation, with the same per-tick torque-rate limit as the impedance controller so
that switching to it is bumpless. Kp and Kd are the paper's (ROS 2
joint_trajectory_controller effort interface on the FR3).

I = integral of Ki (q_d - q) dt, clamped to +-INTEGRAL_CLAMP_NM: the load the gravity
model does not know (the ply's weight and pull on the gripper, 8-15 N) and the joints'
dry friction (1.1 Nm) would otherwise leave load / Kp of error, 4-5 mm at the TCP, where
the real FR3 (the payload in its gravity model, a stiffer joint loop) ends well under a
millimetre off.
"""

from __future__ import annotations

import math
from typing import TypeGuard

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from comanip.robot.backend import RobotState
from comanip.robot.kinematics import ArmModel

Array = NDArray[np.float64]

PAPER_KP = (600.0, 600.0, 600.0, 600.0, 250.0, 150.0, 50.0)
PAPER_KD = (30.0, 30.0, 30.0, 30.0, 10.0, 10.0, 5.0)
# Ki = Kp / INTEGRAL_TIME_S: the integral takes over a steady load in about this time, so
# a step's last millimetres close within ~1 s of its trajectory's end. The loop
# I s^3 + Kd s^2 + Kp s + Ki is stable for Ti > I / Kd: 0.13 s for the largest inertia of
# joints 1-2 (3.8 kg m^2, the arm stretched out); 0.25 s keeps twice that.
INTEGRAL_TIME_S = 0.25
# Anti-windup: the integral torque's bound [Nm]. Above the load it must hold (15 N pulling
# on the gripper needs up to 7 Nm on joints 1-4 and 2 Nm on the wrist; trials peak at 4.0
# and 1.4 Nm), small against the torque limits (87 / 12 Nm): a blocked motion pushes
# with this much more and no more.
INTEGRAL_CLAMP_NM = (10.0, 10.0, 10.0, 10.0, 4.0, 4.0, 4.0)
# A joint integrates only while slower than this [rad/s] (a joint motion's "at rest"):
# learning a moving joint's friction, which reverses at a stop, made the arm rebound at
# 35 mm/s after a safety stop from 0.2 m/s, where the PD's catch-up is 26 mm/s.
STILL_RAD_S = 0.02


@njit(cache=True, nogil=True)
def _pid(
    kp: np.ndarray,
    kd: np.ndarray,
    ki_dt: np.ndarray,
    i_max: np.ndarray,
    integral: np.ndarray,
    q_d: np.ndarray,
    dq_d: np.ndarray,
    ddq_d: np.ndarray,
    q: np.ndarray,
    dq: np.ndarray,
    tau: np.ndarray,
) -> bool:
    """tau = kp (q_d - q) + kd (dq_d - dq) + integral; returns whether ddq_d has a non-zero
    entry. A joint's integral advances by ki dt (q_d - q), clamped to +-i_max, while the
    joint is still (|dq| < STILL_RAD_S): a load shows as a standing error, while a moving
    joint's error is tracking lag and friction, which reverse when it stops."""
    for i in range(7):
        e = q_d[i] - q[i]
        acc = integral[i] + ki_dt[i] * e
        # False for a NaN: a non-finite state leaves the integral as it was.
        if abs(dq[i]) < STILL_RAD_S and math.isfinite(acc):
            acc = acc if acc > -i_max[i] else -i_max[i]
            integral[i] = acc if acc < i_max[i] else i_max[i]
        tau[i] = kp[i] * e + kd[i] * (dq_d[i] - dq[i]) + integral[i]
    for i in range(7):
        if ddq_d[i] != 0.0:
            return True
    return False


@njit(cache=True, nogil=True)
def _rate_limit(tau: np.ndarray, last: np.ndarray, dmax: float, out: np.ndarray) -> None:
    """out = last + clip(tau - last, -dmax, dmax) (np.clip's NaN rules), and last takes
    it; a non-finite tau gives the last command instead (last unchanged)."""
    for i in range(7):
        if not math.isfinite(tau[i]):
            for j in range(7):
                out[j] = last[j]
            return
    for i in range(7):
        delta = tau[i] - last[i]
        if delta == delta:  # NaN stays NaN, as in np.clip
            delta = delta if delta > -dmax else -dmax
            delta = delta if delta < dmax else dmax
        last[i] += delta
        out[i] = last[i]


@njit(cache=True, nogil=True)
def _copy_setpoint(
    q_d: np.ndarray,
    dq_d: np.ndarray,
    ddq_d: np.ndarray,
    q: np.ndarray,
    dq: np.ndarray,
    ddq: np.ndarray,
    zero_ddq: bool,
) -> None:
    for i in range(7):
        q_d[i] = q[i]
        dq_d[i] = dq[i]
        ddq_d[i] = 0.0 if zero_ddq else ddq[i]


def _is_vector7(a: object) -> TypeGuard[Array]:
    return type(a) is np.ndarray and a.dtype == np.float64 and a.shape == (7,)


class JointTrajectoryController:
    """Tracks a joint setpoint (q_d, dq_d, ddq_d) streamed by a motion, or holds one."""

    def __init__(
        self,
        kp: ArrayLike = PAPER_KP,
        kd: ArrayLike = PAPER_KD,
        arm: ArmModel | None = None,
        max_torque_delta: float = 1.0,
        *,
        integral_time_s: float | None = INTEGRAL_TIME_S,
        integral_clamp: ArrayLike = INTEGRAL_CLAMP_NM,
        dt: float = 0.001,
    ) -> None:
        self.kp = np.asarray(kp, dtype=np.float64)
        self.kd = np.asarray(kd, dtype=np.float64)
        # None: no integral action (a plain PD).
        if integral_time_s is not None and not integral_time_s > 0.0:
            raise ValueError(f"`integral_time_s` must be > 0 s or None, got {integral_time_s}")
        if not dt > 0.0:
            raise ValueError(f"`dt` must be > 0 s, got {dt}")
        self.integral_clamp = np.asarray(integral_clamp, dtype=np.float64)
        self.integral = np.zeros(7)  # I [Nm]
        for name, gains in (("kp", self.kp), ("kd", self.kd),
                            ("integral_clamp", self.integral_clamp)):
            if gains.shape != (7,) or np.any(gains < 0) or not np.all(np.isfinite(gains)):
                raise ValueError(f"`{name}` must be 7 finite gains >= 0, got {gains.tolist()}")
        ki = 0.0 if integral_time_s is None else 1.0 / integral_time_s
        self.ki_dt = self.kp * (ki * dt)  # the integral's increment per tick and rad
        if not max_torque_delta > 0.0:
            raise ValueError(f"`max_torque_delta` must be > 0 Nm, got {max_torque_delta}")
        self.max_torque_delta = float(max_torque_delta)
        self.arm = arm  # for the inertial feed-forward; None disables it
        self.q_d = np.zeros(7)
        self.dq_d = np.zeros(7)
        self.ddq_d = np.zeros(7)
        self._tau = np.zeros(7)
        self._scratch = np.zeros(7)
        self._ff = np.zeros(7)
        self._m = np.zeros((7, 7))

    def activate(self, state: RobotState, last_tau: ArrayLike) -> None:
        """Hold the measured configuration; the torque starts from the last command.

        The integral starts at the last command (clamped): at rest that is the load the
        last controller held, so the arm neither sags nor jumps while it would refill."""
        self.hold(state.q)
        self._tau[:] = np.asarray(last_tau, dtype=np.float64)
        np.clip(self._tau, -self.integral_clamp, self.integral_clamp, out=self.integral)
        if not np.all(np.isfinite(self.integral)):
            self.integral[:] = 0.0

    def hold(self, q: ArrayLike) -> None:
        """Hold q at rest. The integral stays: it is the load, which a new setpoint
        does not change (a reset would give back the steady-state error at every step)."""
        self.set_setpoint(q, np.zeros(7), np.zeros(7))

    def set_setpoint(self, q: ArrayLike, dq: ArrayLike, ddq: ArrayLike) -> None:
        """Set this tick's desired position, velocity and acceleration."""
        if _is_vector7(q) and _is_vector7(dq) and _is_vector7(ddq):
            # The streaming case (a motion's setpoint buffers): one compiled copy.
            _copy_setpoint(self.q_d, self.dq_d, self.ddq_d, q, dq, ddq, False)
            return
        self.q_d[:] = q
        self.dq_d[:] = dq
        self.ddq_d[:] = ddq

    def _stream(self, q: Array, dq: Array) -> None:
        """set_setpoint(q, dq, zeros) for float64 (7,) arrays (the control path's)."""
        if _is_vector7(q) and _is_vector7(dq):
            _copy_setpoint(self.q_d, self.dq_d, self.ddq_d, q, dq, self.ddq_d, True)
        else:
            self.set_setpoint(q, dq, np.zeros(7))

    def compute(self, state: RobotState, out: Array) -> Array:
        """Commanded torque for the measured state, rate-limited against the last command."""
        tau = self._scratch
        accelerating = _pid(self.kp, self.kd, self.ki_dt, self.integral_clamp, self.integral,
                            self.q_d, self.dq_d, self.ddq_d, state.q, state.dq, tau)
        if self.arm is not None and accelerating:
            self.arm._update_q(state.q)
            self.arm.mass_matrix(out=self._m)
            np.dot(self._m, self.ddq_d, out=self._ff)
            tau += self._ff
        # A non-finite torque holds the last command rather than send a NaN.
        _rate_limit(tau, self._tau, self.max_torque_delta, out)
        return out
