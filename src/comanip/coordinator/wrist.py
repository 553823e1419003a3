"""Wrist following: from wrist detections to a safe, rate-limited impedance reference.

The paper sets the reference to (wrist - offset) once per camera frame, unfiltered. Here
a detection is accepted only if it is fresh and physically possible (no jump a hand cannot
make); the reference moves towards the target no faster than a set speed; with no good
detection the reference holds, and following resumes by itself when detections are good
again (a new track is accepted after a few consistent frames).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import NDArray

from comanip.coordinator.config import NodeConfig
from comanip.core.messages import WristPose
from comanip.core.one_euro import OneEuroFilter

Array = NDArray[np.float64]


class FollowState(enum.StrEnum):
    """What the follower does with the reference."""

    WAITING = "waiting"  # no detection yet
    FOLLOWING = "following"
    HOLDING_STALE = "holding_stale"  # detections too old or missing
    HOLDING_JUMP = "holding_jump"  # the latest detection was impossible


@dataclass
class FollowEvent:
    """A change of follow state worth saying aloud."""

    state: FollowState
    text: str


@njit(cache=True, nogil=True)
def _advance(reference: np.ndarray, velocity: np.ndarray, wrist: np.ndarray,
             offset: np.ndarray, min_z: float, limit: float, dt: float) -> None:
    """Move `reference` towards wrist - offset (z at least min_z) by at most `limit`;
    `velocity` = the step / dt. (Compiled: it runs every tick while following.)"""
    step = np.empty(3)
    for i in range(3):
        step[i] = wrist[i] - offset[i] - reference[i]
    step[2] = max(wrist[2] - offset[2], min_z) - reference[2]
    distance = math.sqrt(step[0] * step[0] + step[1] * step[1] + step[2] * step[2])
    scale = limit / distance if distance > limit else 1.0
    for i in range(3):
        reference[i] += step[i] * scale
        velocity[i] = step[i] * scale / dt


@njit(cache=True, nogil=True)
def clamp_lead(reference: np.ndarray, velocity: np.ndarray, tcp: np.ndarray,
               limit: float) -> float:
    """Pull `reference` back to within `limit` of the TCP (and zero its velocity when it
    had to); returns how far ahead it was [m]."""
    d0, d1, d2 = reference[0] - tcp[0], reference[1] - tcp[1], reference[2] - tcp[2]
    distance = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    if distance > limit:
        scale = limit / distance
        reference[0], reference[1], reference[2] = (tcp[0] + d0 * scale, tcp[1] + d1 * scale,
                                                    tcp[2] + d2 * scale)
        velocity[:] = 0.0
    return distance


@njit(cache=True, nogil=True)
def friction_feedforward(ff: np.ndarray, q_ik: np.ndarray, dq_ik: np.ndarray, q: np.ndarray,
                         friction: np.ndarray, pull_in_per_s: float, max_step: float) -> None:
    """Move the friction feed-forward `ff` towards friction * tanh(wanted / 0.05 rad/s),
    wanted = dq_ik + pull_in (q_ik - q), by at most `max_step` [Nm] per joint."""
    for j in range(ff.shape[0]):
        wanted = dq_ik[j] + pull_in_per_s * (q_ik[j] - q[j])
        change = friction[j] * math.tanh(wanted / 0.05) - ff[j]
        ff[j] += min(max(change, -max_step), max_step)


class WristFollower:
    """Turns wrist detections into a reference position, one control tick at a time."""

    def __init__(self, config: NodeConfig) -> None:
        self.cfg = config
        self.offset = np.asarray(config.wrist_offset_m, dtype=np.float64)
        self.reference = np.zeros(3)
        self.velocity = np.zeros(3)  # of the reference, this tick [m/s]
        self.hand_velocity = np.zeros(3)  # estimated from the detections [m/s]
        self.state = FollowState.WAITING
        self._accepted: WristPose | None = None
        self._candidates: list[WristPose] = []
        self.rejected = 0
        # Detections are noisy (depth noise of millimetres to centimetres): smooth them
        # before they become a reference, speed-adaptively so that motion is not lagged.
        self.smoother = OneEuroFilter(config.wrist_filter_min_cutoff_hz, config.wrist_filter_beta)
        self.smoothed = np.zeros(3)

    def start(self, reference: Array) -> None:
        """Begin following from the current reference position (the measured TCP)."""
        self.reference[:] = reference
        self.velocity[:] = 0.0
        self.hand_velocity[:] = 0.0
        self.state = FollowState.WAITING
        self._accepted = None
        self._candidates = []
        self.smoother.reset()

    def _plausible(self, a: WristPose, b: WristPose) -> bool:
        dt = max(b.stamp - a.stamp, 1e-3)
        step = float(np.linalg.norm(b.position - a.position))
        return step <= self.cfg.wrist_max_hand_speed_mps * dt + self.cfg.wrist_jump_margin_m

    def on_detection(self, pose: WristPose) -> None:
        """Take a new detection (any rate); impossible ones are rejected and counted.

        A pose the tracker marks lost (it repeats the last position) or one below the
        confidence threshold is ignored: the reference then goes stale and holds."""
        if pose.track_state == "lost" or pose.confidence < self.cfg.wrist_min_confidence:
            return
        if not np.all(np.isfinite(pose.position)):
            self.rejected += 1
            return
        last = self._accepted
        if last is None or self._plausible(last, pose):
            smoothed = self.smoother(pose.stamp, pose.position)
            if last is not None and pose.stamp > last.stamp:
                # Velocity by finite differences of the smoothed track: it lets the
                # reference move smoothly between camera frames instead of in steps at the
                # frame rate. (Differences of the raw detections would turn their noise
                # into a velocity, and the prediction below into a jitter larger than it.)
                instant = (smoothed - self.smoothed) / (pose.stamp - last.stamp)
                self.hand_velocity += 0.5 * (instant - self.hand_velocity)
            self._accepted = pose
            self._candidates = []
            self.smoothed = smoothed
            return
        # Not a continuation of the track: either a false detection, or the hand came
        # back elsewhere after a loss. Accept a new track once it is consistent.
        self.rejected += 1
        if self._candidates and not self._plausible(self._candidates[-1], pose):
            self._candidates = []
        self._candidates.append(pose)
        if len(self._candidates) >= self.cfg.wrist_reacquire_frames:
            self._accepted = pose
            self._candidates = []
            self.hand_velocity[:] = 0.0
            self.smoother.reset()
            self.smoothed = self.smoother(pose.stamp, pose.position)
        elif self.state is FollowState.FOLLOWING:
            self.state = FollowState.HOLDING_JUMP

    def update(self, t: float, dt: float, speed_scale: float = 1.0) -> FollowEvent | None:
        """Advance the reference by one tick, at most `speed_scale` times its speed limit
        (the safety layer's scale); returns an event when the state changes."""
        pose = self._accepted
        previous = self.state
        if pose is None:
            new = FollowState.WAITING
        elif t - pose.stamp > self.cfg.wrist_stale_s:
            new = FollowState.HOLDING_STALE
        elif self._candidates and previous is FollowState.HOLDING_JUMP:
            new = FollowState.HOLDING_JUMP
        else:
            new = FollowState.FOLLOWING
        self.state = new
        if new is FollowState.FOLLOWING:
            assert pose is not None
            # Predict the hand forward from its last detection (at most one frame gap).
            ahead = min(t - pose.stamp, 0.05)
            _advance(self.reference, self.velocity, self.smoothed + self.hand_velocity * ahead,
                     self.offset, self.cfg.wrist_min_z_m,
                     self.cfg.wrist_max_speed_mps * speed_scale * dt, dt)
        else:
            self.velocity[:] = 0.0
            self.hand_velocity[:] = 0.0
        if new is previous:
            return None
        if new is FollowState.FOLLOWING:
            text = (
                "following your hand"
                if previous is FollowState.WAITING
                else ("I see your hand again, following")
            )
        elif new is FollowState.HOLDING_STALE:
            text = "I can't see your hand, holding"
        elif new is FollowState.HOLDING_JUMP:
            text = "that hand detection jumped, holding"
        else:
            return None
        return FollowEvent(new, text)
