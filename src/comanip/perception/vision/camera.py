"""RGB-D frames, the camera interface, and recorded sequences (a folder of PNGs + JSON).

A recorded sequence is a folder with `intrinsics.json` (the colour stream's intrinsics,
the depth unit, the rate), `frames.csv` (index, capture stamp [s]), `color/NNNNNN.png`
(8-bit RGB) and `depth/NNNNNN.png` (16-bit depth in depth units, aligned to colour,
0 = no data). The RealSense camera (live or .bag) is in `realsense.py`, the simulated
one in `comanip.sim.camera`.
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from comanip.perception.vision import deps
from comanip.perception.vision.errors import VisionError
from comanip.perception.vision.geometry import CAMERA_FRAME, Intrinsics
from comanip.perception.vision.pose import Image, check_rgb

DepthImage = NDArray[np.float32]
INTRINSICS_FILE = "intrinsics.json"
FRAMES_FILE = "frames.csv"
DEFAULT_DEPTH_UNIT_M = 0.001  # the D435's default depth unit: 1 mm


@dataclass(frozen=True)
class RGBDFrame:
    """A colour image with depth aligned to it, stamped at capture."""

    stamp: float  # capture time [s] on the node clock
    color: Image  # (H, W, 3) uint8 RGB
    depth_m: DepthImage  # (H, W) float32 [m], aligned to colour; 0 = no data
    intrinsics: Intrinsics  # of the colour stream (depth is aligned to it)
    transport_s: float = 0.0  # capture -> available to this process [s] (0: unknown)
    frame_id: str = CAMERA_FRAME

    def __post_init__(self) -> None:
        check_rgb(self.color)
        h, w = self.color.shape[:2]
        if self.depth_m.shape != (h, w):
            raise VisionError(f"depth {self.depth_m.shape} must match colour {(h, w)}")
        if (self.intrinsics.width, self.intrinsics.height) != (w, h):
            raise VisionError(f"intrinsics {self.intrinsics.width}x{self.intrinsics.height} "
                              f"do not match the {w}x{h} image")


class Camera(Protocol):
    """A source of RGB-D frames."""

    intrinsics: Intrinsics

    def read(self) -> RGBDFrame | None:
        """The next frame (blocking until there is one); None when the source has ended."""
        ...

    def close(self) -> None:
        """Release the device or files."""
        ...


class SequenceWriter:
    """Writes frames into a recorded-sequence folder."""

    def __init__(self, folder: str | Path, intrinsics: Intrinsics, fps: float = 30.0,
                 depth_unit_m: float = DEFAULT_DEPTH_UNIT_M) -> None:
        self.folder = Path(folder)
        (self.folder / "color").mkdir(parents=True, exist_ok=True)
        (self.folder / "depth").mkdir(parents=True, exist_ok=True)
        if not 0 < depth_unit_m <= 0.01:
            raise VisionError(f"`depth_unit_m` must be in (0, 0.01], got {depth_unit_m}")
        self.intrinsics, self.depth_unit_m = intrinsics, depth_unit_m
        (self.folder / INTRINSICS_FILE).write_text(json.dumps(
            {"color": intrinsics.to_json(), "depth_unit_m": depth_unit_m, "fps": fps,
             "frame_id": CAMERA_FRAME}, indent=2) + "\n")
        self._csv = (self.folder / FRAMES_FILE).open("w", newline="")
        self._rows = csv.writer(self._csv)
        self._rows.writerow(["index", "stamp_s"])
        self.count = 0

    def write(self, frame: RGBDFrame) -> None:
        """Append one frame (colour PNG, 16-bit depth PNG, its stamp)."""
        cv2 = deps.cv2()
        name = f"{self.count:06d}.png"
        cv2.imwrite(str(self.folder / "color" / name), frame.color[:, :, ::-1])
        units = np.round(frame.depth_m / self.depth_unit_m)
        cv2.imwrite(str(self.folder / "depth" / name),
                    np.clip(np.nan_to_num(units), 0, 65535).astype(np.uint16))
        self._rows.writerow([self.count, f"{frame.stamp:.6f}"])
        self.count += 1

    def close(self) -> None:
        """Flush the frame list."""
        self._csv.close()


class RecordedSequence:
    """Plays a recorded-sequence folder back, frame by frame, with the recorded stamps."""

    def __init__(self, folder: str | Path) -> None:
        self.folder = Path(folder)
        meta_path = self.folder / INTRINSICS_FILE
        try:
            meta: dict[str, Any] = json.loads(meta_path.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise VisionError(f"{self.folder} is not a recorded sequence: cannot read "
                              f"{meta_path.name} ({exc})") from exc
        self.intrinsics = Intrinsics.from_json(meta.get("color", meta))
        self.depth_unit_m = float(meta.get("depth_unit_m", DEFAULT_DEPTH_UNIT_M))
        self.fps = float(meta.get("fps", 30.0))
        colors = sorted((self.folder / "color").glob("*.png"))
        if not colors:
            raise VisionError(f"{self.folder / 'color'} holds no PNG frames")
        stamps: dict[str, float] = {}
        frames_csv = self.folder / FRAMES_FILE
        if frames_csv.exists():
            with frames_csv.open() as f:
                stamps = {f"{int(r['index']):06d}": float(r["stamp_s"])
                          for r in csv.DictReader(f)}
        self._frames = [(p, self.folder / "depth" / p.name,
                         stamps.get(p.stem, i / self.fps)) for i, p in enumerate(colors)]
        self._next = 0

    def __len__(self) -> int:
        return len(self._frames)

    def read(self) -> RGBDFrame | None:
        """The next recorded frame, or None after the last."""
        if self._next >= len(self._frames):
            return None
        color_path, depth_path, stamp = self._frames[self._next]
        self._next += 1
        cv2 = deps.cv2()
        bgr = cv2.imread(str(color_path), cv2.IMREAD_COLOR)
        raw = cv2.imread(str(depth_path), cv2.IMREAD_UNCHANGED)
        if bgr is None or raw is None:
            raise VisionError(f"cannot read frame {color_path.name} (colour and depth PNG)")
        if raw.dtype != np.uint16 or raw.ndim != 2:
            raise VisionError(f"{depth_path} must be a 16-bit single-channel PNG")
        depth = raw.astype(np.float32) * np.float32(self.depth_unit_m)
        return RGBDFrame(stamp, np.ascontiguousarray(bgr[:, :, ::-1]), depth, self.intrinsics)

    def close(self) -> None:
        """Nothing to release."""
