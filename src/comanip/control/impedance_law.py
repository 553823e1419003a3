"""The Cartesian impedance law of Mayr and Salt-Ducaju, compiled for a 1 kHz loop.

One tick, as the reference C++ controller does it:
  1. every setpoint moves towards its target by a first-order filter (slerp for the
     orientation); a filter parameter of exactly 1 assigns the target; the nullspace
     stiffness and damping follow the stiffness filter,
  2. e = [p - p_d ; axis*angle of (q q_d^-1)], q's sign flipped first when q_d . q < 0,
  3. tau = J^T(-K e - D J dq + F) + (I - J^T pinv(J^T)) (k_ns (q_ns - q) - d_ns dq),
  4. each joint's torque moves by at most delta_tau_max from the last command.

pinv is the damped SVD pseudo-inverse (lambda = 0.2). For M = J^T that equals, exactly in
arithmetic, (J J^T + lambda^2 I)^-1 J, so the nullspace term needs one 6x6 Cholesky solve
of a vector instead of an SVD: v - J^T (J J^T + lambda^2 I)^-1 J v with v the nullspace
spring. All state lives in one float64 buffer so that a tick unboxes few arrays.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from comanip.core.dls import cholesky_solve, damped_gram_cholesky

# Offsets into the state buffer. "_T" is the target a setpoint is filtered towards.
K, K_T, D, D_T = 0, 6, 12, 18  # Cartesian stiffness and damping diagonals (6 each)
KN, KN_T, DN, DN_T = 24, 25, 26, 27  # nullspace stiffness and damping
QN, QN_T = 28, 35  # nullspace configuration (7 each)
P, P_T = 42, 45  # reference position (3 each)
QUAT, QUAT_T = 48, 52  # reference orientation, quaternion xyzw (4 each)
F, F_T = 56, 62  # commanded wrench (6 each)
TAU = 68  # last commanded torque (7)
ERR = 75  # pose error of the last tick (6)
A_NS, A_K, A_POSE, A_F = 81, 82, 83, 84  # filter steps a; exactly 1.0 means "assign"
DTAU_MAX = 85
LAMBDA2 = 86
DAMPING_FACTORS = 87  # 7: six Cartesian, then nullspace
W, V, Z, A6 = 94, 100, 107, 113  # scratch: task wrench, nullspace spring, solve, 6x6 matrix
STATE_SIZE = 149

OK = 0
NONFINITE_INPUT = 1
NONFINITE_OUTPUT = 2

_SLERP_ONE = 1.0 - np.finfo(np.float64).eps


def filter_step(update_frequency: float, filter_param: float) -> float:
    """Per-tick step a of the reference filter: a = 1/(kappa f + 1); 1.0 when p == 1."""
    if filter_param == 1.0:
        return 1.0
    kappa = -1.0 / math.log(1.0 - min(filter_param, 0.999999))
    return 1.0 / (kappa * update_frequency + 1.0)


@njit(cache=True, nogil=True, fastmath=False)
def set_stiffness_target(s: np.ndarray, stiffness: np.ndarray, nullspace: float) -> None:
    """Set the stiffness targets and the damping targets that follow from them."""
    for i in range(6):
        s[K_T + i] = stiffness[i]
        s[D_T + i] = s[DAMPING_FACTORS + i] * 2.0 * math.sqrt(stiffness[i])
    s[KN_T] = nullspace
    s[DN_T] = s[DAMPING_FACTORS + 6] * 2.0 * math.sqrt(nullspace)


@njit(cache=True, nogil=True, fastmath=False)
def set_tracking_targets(s: np.ndarray, position: np.ndarray, quat: np.ndarray,
                         velocity: np.ndarray, q_posture: np.ndarray,
                         dq_posture: np.ndarray) -> bool:
    """Targets for a moving reference (CartesianImpedanceController.track_reference); False,
    with nothing written, unless every input has its size, is finite and quat is a unit
    quaternion (to 1e-3)."""
    if (position.shape[0] != 3 or quat.shape[0] != 4 or velocity.shape[0] != 3
            or q_posture.shape[0] != 7 or dq_posture.shape[0] != 7):
        return False
    for arr in (position, quat, velocity, q_posture, dq_posture):
        for x in arr:
            if not math.isfinite(x):
                return False
    norm = math.sqrt(quat[0] ** 2 + quat[1] ** 2 + quat[2] ** 2 + quat[3] ** 2)
    if abs(norm - 1.0) > 1e-3:
        return False
    lead = s[DN] / s[KN] if s[KN] > 1e-9 else 0.0
    for i in range(3):
        s[P_T + i] = position[i]
        s[F_T + i] = s[D + i] * velocity[i]
        s[F_T + 3 + i] = 0.0
    for i in range(4):
        s[QUAT_T + i] = quat[i]
    for j in range(7):
        s[QN_T + j] = q_posture[j] + lead * dq_posture[j]
    return True


@njit(cache=True, nogil=True, fastmath=False)
def _filter(s: np.ndarray, cur: int, tgt: int, n: int, a: float) -> None:
    if a == 1.0:
        for i in range(n):
            s[cur + i] = s[tgt + i]
    else:
        for i in range(n):
            s[cur + i] = (1.0 - a) * s[cur + i] + a * s[tgt + i]


@njit(cache=True, nogil=True, fastmath=False)
def _slerp_orientation(s: np.ndarray, a: float) -> None:
    # Eigen's Quaternion::slerp, so that filtered orientations match the reference.
    if a == 1.0:
        for i in range(4):
            s[QUAT + i] = s[QUAT_T + i]
        return
    d = 0.0
    for i in range(4):
        d += s[QUAT + i] * s[QUAT_T + i]
    abs_d = abs(d)
    if abs_d >= _SLERP_ONE:
        scale0 = 1.0 - a
        scale1 = a
    else:
        theta = math.acos(abs_d)
        sin_theta = math.sin(theta)
        scale0 = math.sin((1.0 - a) * theta) / sin_theta
        scale1 = math.sin(a * theta) / sin_theta
    if d < 0.0:
        scale1 = -scale1
    for i in range(4):
        s[QUAT + i] = scale0 * s[QUAT + i] + scale1 * s[QUAT_T + i]


@njit(cache=True, nogil=True, fastmath=False)
def tick(
    s: np.ndarray,
    q: np.ndarray,
    dq: np.ndarray,
    position: np.ndarray,
    orientation: np.ndarray,
    jac: np.ndarray,
    tau_out: np.ndarray,
) -> int:
    """One control tick; writes the commanded torque to tau_out and returns a status."""
    for i in range(7):
        if not (math.isfinite(q[i]) and math.isfinite(dq[i])):
            tau_out[:] = s[TAU : TAU + 7]
            return NONFINITE_INPUT
        for r in range(6):
            if not math.isfinite(jac[r, i]):
                tau_out[:] = s[TAU : TAU + 7]
                return NONFINITE_INPUT
    for i in range(3):
        if not math.isfinite(position[i]):
            tau_out[:] = s[TAU : TAU + 7]
            return NONFINITE_INPUT
    for i in range(4):
        if not math.isfinite(orientation[i]):
            tau_out[:] = s[TAU : TAU + 7]
            return NONFINITE_INPUT

    # 1. Filters, in the reference's order. The nullspace stiffness and damping move with
    # the stiffness filter, the nullspace configuration with its own (as the reference).
    _filter(s, QN, QN_T, 7, s[A_NS])
    a = s[A_K]
    _filter(s, K, K_T, 6, a)
    _filter(s, D, D_T, 6, a)
    _filter(s, KN, KN_T, 1, a)
    _filter(s, DN, DN_T, 1, a)
    a = s[A_POSE]
    _filter(s, P, P_T, 3, a)
    _slerp_orientation(s, a)
    _filter(s, F, F_T, 6, s[A_F])

    # 2. Pose error. Orientation: q * q_d^-1 as axis-angle (Eigen's AngleAxis).
    err = s[ERR : ERR + 6]  # views of the buffer: the tick allocates nothing
    w = s[W : W + 6]
    v = s[V : V + 7]
    z = s[Z : Z + 6]
    a6 = s[A6 : A6 + 36].reshape((6, 6))
    for i in range(3):
        err[i] = position[i] - s[P + i]
    qx, qy, qz, qw = orientation[0], orientation[1], orientation[2], orientation[3]
    dx, dy, dz, dw = s[QUAT], s[QUAT + 1], s[QUAT + 2], s[QUAT + 3]
    if dx * qx + dy * qy + dz * qz + dw * qw < 0.0:
        qx, qy, qz, qw = -qx, -qy, -qz, -qw
    n2 = dx * dx + dy * dy + dz * dz + dw * dw
    ix, iy, iz, iw = -dx / n2, -dy / n2, -dz / n2, dw / n2
    ex = qw * ix + qx * iw + qy * iz - qz * iy
    ey = qw * iy - qx * iz + qy * iw + qz * ix
    ez = qw * iz + qx * iy - qy * ix + qz * iw
    ew = qw * iw - qx * ix - qy * iy - qz * iz
    vn = math.sqrt(ex * ex + ey * ey + ez * ez)
    if vn != 0.0:
        angle = 2.0 * math.atan2(vn, abs(ew))
        scale = angle / vn if ew >= 0.0 else -angle / vn
        err[3], err[4], err[5] = ex * scale, ey * scale, ez * scale
    else:
        err[3], err[4], err[5] = 0.0, 0.0, 0.0

    # 3. Task wrench w = -K e - D J dq + F, and the nullspace spring v.
    for r in range(6):
        jdq = 0.0
        for c in range(7):
            jdq += jac[r, c] * dq[c]
        w[r] = -s[K + r] * err[r] - s[D + r] * jdq + s[F + r]
    for c in range(7):
        v[c] = s[KN] * (s[QN + c] - q[c]) - s[DN] * dq[c]

    # Nullspace projection: z = (J J^T + lambda^2 I)^-1 J v by Cholesky; tau_ns = v - J^T z.
    damped_gram_cholesky(jac, s[LAMBDA2], a6)
    for r in range(6):
        acc = 0.0
        for k in range(7):
            acc += jac[r, k] * v[k]
        z[r] = acc
    cholesky_solve(a6, z)

    # 4. tau_d = J^T (w - z) + v, then the torque-rate limit against the last command.
    dmax = s[DTAU_MAX]
    for c in range(7):
        acc = v[c]
        for r in range(6):
            acc += jac[r, c] * (w[r] - z[r])
        if not math.isfinite(acc):
            tau_out[:] = s[TAU : TAU + 7]
            return NONFINITE_OUTPUT
        tau_out[c] = acc
    for c in range(7):
        delta = tau_out[c] - s[TAU + c]
        if delta > dmax:
            delta = dmax
        elif delta < -dmax:
            delta = -dmax
        s[TAU + c] += delta
        tau_out[c] = s[TAU + c]
    return OK
