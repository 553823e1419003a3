"""Eye-to-hand calibration recovers a known camera pose from synthetic robot/marker poses."""

from __future__ import annotations

import json

import numpy as np
import pytest

from comanip.cli import main
from comanip.core.spatial import (
    pos_quat_from_transform,
    quat_from_rotation_vector,
    transform_from_pos_quat,
)
from comanip.perception.vision.calibrate import solve_eye_to_hand
from comanip.perception.vision.errors import VisionError
from comanip.perception.vision.geometry import CameraCalibration

BASE_CAMERA = transform_from_pos_quat([-0.3, -1.2, 1.0],
                                      quat_from_rotation_vector([2.0, -0.5, 0.3]))
FLANGE_MARKER = transform_from_pos_quat([0.0, 0.05, 0.03],
                                        quat_from_rotation_vector([0.1, 0.2, -0.3]))


def _samples(n: int, noise_m: float = 0.0, noise_rad: float = 0.0, seed: int = 0):
    rng = np.random.default_rng(seed)
    base_flange, camera_marker = [], []
    for _ in range(n):
        bf = transform_from_pos_quat(rng.uniform([0.3, -0.5, 0.2], [0.7, 0.2, 0.6]),
                                     quat_from_rotation_vector(rng.normal(0, 0.8, 3)))
        cm = np.linalg.inv(BASE_CAMERA) @ bf @ FLANGE_MARKER
        jitter = transform_from_pos_quat(rng.normal(0, noise_m, 3), quat_from_rotation_vector(
            rng.normal(0, noise_rad, 3)))
        base_flange.append(bf)
        camera_marker.append(cm @ jitter)
    return base_flange, camera_marker


def test_exact_poses_give_the_exact_transform() -> None:
    result = solve_eye_to_hand(*_samples(10))
    assert np.abs(result.calibration.transform - BASE_CAMERA).max() < 1e-9
    assert np.abs(result.flange_marker - FLANGE_MARKER).max() < 1e-9
    assert result.rms_position_m < 1e-9


@pytest.mark.parametrize("method", ["shah", "li"])
def test_noisy_marker_detections(method: str) -> None:
    # 1 mm and 0.2 deg of marker-pose noise, 25 poses: the camera lands within 2 mm / 0.2 deg.
    result = solve_eye_to_hand(*_samples(25, 0.001, np.radians(0.2)), method=method)
    t = result.calibration.transform
    assert np.linalg.norm(t[:3, 3] - BASE_CAMERA[:3, 3]) < 0.002
    rel = t[:3, :3].T @ BASE_CAMERA[:3, :3]
    assert np.degrees(np.arccos(np.clip((np.trace(rel) - 1) / 2, -1, 1))) < 0.2
    assert 0.0005 < result.rms_position_m < 0.005


def test_calibrate_cli_writes_the_file(tmp_path, capsys) -> None:
    bf, cm = _samples(8)

    def pose(t):
        p, q = pos_quat_from_transform(t)
        return {"position_m": p.tolist(), "quat_xyzw": q.tolist()}

    samples = tmp_path / "samples.json"
    samples.write_text(json.dumps({"samples": [{"base_flange": pose(a), "camera_marker": pose(b)}
                                               for a, b in zip(bf, cm, strict=True)]}))
    out = tmp_path / "camera.json"
    assert main(["vision", "calibrate", str(samples), "--out", str(out), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["samples"] == 8 and report["rms_position_mm"] < 1e-3
    assert np.allclose(CameraCalibration.load(out).transform, BASE_CAMERA, atol=1e-9)
    with pytest.raises(VisionError, match=">= 3"):
        solve_eye_to_hand(bf[:2], cm[:2])
