"""One camera frame to one wrist pose: capture, pose estimation, tracking, timing."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from comanip.core.messages import WristPose
from comanip.perception.vision.camera import Camera, RGBDFrame
from comanip.perception.vision.pose import Person, PoseEstimator
from comanip.perception.vision.tracker import WristTracker


@dataclass(frozen=True)
class Step:
    """What one frame produced."""

    frame: RGBDFrame
    persons: list[Person]
    pose: WristPose | None
    compute_s: float  # detection + tracking time of this frame [s]

    @property
    def latency_s(self) -> float:
        """Capture -> wrist pose [s]."""
        return self.frame.transport_s + self.compute_s


class WristPipeline:
    """Reads a camera, finds persons, tracks the operator's wrist; `clock` times the work."""

    def __init__(self, camera: Camera, estimator: PoseEstimator, tracker: WristTracker,
                 clock: Callable[[], float]) -> None:
        self.camera, self.estimator, self.tracker, self.clock = camera, estimator, tracker, clock

    def step(self) -> Step | None:
        """Process the next frame; None when the camera has no more."""
        frame = self.camera.read()
        if frame is None:
            return None
        t0 = self.clock()
        persons = self.estimator.detect(frame.color)
        pose = self.tracker.update(frame, persons, self.clock() - t0)
        return Step(frame, persons, pose, self.clock() - t0)
