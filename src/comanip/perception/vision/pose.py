"""Person keypoints in an image: the COCO-17 layout and the pose-estimator interface."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from comanip.perception.vision.errors import VisionError

Array = NDArray[np.float64]
Image = NDArray[np.uint8]

COCO_KEYPOINTS: tuple[str, ...] = (
    "nose", "left_eye", "right_eye", "left_ear", "right_ear",
    "left_shoulder", "right_shoulder", "left_elbow", "right_elbow",
    "left_wrist", "right_wrist", "left_hip", "right_hip",
    "left_knee", "right_knee", "left_ankle", "right_ankle",
)
"""The 17 COCO keypoints in the order every estimator returns them ("left" = the person's)."""

KEYPOINT_INDEX = {name: i for i, name in enumerate(COCO_KEYPOINTS)}

SKELETON: tuple[tuple[str, str], ...] = (
    ("left_ankle", "left_knee"), ("left_knee", "left_hip"), ("right_ankle", "right_knee"),
    ("right_knee", "right_hip"), ("left_hip", "right_hip"), ("left_shoulder", "left_hip"),
    ("right_shoulder", "right_hip"), ("left_shoulder", "right_shoulder"),
    ("left_shoulder", "left_elbow"), ("right_shoulder", "right_elbow"),
    ("left_elbow", "left_wrist"), ("right_elbow", "right_wrist"), ("left_eye", "right_eye"),
    ("nose", "left_eye"), ("nose", "right_eye"), ("left_eye", "left_ear"),
    ("right_eye", "right_ear"),
)
"""Keypoint pairs drawn as limbs."""


def keypoint_index(name: str) -> int:
    """Index of a COCO keypoint name (raises naming the valid names)."""
    try:
        return KEYPOINT_INDEX[name]
    except KeyError:
        raise VisionError(f"unknown keypoint {name!r}; one of {list(COCO_KEYPOINTS)}") from None


@dataclass(frozen=True)
class Person:
    """One detected person: 17 keypoints (u, v [px], confidence), a box and a score."""

    keypoints: Array  # (17, 3): u, v in pixels of the input image, confidence in [0, 1]
    box: Array  # (4,): x0, y0, x1, y1 [px]
    score: float  # person detection confidence in [0, 1]

    def __post_init__(self) -> None:
        if np.shape(self.keypoints) != (len(COCO_KEYPOINTS), 3) or np.shape(self.box) != (4,):
            raise VisionError(f"a Person needs keypoints (17, 3) and box (4,), got "
                              f"{np.shape(self.keypoints)} and {np.shape(self.box)}")

    def keypoint(self, name: str) -> Array:
        """(u, v, confidence) of the named keypoint."""
        return self.keypoints[keypoint_index(name)]

    def to_json(self) -> dict[str, object]:
        """{"score", "box", "keypoints": {name: [u, v, c]}} with pixels rounded to 0.1."""
        return {
            "score": round(float(self.score), 4),
            "box": [round(float(b), 1) for b in self.box],
            "keypoints": {n: [round(float(k[0]), 1), round(float(k[1]), 1),
                              round(float(k[2]), 4)]
                          for n, k in zip(COCO_KEYPOINTS, self.keypoints, strict=True)},
        }


class PoseEstimator(Protocol):
    """Finds every person in an RGB image."""

    name: str

    def detect(self, rgb: Image) -> list[Person]:
        """All persons in `rgb` (H, W, 3) uint8, best score first."""
        ...


def check_rgb(rgb: Image) -> Image:
    """`rgb` as a contiguous (H, W, 3) uint8 array, or a VisionError saying what it is."""
    arr = np.asarray(rgb)
    if arr.ndim != 3 or arr.shape[2] != 3 or arr.dtype != np.uint8 or 0 in arr.shape:
        raise VisionError(f"expected an RGB image (H, W, 3) uint8, got {arr.shape} {arr.dtype}")
    return np.ascontiguousarray(arr)
