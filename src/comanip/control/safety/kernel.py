"""The per-tick torque filter of the safety layer, compiled: nothing reaches the motors
that is not finite, inside the joint, speed, workspace and torque limits.

One call per tick, after the controllers and before the backend, in this order:
  1. a non-finite controller torque (or state) is replaced by the last safe torque,
  2. joint-range margins: a spring-damper pushes a joint back out of its soft zone,
  3. joint velocity: damping on the part of |dq| above the limit,
  4. TCP speed: a Cartesian brake, J^T F, on the part of the speed above the limit,
  5. workspace box: a soft wall, J^T F, outside the box,
  6. torque rate against the last safe torque, then the torque limit.
It also measures the manipulability sqrt(det(J J^T)) for the singularity guard. The
result is a bit mask of what acted; `values` holds the numbers behind each bit.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# Parameter buffer offsets.
TAU_MAX, DTAU, Q_LO, Q_HI, K_REP, D_REP = 0, 7, 8, 15, 22, 29
DQ_LIM, C_DQ, V_LIM, C_V, F_BRAKE = 30, 37, 38, 39, 40
BOX_LO, BOX_HI, K_WALL, D_WALL, F_WALL = 41, 44, 47, 48, 49
PARAM_SIZE = 50

# Bits of the returned mask (and the matching slots of `values`).
NONFINITE = 1  # values: how many torque entries were not finite
JOINT_LIMIT = 2  # values: deepest intrusion into a joint's soft zone [rad]
JOINT_VELOCITY = 4  # values: largest |dq| / limit
TCP_SPEED = 8  # values: TCP speed [m/s]
WORKSPACE = 16  # values: deepest penetration of the box wall [m]
TORQUE = 32  # values: largest |tau| / limit before the clamp
TORQUE_RATE = 64  # values: largest torque step before the rate limit [Nm]
NONFINITE_STATE = 128  # values: (unused) the measured state was not finite
BITS = (NONFINITE, JOINT_LIMIT, JOINT_VELOCITY, TCP_SPEED, WORKSPACE, TORQUE, TORQUE_RATE,
        NONFINITE_STATE)
V_MANIPULABILITY, V_SPEED = 8, 9  # measured every tick
VALUES_SIZE = 10
SCRATCH_SIZE = 36 + 3 + 3  # J J^T, TCP velocity, Cartesian force

TAPER_FROM = 0.7  # of the joint speed limit: where the accelerating torque starts to go
_RATE_EPS = 1e-9  # Nm: the controllers' own rate limit lands exactly on the same step


@njit(cache=True, nogil=True)
def _manipulability(jac: np.ndarray, a: np.ndarray) -> float:
    """sqrt(det(J J^T)) by an in-place Cholesky of the 6x6 Gram matrix (0 if singular)."""
    for r in range(6):
        for c in range(r + 1):
            s = 0.0
            for k in range(7):
                s += jac[r, k] * jac[c, k]
            a[r * 6 + c] = s
    det = 1.0
    for j in range(6):
        d = a[j * 6 + j]
        for k in range(j):
            d -= a[j * 6 + k] * a[j * 6 + k]
        if not d > 0.0:
            return 0.0
        det *= d
        ljj = math.sqrt(d)
        a[j * 6 + j] = ljj
        for i in range(j + 1, 6):
            s = a[i * 6 + j]
            for k in range(j):
                s -= a[i * 6 + k] * a[j * 6 + k]
            a[i * 6 + j] = s / ljj
    return math.sqrt(det)


@njit(cache=True, nogil=True)
def _add_jt_force(jac: np.ndarray, force: np.ndarray, tau: np.ndarray) -> None:
    for i in range(7):
        tau[i] += jac[0, i] * force[0] + jac[1, i] * force[1] + jac[2, i] * force[2]


@njit(cache=True, nogil=True)
def filter_torque(
    tau_in: np.ndarray,
    q: np.ndarray,
    dq: np.ndarray,
    jac: np.ndarray,
    tcp: np.ndarray,
    last: np.ndarray,
    p: np.ndarray,
    scratch: np.ndarray,
    values: np.ndarray,
    out: np.ndarray,
) -> int:
    """Filter one tick's torque into out (7,) and make it the new `last`; returns the mask."""
    mask = 0
    for i in range(V_MANIPULABILITY):  # the measurements keep their last value on a bad tick
        values[i] = 0.0
    finite_state = True
    for i in range(7):
        if not (math.isfinite(q[i]) and math.isfinite(dq[i])):
            finite_state = False
        for r in range(6):
            if not math.isfinite(jac[r, i]):
                finite_state = False
    for i in range(3):
        if not math.isfinite(tcp[i]):
            finite_state = False
    bad = 0
    for i in range(7):
        out[i] = tau_in[i]
        if not math.isfinite(tau_in[i]):
            bad += 1
    if bad or not finite_state:
        # No torque to trust (or no state to shape one with): the last safe torque again.
        for i in range(7):
            out[i] = last[i]
        values[0] = bad
        return (NONFINITE if bad else 0) | (0 if finite_state else NONFINITE_STATE)

    values[V_MANIPULABILITY] = _manipulability(jac, scratch)
    v = scratch[36:39]
    f = scratch[39:42]
    speed2 = 0.0
    for r in range(3):
        s = 0.0
        for k in range(7):
            s += jac[r, k] * dq[k]
        v[r] = s
        speed2 += s * s
    speed = math.sqrt(speed2)
    values[V_SPEED] = speed

    # 1b. From TAPER_FROM of any joint's speed limit the whole controller torque tapers
    # off, to none at the limit: a joint is also spun up by the others' torques through
    # the arm's inertia, and the torque-rate limit downstream needs ticks to take a
    # clamped torque away, so cutting only that joint's torque at its limit overshoots.
    keep = 1.0
    for i in range(7):
        ratio = abs(dq[i]) / p[DQ_LIM + i]
        if ratio > TAPER_FROM:
            k = (1.0 - ratio) / (1.0 - TAPER_FROM)
            keep = min(keep, k if k > 0.0 else 0.0)
    if keep < 1.0:
        for i in range(7):
            out[i] *= keep

    # 2. joint-range margins
    for i in range(7):
        lo, hi = p[Q_LO + i], p[Q_HI + i]
        if q[i] < lo:
            depth = lo - q[i]
            toward = dq[i] if dq[i] < 0.0 else 0.0
            out[i] += p[K_REP + i] * depth - p[D_REP] * toward
        elif q[i] > hi:
            depth = q[i] - hi
            toward = dq[i] if dq[i] > 0.0 else 0.0
            out[i] -= p[K_REP + i] * depth + p[D_REP] * toward
        else:
            continue
        mask |= JOINT_LIMIT
        if depth > values[1]:
            values[1] = depth

    # 3. joint velocity: above the limit the excess is damped (the taper is step 1b).
    for i in range(7):
        lim = p[DQ_LIM + i]
        ratio = abs(dq[i]) / lim
        if ratio > 1.0:
            excess = dq[i] - lim if dq[i] > 0.0 else dq[i] + lim
            out[i] -= p[C_DQ] * excess
            mask |= JOINT_VELOCITY
            if ratio > values[2]:
                values[2] = ratio

    # 4. TCP speed
    v_lim = p[V_LIM]
    if speed > v_lim:
        mag = p[C_V] * (speed - v_lim)
        if mag > p[F_BRAKE]:
            mag = p[F_BRAKE]
        for r in range(3):
            f[r] = -mag * v[r] / speed
        _add_jt_force(jac, f, out)
        mask |= TCP_SPEED
        values[3] = speed

    # 5. workspace box
    wall = False
    for r in range(3):
        x, lo, hi = tcp[r], p[BOX_LO + r], p[BOX_HI + r]
        if x < lo:
            depth = lo - x
            out_v = -v[r] if v[r] < 0.0 else 0.0
            f[r] = p[K_WALL] * depth + p[D_WALL] * out_v
        elif x > hi:
            depth = x - hi
            out_v = v[r] if v[r] > 0.0 else 0.0
            f[r] = -(p[K_WALL] * depth + p[D_WALL] * out_v)
        else:
            f[r] = 0.0
            continue
        wall = True
        if f[r] > p[F_WALL]:
            f[r] = p[F_WALL]
        elif f[r] < -p[F_WALL]:
            f[r] = -p[F_WALL]
        if depth > values[4]:
            values[4] = depth
    if wall:
        _add_jt_force(jac, f, out)
        mask |= WORKSPACE

    # 6. torque rate against the last safe torque, then the torque limit (the clamp moves
    # the torque towards the last one, so both hold afterwards)
    dmax = p[DTAU]
    for i in range(7):
        step = out[i] - last[i]
        if abs(step) > dmax + _RATE_EPS:
            mask |= TORQUE_RATE
            if abs(step) > values[6]:
                values[6] = abs(step)
            out[i] = last[i] + (dmax if step > 0.0 else -dmax)
        lim = p[TAU_MAX + i]
        ratio = abs(out[i]) / lim
        if ratio > 1.0:
            mask |= TORQUE
            if ratio > values[5]:
                values[5] = ratio
            out[i] = lim if out[i] > 0.0 else -lim
    for i in range(7):
        last[i] = out[i]
    return mask
