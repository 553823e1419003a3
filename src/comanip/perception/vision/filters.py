"""Smoothing the wrist track: a constant-velocity Kalman filter with the camera's noise model.

An RGB-D wrist is noisy mostly along the viewing ray (stereo depth error grows with z^2)
and little across it (keypoint jitter of a few pixels), so the measurement covariance is
built in the camera frame and rotated into the base frame. A constant-velocity model
follows a moving hand without the lag of a low-pass: at 0.3 m/s a 50 ms lag alone would
be a 15 mm error.
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from comanip.core.one_euro import OneEuroFilter

Array = NDArray[np.float64]


class TrackFilter(Protocol):
    """Filters a 3-D position stream with irregular stamps."""

    def reset(self) -> None:
        """Forget the track: the next measurement starts a new one."""
        ...

    def update(self, t: float, z: Array, cov: Array) -> Array:
        """Fuse measurement z (3,) with covariance cov (3, 3) taken at t; the estimate."""
        ...

    def predict(self, t: float) -> Array | None:
        """Where the track is expected at t (None without a track)."""
        ...


class ConstantVelocityKalman:
    """Kalman filter on [position, velocity] with white-noise acceleration."""

    def __init__(self, accel_psd: float = 2.0, initial_speed_std: float = 0.5) -> None:
        """accel_psd: process noise, spectral density of acceleration [m^2/s^3]."""
        if not (math.isfinite(accel_psd) and accel_psd > 0):
            raise ValueError(f"`accel_psd` must be > 0, got {accel_psd}")
        self.q, self.v0 = accel_psd, initial_speed_std
        self.x = np.zeros(6)
        self.p = np.eye(6)
        self._t: float | None = None

    def reset(self) -> None:
        """Forget the track."""
        self._t = None

    def _predicted(self, t: float) -> tuple[Array, Array]:
        assert self._t is not None
        dt = max(t - self._t, 0.0)
        f = np.eye(6)
        f[:3, 3:] = dt * np.eye(3)
        q = self.q * np.block([[dt**3 / 3 * np.eye(3), dt**2 / 2 * np.eye(3)],
                               [dt**2 / 2 * np.eye(3), dt * np.eye(3)]])
        return f @ self.x, f @ self.p @ f.T + q

    def predict(self, t: float) -> Array | None:
        """Expected position at t."""
        return None if self._t is None else self._predicted(t)[0][:3]

    def update(self, t: float, z: Array, cov: Array) -> Array:
        """Fuse one position measurement; returns the filtered position."""
        if self._t is None:
            self.x = np.concatenate([z, np.zeros(3)])
            self.p = np.block([[cov, np.zeros((3, 3))],
                               [np.zeros((3, 3)), self.v0**2 * np.eye(3)]])
            self._t = t
            return z.copy()
        x, p = self._predicted(t)
        s = p[:3, :3] + cov
        k = np.linalg.solve(s, p[:3, :]).T  # P H^T S^-1 (S symmetric)
        self.x = x + k @ (z - x[:3])
        self.p = p - k @ p[:3, :]
        self.p = 0.5 * (self.p + self.p.T)
        self._t = t
        return self.x[:3].copy()

    @property
    def velocity(self) -> Array:
        """Estimated velocity [m/s]."""
        return self.x[3:].copy()


class OneEuroTrack:
    """The One Euro filter as a TrackFilter (ignores the covariance; predicts no motion)."""

    def __init__(self, min_cutoff_hz: float = 1.5, beta: float = 6.0,
                 derivative_cutoff_hz: float = 1.0) -> None:
        self._f = OneEuroFilter(min_cutoff_hz, beta, derivative_cutoff_hz)
        self._last: Array | None = None

    def reset(self) -> None:
        """Forget the track."""
        self._f.reset()
        self._last = None

    def update(self, t: float, z: Array, cov: Array) -> Array:
        """Filter one position."""
        self._last = self._f(t, z)
        return self._last.copy()

    def predict(self, t: float) -> Array | None:
        """The last filtered position."""
        return None if self._last is None else self._last.copy()
