"""Wrist tracking: the person moves the right wrist, a simulated camera reports it.

The robot follows wrist - offset (the paper's offset is sized to the ply), so the person
holds the corner where that puts the gripper edge on the plan's anchor. The camera samples
the wrist where the hand actually is, with noise, and the perception pipeline's own
tracking filter (the Kalman filter of `WristTracker`, with its configured process noise)
smooths the detections as the perception node does before it publishes them; each pose
reaches the controller node a latency later.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from comanip.coordinator.node import ControllerNode
from comanip.core.messages import WristPose
from comanip.experiments.operator.config import OperatorConfig
from comanip.experiments.operator.hands import Hands
from comanip.experiments.operator.plan import EdgePlan
from comanip.perception.vision.filters import ConstantVelocityKalman
from comanip.perception.vision.tracker import TrackerConfig
from comanip.robot.backend import RobotState
from comanip.sim.workcell.runtime import Workcell

Array = NDArray[np.float64]


class WristTracking:
    """The wrist's hand placement and the camera that reports it to the node."""

    def __init__(self, cfg: OperatorConfig, cell: Workcell, node: ControllerNode,
                 rng: np.random.Generator, hands: Hands, plan: EdgePlan) -> None:
        self.cfg, self.cell, self.node, self.rng = cfg, cell, node, rng
        self.hands, self.plan = hands, plan
        self.wrist_offset = np.asarray(node.cfg.wrist_offset_m, dtype=np.float64)
        self._camera_period = 1.0 / cfg.camera_rate_hz
        self._next_frame = 0.0
        self._frames: list[tuple[float, Array]] = []  # captured, waiting for the latency
        tracker = TrackerConfig()
        self._track = ConstantVelocityKalman(tracker.accel_psd)
        # A gap longer than this starts a new track, as WristTracker drops a lost one.
        self._track_drop_s = tracker.drop_after_s
        self._last_frame = -np.inf
        self._noise_cov = cfg.camera_noise_m**2 * np.eye(3)
        self.camera_on = True

    def wrist_position(self) -> Array:
        """The right wrist holds the right far corner (where the hand actually is)."""
        return self.cell.hand_grip_positions()[1]

    def move_hands(self, t: float) -> None:
        """Hold the right corner where wrist - offset is the plan's anchor."""
        if self.plan.advance(t):
            right = self.plan.anchor + self.wrist_offset
            left = right - np.array([0.0, self.hands.ply_width_m, 0.0])
            self.hands.set(left, right)

    def camera(self, state: RobotState) -> None:
        """Every tick, after the rest: frames and their latency on time."""
        if self.camera_on:
            self._capture(state.t)

    def _capture(self, t: float) -> None:
        cfg = self.cfg
        if t + 1e-9 >= self._next_frame:
            self._next_frame += self._camera_period
            noisy = self.wrist_position() + self.rng.normal(0.0, cfg.camera_noise_m, 3)
            if t - self._last_frame > self._track_drop_s:
                self._track.reset()
            self._last_frame = t
            self._frames.append((t, self._track.update(t, noisy, self._noise_cov)))
        while self._frames and self._frames[0][0] + cfg.camera_latency_s <= t:
            stamp, position = self._frames.pop(0)
            self.node.on_wrist_pose(WristPose(stamp, position, 0.95, cfg.camera_latency_s))
