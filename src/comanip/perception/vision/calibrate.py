"""Eye-to-hand calibration: where the fixed camera is in the robot base frame.

A marker is fixed to the robot's flange; for each of N robot poses, the flange pose in the
base frame (from the robot, T_base_flange) and the marker pose in the camera frame (from a
marker detection, T_camera_marker) are recorded. OpenCV's `calibrateRobotWorldHandEye`
solves T_camera_base (world = robot base, "hand" = flange) and the marker's pose on the
flange together; the calibration file holds T_base_camera. Input: a JSON file with
{"samples": [{"base_flange": {"position_m", "quat_xyzw"}, "camera_marker": {...}}, ...]}.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from comanip.core.spatial import transform_from_pos_quat
from comanip.perception.vision import deps
from comanip.perception.vision.errors import VisionError
from comanip.perception.vision.geometry import CameraCalibration

Array = NDArray[np.float64]
METHODS: tuple[str, ...] = ("shah", "li")  # OpenCV's robot-world/hand-eye solvers


@dataclass(frozen=True)
class HandEyeResult:
    """The solved camera pose and how well it explains the samples."""

    calibration: CameraCalibration  # T_base_camera
    flange_marker: Array  # T_flange_marker (4, 4)
    rms_position_m: float  # residual of the marker position over the samples
    rms_rotation_rad: float


def _invert(t: Array) -> Array:
    out = np.eye(4)
    out[:3, :3] = t[:3, :3].T
    out[:3, 3] = -t[:3, :3].T @ t[:3, 3]
    return out


def _rotation_angle(r: Array) -> float:
    return float(np.arccos(np.clip((np.trace(r) - 1) / 2, -1.0, 1.0)))


def solve_eye_to_hand(base_flange: list[Array], camera_marker: list[Array],
                      method: str = "shah") -> HandEyeResult:
    """Camera pose in the base frame from N >= 3 pairs (T_base_flange, T_camera_marker)."""
    if method not in METHODS:
        raise VisionError(f"`method` must be one of {list(METHODS)}, got {method!r}")
    if len(base_flange) != len(camera_marker) or len(base_flange) < 3:
        raise VisionError(f"need >= 3 pose pairs of equal count, got {len(base_flange)} "
                          f"robot and {len(camera_marker)} marker poses")
    cv2 = deps.cv2()
    # OpenCV solves A X = Z B, A = cam<-world, B = gripper<-base (both measured). Our chain
    # T_camera_marker T_marker_flange = T_camera_base T_base_flange has that form with
    # world = marker, base = flange, gripper = robot base: X = T_marker_flange and
    # Z = T_camera_base, so both measurements go in as they are.
    flag = {"shah": cv2.CALIB_ROBOT_WORLD_HAND_EYE_SHAH,
            "li": cv2.CALIB_ROBOT_WORLD_HAND_EYE_LI}[method]
    r_x, t_x, r_z, t_z = cv2.calibrateRobotWorldHandEye(
        [t[:3, :3] for t in camera_marker], [t[:3, 3] for t in camera_marker],
        [t[:3, :3] for t in base_flange], [t[:3, 3] for t in base_flange], method=flag)
    marker_flange, camera_base = np.eye(4), np.eye(4)
    marker_flange[:3, :3], marker_flange[:3, 3] = r_x, np.ravel(t_x)
    camera_base[:3, :3], camera_base[:3, 3] = r_z, np.ravel(t_z)
    flange_marker, base_camera = _invert(marker_flange), _invert(camera_base)
    u, _, vt = np.linalg.svd(base_camera[:3, :3])  # re-orthonormalize the solver's output
    base_camera[:3, :3] = u @ vt
    pos_err, rot_err = [], []
    for bf, cm in zip(base_flange, camera_marker, strict=True):
        predicted = base_camera @ cm  # T_base_marker through the camera
        through_robot = bf @ flange_marker
        pos_err.append(float(np.linalg.norm(predicted[:3, 3] - through_robot[:3, 3])))
        rot_err.append(_rotation_angle(predicted[:3, :3].T @ through_robot[:3, :3]))
    return HandEyeResult(CameraCalibration(base_camera), flange_marker,
                         float(np.sqrt(np.mean(np.square(pos_err)))),
                         float(np.sqrt(np.mean(np.square(rot_err)))))


def _pose(entry: dict[str, Any], key: str, i: int) -> Array:
    try:
        p = entry[key]
        return transform_from_pos_quat(p["position_m"], p["quat_xyzw"])
    except (KeyError, TypeError) as exc:
        raise VisionError(f"sample {i}: `{key}` needs position_m and quat_xyzw") from exc


def load_samples(path: str | Path) -> tuple[list[Array], list[Array]]:
    """(T_base_flange list, T_camera_marker list) from a samples JSON file."""
    p = Path(path)
    try:
        data = json.loads(p.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise VisionError(f"cannot read samples file {p}: {exc}") from exc
    samples = data.get("samples") if isinstance(data, dict) else None
    if not isinstance(samples, list):
        raise VisionError(f"{p} must hold {{\"samples\": [...]}}")
    return ([_pose(s, "base_flange", i) for i, s in enumerate(samples)],
            [_pose(s, "camera_marker", i) for i, s in enumerate(samples)])
