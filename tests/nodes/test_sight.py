"""The perception node's camera: wrist poses on the simulated and the wall clock."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

from comanip.core.messages import WristPose
from comanip.nodes.coordinator import InputRelease
from comanip.nodes.sight import SIM_COMPUTE_S, Sight
from comanip.perception.vision.pipeline import WristPipeline
from comanip.perception.vision.tracker import TrackerConfig, WristTracker


@pytest.fixture
def scene():
    from comanip.sim.camera import SimCameraScene

    s = SimCameraScene(duration_s=0.5)
    yield s
    s.close()


def _pipeline(scene) -> WristPipeline:
    cfg = TrackerConfig(surface_to_joint_m=scene.detector.hand_radius_m)
    return WristPipeline(scene, scene.detector, WristTracker(scene.calibration, cfg),
                         time.perf_counter)


def test_simulated_clock_frames_by_capture_time_with_the_modelled_latency(scene) -> None:
    poses: list[WristPose] = []
    sight = Sight(_pipeline(scene), poses.append)
    sight.advance(0.1)  # frames at 0, 1/30, 2/30, 3/30 (< 0.1 - 1e-9? 0.1 is the 4th)
    assert sight.frames == 3 and not sight.done
    sight.advance(0.6)
    assert sight.frames == 16 and sight.done  # 0 .. 0.5 s at 30 Hz, then the end
    assert len(poses) == sight.published >= 14
    stamps = np.array([p.stamp for p in poses])
    assert np.allclose(np.diff(stamps), 1 / 30, atol=1.5e-3)  # on the 1 ms physics grid
    transport = scene.cfg.transport_s
    assert all(p.latency_s == pytest.approx(transport + SIM_COMPUTE_S) for p in poses)
    # The tracked wrist is the operator's true right hand, to the simulated D435's noise.
    assert np.linalg.norm(poses[-1].position - scene.truth) < 0.03


def test_wall_clock_thread_tracks_a_recording_in_the_node_clock(tmp_path) -> None:
    """A recording of a real photo (people, 1.5 m away) through the real pose network."""
    from comanip.perception.vision import deps
    from comanip.perception.vision.backends import load_estimator
    from comanip.perception.vision.camera import RecordedSequence, RGBDFrame, SequenceWriter
    from comanip.perception.vision.geometry import CameraCalibration, Intrinsics

    photo = Path(__file__).resolve().parents[1] / "data" / "vision" / "zidane.jpg"
    rgb = np.ascontiguousarray(deps.cv2().resize(deps.cv2().imread(str(photo)),
                                                 (640, 480))[:, :, ::-1])
    intr = Intrinsics(640, 480, 615.0, 615.0, 319.5, 239.5)
    writer = SequenceWriter(tmp_path / "seq", intr)
    for k in range(6):
        writer.write(RGBDFrame(k / 30, rgb, np.full((480, 640), 1.5, np.float32), intr))
    writer.close()
    tracker = WristTracker(CameraCalibration(), TrackerConfig(start_radius_m=10.0))
    pipeline = WristPipeline(RecordedSequence(tmp_path / "seq"), load_estimator(threads=1),
                             tracker, time.perf_counter)
    poses: list[WristPose] = []
    sight = Sight(pipeline, poses.append)
    t0 = time.monotonic()

    def now() -> float:
        return time.monotonic() - t0

    thread = sight.watch(now)
    deadline = time.monotonic() + 60
    while not sight.done and time.monotonic() < deadline:
        sight.drain()
        time.sleep(0.01)
    thread.join(5)
    assert sight.done and sight.frames == 6 and len(poses) >= 4
    # Stamped when tracked minus the measured latency (the network's 20-100 ms): in the
    # node's clock, in order, in the past.
    stamps = [p.stamp for p in poses]
    assert stamps == sorted(stamps) and 0.0 <= stamps[0] and stamps[-1] < now()
    assert all(0.005 < p.latency_s < 2.0 for p in poses)
    # The wrist 1.5 m in front of the camera (depth of the recording, camera = base frame).
    assert all(abs(p.position[2] - 1.5) < 0.1 for p in poses)


def test_a_failing_camera_surfaces_in_the_node_thread(scene) -> None:
    pipeline = _pipeline(scene)

    def broken():
        raise RuntimeError("USB reset")

    pipeline.step = broken  # type: ignore[method-assign]
    sight = Sight(pipeline, lambda pose: None)
    sight.watch(time.monotonic).join(5)
    with pytest.raises(RuntimeError, match="USB reset"):
        sight.drain()
    assert sight.done


def test_wall_clock_wrist_poses_are_restamped_into_the_coordinators_clock() -> None:
    got: list[WristPose] = []

    class Node:
        def on_wrist_pose(self, pose: WristPose) -> None:
            got.append(pose)

    release = InputRelease(by_time=False)
    release.node = Node()  # type: ignore[assignment]
    # Stamped in the perception process's clock, which started elsewhere.
    release.wrist_pose(WristPose(1234.5, np.array([1.0, 0.0, 0.3]), latency_s=0.04))
    release.release(7.0)
    assert len(got) == 1 and got[0].stamp == pytest.approx(6.96)
    assert np.allclose(got[0].position, [1.0, 0.0, 0.3])
    # On the simulated clock the stamp is kept: released at stamp + latency.
    timed = InputRelease(by_time=True)
    timed.node = Node()  # type: ignore[assignment]
    timed.wrist_pose(WristPose(2.0, np.zeros(3), latency_s=0.05))
    timed.release(2.04)
    assert len(got) == 1
    timed.release(2.05)
    assert len(got) == 2 and got[1].stamp == 2.0
