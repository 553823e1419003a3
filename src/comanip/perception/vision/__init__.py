"""Wrist tracking from RGB-D frames: pose estimation, cameras, geometry, calibration, tracker.

Heavy dependencies (onnxruntime, OpenCV, pyrealsense2, ultralytics) are imported where they
are used, so importing this package costs nothing; see pyproject's `vision` extra.
"""
