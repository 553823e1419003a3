"""Vision figures: pose-estimator speed at 640x480, and wrist accuracy against simulated truth.

1. Per backend: frames per second and camera-to-wrist-pose latency (pose network +
   tracker on a 640x480 frame; the frame's transport from the camera is not included),
   median and p95 over `--frames` frames of a real photo (zidane.jpg scaled to 640x480),
   with onnxruntime on every core (the default) and on one. `cpu ms` is the calling
   thread's CPU time per frame (with one thread): on a shared machine it shows the cost
   when wall time is inflated by other processes.
2. In simulation: the workcell filmed by the simulated D435 (depth noise ~ z^2, holes,
   keypoint jitter) while the operator's right hand moves on a figure of eight (0.15 m,
   4 s period, up to 0.3 m/s): RMS 3-D error of the tracked wrist against the true hand
   at each frame's capture time, and the lag (the time shift that minimises the error).

    MUJOCO_GL=egl .venv/bin/python benchmarks/vision.py [--frames 60] [--sim-seconds 12]
        [--model FILE.onnx|FILE.pt ...]

Targets (issue 6): >= 30 FPS and <= 50 ms with the default backend; RMS <= 1 cm and
lag <= 50 ms.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import pathlib  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from comanip.perception.vision import deps  # noqa: E402
from comanip.perception.vision.backends import load_estimator  # noqa: E402
from comanip.perception.vision.camera import RGBDFrame  # noqa: E402
from comanip.perception.vision.geometry import CameraCalibration, Intrinsics  # noqa: E402
from comanip.perception.vision.pose import PoseEstimator  # noqa: E402
from comanip.perception.vision.tracker import TrackerConfig, WristTracker  # noqa: E402
from comanip.perception.vision.yolo_onnx import available_cores  # noqa: E402

PHOTO = pathlib.Path(__file__).resolve().parents[1] / "tests" / "data" / "vision" / "zidane.jpg"


def _frame() -> RGBDFrame:
    bgr = deps.cv2().resize(deps.cv2().imread(str(PHOTO)), (640, 480))
    intr = Intrinsics(640, 480, 615.0, 615.0, 319.5, 239.5)
    return RGBDFrame(0.0, np.ascontiguousarray(bgr[:, :, ::-1]),
                     np.full((480, 640), 1.5, np.float32), intr)


def speed(name: str, estimator: PoseEstimator, frames: int) -> dict[str, float | str]:
    """FPS and latency of detect + track on one 640x480 frame, repeated."""
    frame = _frame()
    tracker = WristTracker(CameraCalibration(), TrackerConfig(start_radius_m=10.0))
    estimator.detect(frame.color)  # first call builds the session for this input shape
    wall, cpu = [], []
    for _ in range(frames):
        t0, c0 = time.perf_counter(), time.thread_time()
        persons = estimator.detect(frame.color)
        tracker.update(frame, persons, time.perf_counter() - t0)
        wall.append(time.perf_counter() - t0)
        cpu.append(time.thread_time() - c0)
    w = np.array(wall) * 1e3
    return {"backend": name, "fps": 1e3 / float(np.mean(w)), "median_ms": float(np.median(w)),
            "p95_ms": float(np.percentile(w, 95)), "cpu_ms": float(np.median(cpu) * 1e3)}


def sim_accuracy(seconds: float, cfg: TrackerConfig, seed: int = 0) -> dict[str, float]:
    """RMS error [m] and lag [s] of the tracked wrist against the true hand, in simulation."""
    from comanip.sim.camera import SimCameraScene

    scene = SimCameraScene(seed=seed, duration_s=seconds)
    cfg = dataclasses.replace(cfg, surface_to_joint_m=scene.detector.hand_radius_m)
    tracker = WristTracker(scene.calibration, cfg)
    stamps, est, truth, raw = [], [], [], []
    frame = scene.read()
    while frame is not None:
        pose = tracker.update(frame, scene.detector.detect(frame.color))
        if pose is not None and pose.track_state != "lost":
            stamps.append(frame.stamp)
            est.append(pose.position)
            raw.append(tracker.raw)
            truth.append(scene.truth.copy())
        frame = scene.read()
    scene.close()
    t, e, g, r = (np.array(a) for a in (stamps, est, truth, raw))
    keep = t >= 1.0  # after the filter's start-up
    t, e, g, r = t[keep], e[keep], g[keep], r[keep]

    def rms_at(shift: float) -> float:
        # Error of the estimate at t against the truth at t - shift (interpolated).
        back = t - shift
        ok = (back >= t[0]) & (back <= t[-1])
        gt = np.column_stack([np.interp(back[ok], t, g[:, k]) for k in range(3)])
        return float(np.sqrt(np.mean(np.sum((e[ok] - gt) ** 2, axis=1))))

    shifts = np.arange(-0.1, 0.2001, 0.002)
    lag = float(shifts[int(np.argmin([rms_at(s) for s in shifts]))])
    return {"rms_m": rms_at(0.0), "lag_s": lag,
            "raw_rms_m": float(np.sqrt(np.mean(np.sum((r - g) ** 2, axis=1)))),
            "frames": float(len(t))}


def main() -> None:
    """Print both tables."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=60)
    parser.add_argument("--sim-seconds", type=float, default=12.0)
    parser.add_argument("--model", action="append", default=[],
                        help="extra .onnx/.pt models to time")
    args = parser.parse_args()
    rows = []
    cores = available_cores()
    for imgsz, threads in ((320, None), (320, 1), (416, None), (640, None)):
        label = f"{cores} threads" if threads is None else f"{threads} thread"
        rows.append(speed(f"default yolo11n-pose onnx @{imgsz}, {label}",
                          load_estimator(imgsz=imgsz, threads=threads), args.frames))
    for model in args.model:
        rows.append(speed(model, load_estimator(model), args.frames))
    print(f"{'backend (640x480 frames)':46s} {'FPS':>6s} {'median ms':>10s} {'p95 ms':>8s} "
          f"{'cpu ms':>7s}")
    for row in rows:
        print(f"{row['backend']:46s} {row['fps']:6.1f} {row['median_ms']:10.1f} "
              f"{row['p95_ms']:8.1f} {row['cpu_ms']:7.1f}")
    print()
    print(f"{'simulated D435, figure-eight hand':38s} {'RMS mm':>7s} {'raw RMS mm':>10s} "
          f"{'lag ms':>7s} {'frames':>7s}")
    for name, cfg in (("kalman (default)", TrackerConfig()),
                      ("one_euro", TrackerConfig(filter="one_euro"))):
        r = sim_accuracy(args.sim_seconds, cfg)
        print(f"{name:38s} {r['rms_m'] * 1e3:7.1f} {r['raw_rms_m'] * 1e3:10.1f} "
              f"{r['lag_s'] * 1e3:7.0f} {r['frames']:7.0f}")


if __name__ == "__main__":
    main()
