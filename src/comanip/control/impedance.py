"""Cartesian impedance controller: a faithful port of Mayr and Salt-Ducaju's controller.

The numeric core is `impedance_law.tick` (compiled); this class validates parameters,
holds the state buffer and reports faults. Conventions (shared with the reference's
golden vectors): quaternions xyzw, a 6x7 geometric Jacobian at the TCP in the base frame
with rows [linear; angular], wrenches [fx, fy, fz, tx, ty, tz] in the base frame,
stiffness [tx, ty, tz, rx, ry, rz] in N/m and Nm/rad, damping D_ii = factor_i 2 sqrt(K_ii).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from comanip.control import impedance_law as law

FILTER_KEYS = ("nullspace", "stiffness", "pose", "wrench")
PINV_DAMPING = 0.2  # lambda of the reference's damped pseudo-inverse


@njit(cache=True, nogil=True)
def _all_finite(arr: np.ndarray) -> bool:
    for x in arr:
        if not math.isfinite(x):
            return False
    return True


def _vector(name: str, value: ArrayLike, size: int) -> NDArray[np.float64]:
    """Return value as a float64 vector of the given size, or raise naming the parameter."""
    # (Setters run every tick while following: a float64 vector skips the conversion.)
    if type(value) is np.ndarray and value.dtype == np.float64:
        arr = value
    else:
        arr = np.asarray(value, dtype=np.float64)
    if arr.shape != (size,):
        raise ValueError(f"`{name}` must have shape ({size},), got {arr.shape}")
    if not _all_finite(arr):
        raise ValueError(f"`{name}` must be finite, got {arr.tolist()}")
    return arr


def _non_negative(name: str, arr: NDArray[np.float64]) -> NDArray[np.float64]:
    if np.any(arr < 0.0):
        raise ValueError(f"`{name}` must be >= 0, got {arr.tolist()}")
    return arr


def _unit_quaternion(name: str, value: ArrayLike) -> NDArray[np.float64]:
    quat = _vector(name, value, 4)
    norm = math.sqrt(float(quat @ quat))
    if abs(norm - 1.0) > 1e-3:
        raise ValueError(f"`{name}` must be a unit quaternion [x, y, z, w], norm is {norm:.6f}")
    return quat


class CartesianImpedanceController:
    """Cartesian impedance control with nullspace posture, filtered setpoints and torque-rate limit.

    Every setter sets a target that the current value approaches by the reference's
    first-order filter, one step per `compute()` call (a filter parameter of 1 means the
    target is taken at once). `compute()` never returns a non-finite torque: given a
    non-finite state it returns the last command again and sets `fault`.
    """

    def __init__(
        self,
        stiffness: ArrayLike = (300.0, 300.0, 300.0, 30.0, 30.0, 30.0),
        nullspace_stiffness: float = 10.0,
        damping_factors: ArrayLike = (1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0),
        update_frequency: float = 1000.0,
        filter: Mapping[str, float] | None = None,
        max_torque_delta: float = 1.0,
    ) -> None:
        if not np.isfinite(update_frequency) or update_frequency <= 0.0:
            raise ValueError(f"`update_frequency` must be > 0 Hz, got {update_frequency}")
        if not np.isfinite(max_torque_delta) or max_torque_delta <= 0.0:
            raise ValueError(f"`max_torque_delta` must be > 0 Nm, got {max_torque_delta}")
        filters = dict.fromkeys(FILTER_KEYS, 1.0)
        for key, value in (filter or {}).items():
            if key not in filters:
                raise ValueError(f"`filter` has unknown key {key!r}; allowed: {list(FILTER_KEYS)}")
            if not (0.0 < float(value) <= 1.0):
                raise ValueError(f"`filter[{key!r}]` must be in (0, 1], got {value}")
            filters[key] = float(value)
        self.update_frequency = float(update_frequency)
        self.filter = filters

        s = np.zeros(law.STATE_SIZE)
        self._state = s
        s[law.DAMPING_FACTORS : law.DAMPING_FACTORS + 7] = _non_negative(
            "damping_factors", _vector("damping_factors", damping_factors, 7)
        )
        s[law.A_NS] = law.filter_step(self.update_frequency, filters["nullspace"])
        s[law.A_K] = law.filter_step(self.update_frequency, filters["stiffness"])
        s[law.A_POSE] = law.filter_step(self.update_frequency, filters["pose"])
        s[law.A_F] = law.filter_step(self.update_frequency, filters["wrench"])
        s[law.DTAU_MAX] = float(max_torque_delta)
        s[law.LAMBDA2] = PINV_DAMPING**2
        s[law.QUAT + 3] = s[law.QUAT_T + 3] = 1.0  # identity until a reference is set
        self.set_stiffness(stiffness, nullspace_stiffness)
        for cur, tgt, n in ((law.K, law.K_T, 6), (law.D, law.D_T, 6), (law.KN, law.KN_T, 1)):
            s[cur : cur + n] = s[tgt : tgt + n]  # the starting stiffness is current = target
        s[law.DN] = s[law.DN_T]
        self._tau_scratch = np.zeros(7)
        self.fault: str | None = None
        self.fault_count = 0

    def set_filter(self, name: str, value: float) -> None:
        """Change one filter parameter in (0, 1] at run time (it takes effect next tick)."""
        if name not in FILTER_KEYS:
            raise ValueError(f"`filter` has unknown key {name!r}; allowed: {list(FILTER_KEYS)}")
        if not (0.0 < float(value) <= 1.0):
            raise ValueError(f"`filter[{name!r}]` must be in (0, 1], got {value}")
        self.filter[name] = float(value)
        slot = {"nullspace": law.A_NS, "stiffness": law.A_K, "pose": law.A_POSE, "wrench": law.A_F}[
            name
        ]
        self._state[slot] = law.filter_step(self.update_frequency, float(value))

    # --- setpoints -------------------------------------------------------------------
    def init_reference_pose(self, position: ArrayLike, orientation_xyzw: ArrayLike) -> None:
        """Set the reference pose at once (current = target), e.g. at the measured pose."""
        self.set_reference_pose(position, orientation_xyzw)
        s = self._state
        s[law.P : law.P + 3] = s[law.P_T : law.P_T + 3]
        s[law.QUAT : law.QUAT + 4] = s[law.QUAT_T : law.QUAT_T + 4]

    def set_reference_pose(self, position: ArrayLike, orientation_xyzw: ArrayLike) -> None:
        """Set the target reference pose, approached by the pose filter."""
        s = self._state
        s[law.P_T : law.P_T + 3] = _vector("position", position, 3)
        s[law.QUAT_T : law.QUAT_T + 4] = _unit_quaternion("orientation_xyzw", orientation_xyzw)

    def track_reference(self, position: ArrayLike, orientation_xyzw: ArrayLike,
                        velocity: ArrayLike, q_posture: ArrayLike, dq_posture: ArrayLike
                        ) -> None:
        """Stream a moving reference, one call a tick (the targets of set_reference_pose,
        set_nullspace_config and apply_wrench, checked and written in one compiled pass).

        The law damps the absolute TCP velocity, so a moving reference would be trailed by
        D v / K (8 cm at 0.3 m/s and 50 N/m): the commanded wrench is the feed-forward
        D[:3] velocity (zero torque). The posture q_posture (e.g. an IK solution of the
        reference) is led by its velocity, q_ns = q_posture + (d_ns / k_ns) dq_posture, so
        that the nullspace term k_ns (q_ns - q) - d_ns dq is a PD on that trajectory instead
        of a drag on the task through the damped projector.
        """
        fast = (type(position) is np.ndarray and type(orientation_xyzw) is np.ndarray
                and type(velocity) is np.ndarray and type(q_posture) is np.ndarray
                and type(dq_posture) is np.ndarray)
        # The type() checks above narrow to ndarray; mypy does not follow them.
        if fast and law.set_tracking_targets(self._state, position, orientation_xyzw,  # type: ignore[arg-type]
                                             velocity, q_posture, dq_posture):  # type: ignore[arg-type]
            return
        # Anything else goes through the one-by-one checks, which name what is wrong.
        law.set_tracking_targets(
            self._state, _vector("position", position, 3),
            _unit_quaternion("orientation_xyzw", orientation_xyzw),
            _vector("velocity", velocity, 3), _vector("q_posture", q_posture, 7),
            _vector("dq_posture", dq_posture, 7))

    def init_nullspace_config(self, q: ArrayLike) -> None:
        """Set the nullspace configuration at once (current = target)."""
        self.set_nullspace_config(q)
        s = self._state
        s[law.QN : law.QN + 7] = s[law.QN_T : law.QN_T + 7]

    def set_nullspace_config(self, q: ArrayLike) -> None:
        """Set the target nullspace joint configuration."""
        self._state[law.QN_T : law.QN_T + 7] = _vector("q", q, 7)

    def set_stiffness(self, stiffness: ArrayLike, nullspace_stiffness: float | None = None) -> None:
        """Set target stiffness [tx, ty, tz, rx, ry, rz] (and nullspace); damping follows."""
        k = _non_negative("stiffness", _vector("stiffness", stiffness, 6))
        s = self._state
        kn = s[law.KN_T] if nullspace_stiffness is None else float(nullspace_stiffness)
        if not np.isfinite(kn) or kn < 0.0:
            raise ValueError(f"`nullspace_stiffness` must be finite and >= 0, got {kn}")
        law.set_stiffness_target(s, k, kn)

    def apply_wrench(self, wrench: ArrayLike) -> None:
        """Set the target wrench [fx, fy, fz, tx, ty, tz] (base frame) the TCP exerts."""
        self._state[law.F_T : law.F_T + 6] = _vector("wrench", wrench, 6)

    def reset_torque(self, tau: ArrayLike | None = None) -> None:
        """Set the last commanded torque that the rate limit starts from (bumpless hand-over)."""
        self._state[law.TAU : law.TAU + 7] = 0.0 if tau is None else _vector("tau", tau, 7)

    # --- the tick --------------------------------------------------------------------
    def compute(
        self,
        q: NDArray[np.float64] | Sequence[float],
        dq: NDArray[np.float64] | Sequence[float],
        position: NDArray[np.float64] | Sequence[float],
        orientation_xyzw: NDArray[np.float64] | Sequence[float],
        jacobian: NDArray[np.float64] | Sequence[Sequence[float]],
        out: NDArray[np.float64] | None = None,
    ) -> NDArray[np.float64]:
        """Commanded joint torque (7,) on top of gravity compensation for the measured state."""
        q, dq = np.asarray(q, np.float64), np.asarray(dq, np.float64)
        position = np.asarray(position, np.float64)
        orientation_xyzw = np.asarray(orientation_xyzw, np.float64)
        jacobian = np.asarray(jacobian, np.float64)
        if (
            q.shape != (7,)
            or dq.shape != (7,)
            or position.shape != (3,)
            or orientation_xyzw.shape != (4,)
            or jacobian.shape != (6, 7)
        ):
            raise ValueError(
                "compute() needs q (7,), dq (7,), position (3,), orientation_xyzw (4,), "
                f"jacobian (6, 7); got {q.shape}, {dq.shape}, {position.shape}, "
                f"{orientation_xyzw.shape}, {jacobian.shape}"
            )
        tau = self._tau_scratch if out is None else out
        status = law.tick(self._state, q, dq, position, orientation_xyzw, jacobian, tau)
        if status != law.OK:
            self.fault = (
                "non-finite state: holding the last command"
                if status == law.NONFINITE_INPUT
                else "non-finite torque: holding the last command"
            )
            self.fault_count += 1
        else:
            self.fault = None
        return tau.copy() if out is None else tau

    # --- read-outs -------------------------------------------------------------------
    @property
    def max_torque_delta(self) -> float:
        """Largest change of each joint's torque per tick [Nm]."""
        return float(self._state[law.DTAU_MAX])

    def _read(self, start: int, n: int) -> NDArray[np.float64]:
        return self._state[start : start + n].copy()

    @property
    def pose_error(self) -> NDArray[np.float64]:
        """Pose error [position; axis*angle] (6,) of the last compute()."""
        return self._read(law.ERR, 6)

    @property
    def stiffness(self) -> NDArray[np.float64]:
        """Current (filtered) Cartesian stiffness diagonal (6,)."""
        return self._read(law.K, 6)

    @property
    def stiffness_target(self) -> NDArray[np.float64]:
        """Target Cartesian stiffness diagonal (6,)."""
        return self._read(law.K_T, 6)

    @property
    def damping(self) -> NDArray[np.float64]:
        """Current Cartesian damping diagonal (6,)."""
        return self._read(law.D, 6)

    @property
    def nullspace_stiffness(self) -> float:
        """Current nullspace stiffness."""
        return float(self._state[law.KN])

    @property
    def nullspace_damping(self) -> float:
        """Current nullspace damping."""
        return float(self._state[law.DN])

    @property
    def reference_position(self) -> NDArray[np.float64]:
        """Current (filtered) reference position (3,)."""
        return self._read(law.P, 3)

    @property
    def reference_orientation(self) -> NDArray[np.float64]:
        """Current (filtered) reference orientation, quaternion xyzw (4,)."""
        return self._read(law.QUAT, 4)

    @property
    def reference_position_target(self) -> NDArray[np.float64]:
        """Target reference position (3,)."""
        return self._read(law.P_T, 3)

    @property
    def last_torque(self) -> NDArray[np.float64]:
        """Last commanded torque (7,), which the rate limit is applied against."""
        return self._read(law.TAU, 7)
