"""Optional dependencies, imported on first use with an error that names what to install."""

from __future__ import annotations

import importlib
from typing import Any

from comanip.errors import MissingDependencyError


def _load(module: str, purpose: str, install: str) -> Any:
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise MissingDependencyError(f"{purpose} needs `{module}`: {install}") from exc


def cv2() -> Any:
    """OpenCV (image files, resizing, drawing, hand-eye calibration)."""
    return _load("cv2", "image I/O and calibration", "pip install 'comanip[vision]'")


def onnxruntime() -> Any:
    """onnxruntime (the pose networks)."""
    return _load("onnxruntime", "running ONNX pose models", "pip install 'comanip[vision]'")


def onnx() -> Any:
    """onnx (building the default model's graph)."""
    return _load("onnx", "building the YOLO ONNX graph", "pip install 'comanip[vision]'")


def pyrealsense2() -> Any:
    """Intel's RealSense SDK (live D435 and .bag playback)."""
    return _load("pyrealsense2", "the RealSense camera",
                 "pip install 'comanip[realsense]' (and apt-get install libusb-1.0-0)")
