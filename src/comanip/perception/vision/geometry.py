"""From pixel and depth to the robot base: camera models, robust depth, the calibration file.

Camera frame `camera_color_optical_frame`: z forward along the optical axis, x right,
y down (REP-103 optical). The distortion models behave as in librealsense 2.59
(rs2_project_point_to_pixel / rs2_deproject_pixel_to_point): pinhole ("none");
Brown-Conrady; inverse and modified Brown-Conrady (the D435's colour stream), whose forward
model applies the tangential terms to the radially distorted point and which deproject by
librealsense's 10-step fixed-point iteration (librealsense itself does not undistort
"modified" when deprojecting; here it does); Kannala-Brandt 4 (fisheye).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from comanip.core.spatial import as_array, pos_quat_from_transform, transform_from_pos_quat
from comanip.perception.vision.errors import VisionError

Array = NDArray[np.float64]
CAMERA_FRAME = "camera_color_optical_frame"
BASE_FRAME = "fr3_link0"
DISTORTION_MODELS: tuple[str, ...] = (
    "none", "brown_conrady", "inverse_brown_conrady", "modified_brown_conrady",
    "kannala_brandt4",
)
_INVERSE_ITERATIONS = 10  # librealsense iterates its fixed-point undistortion 10 times


@dataclass(frozen=True)
class Intrinsics:
    """A camera's pinhole parameters [px] and distortion, as librealsense's rs2_intrinsics."""

    width: int
    height: int
    fx: float
    fy: float
    ppx: float
    ppy: float
    model: str = "none"
    coeffs: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0)  # k1 k2 p1 p2 k3 (KB4: k1..k4)

    def __post_init__(self) -> None:
        if self.model not in DISTORTION_MODELS:
            raise VisionError(f"`model` must be one of {list(DISTORTION_MODELS)}, "
                              f"got {self.model!r}")
        if len(self.coeffs) != 5 or not all(math.isfinite(c) for c in self.coeffs):
            raise VisionError(f"`coeffs` must be 5 finite numbers, got {self.coeffs}")
        if not (self.width > 0 and self.height > 0):
            raise VisionError(f"`width`, `height` must be > 0, got {self.width}x{self.height}")
        for key in ("fx", "fy"):
            if not (math.isfinite(getattr(self, key)) and getattr(self, key) > 0):
                raise VisionError(f"`{key}` must be > 0, got {getattr(self, key)}")

    @property
    def matrix(self) -> Array:
        """The 3x3 camera matrix K."""
        return np.array([[self.fx, 0, self.ppx], [0, self.fy, self.ppy], [0, 0, 1.0]])

    def to_json(self) -> dict[str, Any]:
        """JSON-ready dict (the recorded sequence's intrinsics.json)."""
        return {"width": self.width, "height": self.height, "fx": self.fx, "fy": self.fy,
                "ppx": self.ppx, "ppy": self.ppy, "model": self.model,
                "coeffs": list(self.coeffs)}

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> Intrinsics:
        """From the dict `to_json` writes (a missing key is named in the error)."""
        try:
            return cls(width=int(data["width"]), height=int(data["height"]),
                       fx=float(data["fx"]), fy=float(data["fy"]), ppx=float(data["ppx"]),
                       ppy=float(data["ppy"]), model=str(data.get("model", "none")),
                       coeffs=tuple(float(c) for c in data.get("coeffs", [0.0] * 5)))
        except KeyError as exc:
            raise VisionError(f"intrinsics need key {exc.args[0]!r}") from None

    @classmethod
    def from_fov(cls, width: int, height: int, fovy_deg: float) -> Intrinsics:
        """An ideal pinhole with square pixels and the given vertical field of view."""
        f = 0.5 * height / math.tan(math.radians(fovy_deg) / 2)
        return cls(width, height, f, f, (width - 1) / 2, (height - 1) / 2)


def _brown_conrady(x: Array, y: Array, c: tuple[float, ...]) -> tuple[Array, Array]:
    r2 = x * x + y * y
    f = 1 + c[0] * r2 + c[1] * r2 * r2 + c[4] * r2 * r2 * r2
    xf, yf = x * f, y * f
    return (xf + 2 * c[2] * x * y + c[3] * (r2 + 2 * x * x),
            yf + 2 * c[3] * x * y + c[2] * (r2 + 2 * y * y))


def _modified_brown_conrady(x: Array, y: Array, c: tuple[float, ...]) -> tuple[Array, Array]:
    r2 = x * x + y * y
    f = 1 + c[0] * r2 + c[1] * r2 * r2 + c[4] * r2 * r2 * r2
    x, y = x * f, y * f  # tangential terms on the radially distorted point, r2 undistorted
    return (x + 2 * c[2] * x * y + c[3] * (r2 + 2 * x * x),
            y + 2 * c[3] * x * y + c[2] * (r2 + 2 * y * y))


_MODIFIED = ("inverse_brown_conrady", "modified_brown_conrady")


def project(intr: Intrinsics, points: ArrayLike) -> Array:
    """Pixels (..., 2) of camera-frame points (..., 3) [m] (rs2_project_point_to_pixel)."""
    p = np.asarray(points, dtype=np.float64)
    x, y = p[..., 0] / p[..., 2], p[..., 1] / p[..., 2]
    c = intr.coeffs
    if intr.model == "brown_conrady":
        x, y = _brown_conrady(x, y, c)
    elif intr.model in _MODIFIED:
        x, y = _modified_brown_conrady(x, y, c)
    elif intr.model == "kannala_brandt4":
        r = np.hypot(x, y)
        theta = np.arctan(r)
        t2 = theta * theta
        rd = theta * (1 + t2 * (c[0] + t2 * (c[1] + t2 * (c[2] + t2 * c[3]))))
        scale = np.where(r > 1e-12, rd / np.where(r > 1e-12, r, 1.0), 1.0)
        x, y = x * scale, y * scale
    return np.stack([x * intr.fx + intr.ppx, y * intr.fy + intr.ppy], axis=-1)


def deproject(intr: Intrinsics, pixels: ArrayLike, depth: ArrayLike) -> Array:
    """Camera-frame points (..., 3) [m] of pixels (..., 2) at depth z [m]
    (rs2_deproject_pixel_to_point)."""
    px = np.asarray(pixels, dtype=np.float64)
    z = np.asarray(depth, dtype=np.float64)
    x = (px[..., 0] - intr.ppx) / intr.fx
    y = (px[..., 1] - intr.ppy) / intr.fy
    c = intr.coeffs
    xo, yo = x, y
    if intr.model in ("brown_conrady", *_MODIFIED):
        # librealsense's fixed-point undistortion: x = (x_d - tangential) / radial.
        for _ in range(_INVERSE_ITERATIONS):
            r2 = x * x + y * y
            icdist = 1.0 / (1.0 + ((c[4] * r2 + c[1]) * r2 + c[0]) * r2)
            xq, yq = (x / icdist, y / icdist) if intr.model in _MODIFIED else (x, y)
            dx = 2 * c[2] * xq * yq + c[3] * (r2 + 2 * xq * xq)
            dy = 2 * c[3] * xq * yq + c[2] * (r2 + 2 * yq * yq)
            x, y = (xo - dx) * icdist, (yo - dy) * icdist
    elif intr.model == "kannala_brandt4":
        rd = np.hypot(x, y)
        theta = rd.copy()
        for _ in range(_INVERSE_ITERATIONS):  # Newton on theta(1 + k1 t^2 + ...) = rd
            t2 = theta * theta
            f = theta * (1 + t2 * (c[0] + t2 * (c[1] + t2 * (c[2] + t2 * c[3])))) - rd
            df = 1 + t2 * (3 * c[0] + t2 * (5 * c[1] + t2 * (7 * c[2] + 9 * t2 * c[3])))
            theta = theta - f / df
        scale = np.where(rd > 1e-12, np.tan(theta) / np.where(rd > 1e-12, rd, 1.0), 1.0)
        x, y = x * scale, y * scale
    return np.stack([x * z, y * z, z * np.ones_like(x)], axis=-1)


def robust_depth(depth_m: NDArray[Any], u: float, v: float, radius: int = 3,
                 spread_m: float = 0.03, prior_m: float | None = None,
                 prior_window_m: float = 0.15) -> float:
    """Depth [m] at pixel (u, v): the median of one surface in a (2 r + 1)^2 window.

    Zeros (holes) and non-finite values are ignored. The surface is the values within
    `spread_m` of an anchor: the window's median, or with a prior (the depth a track
    predicts) the value nearest it, if one lies within `prior_window_m`. So a wall behind
    a wrist, the ply held in front of it or a flying pixel does not pull the value. NaN
    when the window holds no usable depth.
    """
    h, w = depth_m.shape
    iu, iv = int(round(u)), int(round(v))
    if not (0 <= iu < w and 0 <= iv < h):
        return math.nan
    win = depth_m[max(0, iv - radius):iv + radius + 1, max(0, iu - radius):iu + radius + 1]
    vals = np.asarray(win, dtype=np.float64).ravel()
    vals = vals[np.isfinite(vals) & (vals > 0)]
    if vals.size == 0:
        return math.nan
    if prior_m is None:
        anchor = float(np.median(vals))
    else:
        anchor = float(vals[np.argmin(np.abs(vals - prior_m))])
        if abs(anchor - prior_m) > prior_window_m:
            return math.nan
    return float(np.median(vals[np.abs(vals - anchor) <= spread_m]))


@dataclass(frozen=True)
class CameraCalibration:
    """The camera's pose in the robot base frame: T_base_camera (camera optical frame)."""

    transform: Array = field(default_factory=lambda: np.eye(4))  # base <- camera, 4x4
    base_frame: str = BASE_FRAME
    camera_frame: str = CAMERA_FRAME

    def __post_init__(self) -> None:
        t = as_array(self.transform, (4, 4), "transform")
        r = t[:3, :3]
        if np.abs(r @ r.T - np.eye(3)).max() > 1e-6 or abs(np.linalg.det(r) - 1) > 1e-6:
            raise VisionError("`transform` must hold a rotation (orthonormal, det +1)")
        object.__setattr__(self, "transform", t)

    def to_base(self, points_camera: ArrayLike) -> Array:
        """Camera-frame points (..., 3) -> base frame."""
        p = np.asarray(points_camera, dtype=np.float64)
        return p @ self.transform[:3, :3].T + self.transform[:3, 3]

    def to_camera(self, points_base: ArrayLike) -> Array:
        """Base-frame points (..., 3) -> camera frame."""
        p = np.asarray(points_base, dtype=np.float64)
        return (p - self.transform[:3, 3]) @ self.transform[:3, :3]

    def to_json(self) -> dict[str, Any]:
        """The calibration file's content: position and quaternion [x, y, z, w]."""
        pos, quat = pos_quat_from_transform(self.transform)
        return {"parent_frame": self.base_frame, "child_frame": self.camera_frame,
                "position_m": pos.tolist(), "quat_xyzw": quat.tolist()}

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> CameraCalibration:
        """From the dict `to_json` writes."""
        try:
            t = transform_from_pos_quat(data["position_m"], data["quat_xyzw"])
        except KeyError as exc:
            raise VisionError(f"a calibration file needs key {exc.args[0]!r}") from None
        return cls(t, str(data.get("parent_frame", BASE_FRAME)),
                   str(data.get("child_frame", CAMERA_FRAME)))

    def save(self, path: str | Path) -> None:
        """Write the calibration file (JSON)."""
        Path(path).write_text(json.dumps(self.to_json(), indent=2) + "\n")

    @classmethod
    def load(cls, path: str | Path) -> CameraCalibration:
        """Read a calibration file written by `save` / `comanip vision calibrate`."""
        p = Path(path)
        try:
            data = json.loads(p.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise VisionError(f"cannot read calibration file {p}: {exc}") from exc
        return cls.from_json(data)
