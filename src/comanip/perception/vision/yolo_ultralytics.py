"""YOLO-pose `.pt` weights the user passes, run by ultralytics (extra `yolo`, needs torch)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from comanip.errors import MissingDependencyError
from comanip.perception.vision.errors import VisionError
from comanip.perception.vision.pose import COCO_KEYPOINTS, Image, Person, check_rgb


class UltralyticsPose:
    """ultralytics' own predictor on a local `.pt` file (nothing is downloaded)."""

    def __init__(self, weights: str | Path, imgsz: int = 640, conf: float = 0.25,
                 iou: float = 0.7, max_det: int = 20) -> None:
        path = Path(weights)
        if not path.is_file():
            # ultralytics would download a missing "yolo11n-pose.pt" by name: refuse instead.
            raise VisionError(f"weights file {path} does not exist")
        # Without YOLO_OFFLINE, importing ultralytics resolves two DNS names to decide whether it
        # is online, and when it is, each predict() queues an anonymous analytics event (its
        # default `sync` setting). Only the first import reads this; a user's own value stands.
        os.environ.setdefault("YOLO_OFFLINE", "1")
        try:
            from ultralytics import YOLO
        except ImportError as exc:
            raise MissingDependencyError(
                "`.pt` weights run through ultralytics: pip install 'comanip[yolo]', or pass "
                "--backend onnx to run them through onnxruntime without torch") from exc
        self.name = f"ultralytics:{path.name}"
        self._model: Any = YOLO(str(path), task="pose")
        self._args = {"imgsz": imgsz, "conf": conf, "iou": iou, "max_det": max_det,
                      "verbose": False}

    def detect(self, rgb: Image) -> list[Person]:
        """All persons in `rgb` (H, W, 3) uint8, best score first."""
        bgr = check_rgb(rgb)[:, :, ::-1]  # ultralytics takes arrays as OpenCV BGR
        result = self._model.predict(np.ascontiguousarray(bgr), **self._args)[0]
        if result.keypoints is None or len(result.boxes) == 0:
            return []
        kp = result.keypoints.data.cpu().numpy().astype(np.float64)
        if kp.shape[1:] != (len(COCO_KEYPOINTS), 3):
            raise VisionError(f"{self.name} is not a 17-keypoint pose model: {kp.shape}")
        boxes = result.boxes.xyxy.cpu().numpy().astype(np.float64)
        scores = result.boxes.conf.cpu().numpy().astype(np.float64)
        order = np.argsort(-scores)
        return [Person(keypoints=kp[i], box=boxes[i], score=float(scores[i])) for i in order]
