"""Intel RealSense D435 through pyrealsense2: live, or a recording played back.

A recording is a librealsense file: `.db3` (ROS2 rosbag, what pyrealsense2 >= 2.59's
recorder writes) or a legacy ROS1 `.bag` (older SDKs and the RealSense Viewer; 2.59 still
plays it, though it calls the format deprecated). librealsense picks the reader by the
file's extension.

Colour and depth are streamed together, depth aligned to colour by librealsense's
`align`, and the intrinsics and distortion are the colour stream's, read from the device
(or the recording). Frames are stamped in the node's clock: the device's global timestamps
are host time already (epoch seconds); others are stamped on arrival.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from comanip.perception.vision import deps
from comanip.perception.vision.camera import RGBDFrame
from comanip.perception.vision.errors import VisionError
from comanip.perception.vision.geometry import DISTORTION_MODELS, Intrinsics


class NoCameraError(VisionError):
    """No RealSense device is connected."""


def intrinsics_from_rs(ri: Any) -> Intrinsics:
    """Our Intrinsics from an `rs.intrinsics` (distortion model by its name)."""
    model = str(ri.model).rsplit(".", 1)[-1]  # "distortion.inverse_brown_conrady"
    if model not in DISTORTION_MODELS:
        raise VisionError(f"distortion model {model!r} of this stream is not supported; "
                          f"supported: {list(DISTORTION_MODELS)}")
    return Intrinsics(int(ri.width), int(ri.height), float(ri.fx), float(ri.fy),
                      float(ri.ppx), float(ri.ppy), model,
                      tuple(float(c) for c in ri.coeffs))


def connected_serials() -> list[str]:
    """Serial numbers of the connected RealSense devices."""
    rs = deps.pyrealsense2()
    return [d.get_info(rs.camera_info.serial_number) for d in rs.context().query_devices()]


class RealSenseCamera:
    """A D435 (or a recording of one): colour + depth aligned to colour, at `fps`."""

    def __init__(self, width: int = 640, height: int = 480, fps: int = 30,
                 bag: str | Path | None = None, serial: str | None = None,
                 clock: Callable[[], float] = time.time, timeout_s: float = 2.0) -> None:
        rs = deps.pyrealsense2()
        self._rs, self._clock, self._timeout_ms = rs, clock, int(timeout_s * 1000)
        config = rs.config()
        if bag is not None:
            if not Path(bag).is_file():
                raise VisionError(f"recording {bag} does not exist")
            config.enable_device_from_file(str(bag), repeat_playback=False)
        else:
            serials = connected_serials()
            if not serials:
                raise NoCameraError("no RealSense camera is connected (check the USB 3 cable "
                                    "and `rs-enumerate-devices`)")
            if serial is not None:
                if serial not in serials:
                    raise NoCameraError(f"no RealSense {serial}; connected: {serials}")
                config.enable_device(serial)
            config.enable_stream(rs.stream.color, width, height, rs.format.rgb8, fps)
            config.enable_stream(rs.stream.depth, width, height, rs.format.z16, fps)
        self._pipeline = rs.pipeline()
        try:  # librealsense reports a bad file or a busy device as a RuntimeError
            if bag is not None:
                # Play every recorded frame, as fast as it is read, not at the recording's
                # pace, and from the first: set up the device before start() and keep it
                # paused until the pipeline is started (set up after start(), playback has
                # begun in real time and the first frames are often lost).
                resolved = config.resolve(rs.pipeline_wrapper(self._pipeline))
                playback = resolved.get_device().as_playback()
                playback.set_real_time(False)
                playback.pause()
            profile = self._pipeline.start(config)
        except RuntimeError as exc:
            what = f"cannot play {bag}" if bag is not None else "cannot start the RealSense"
            raise VisionError(f"{what}: {exc}") from exc
        try:
            device = profile.get_device()
            if bag is not None:
                device.as_playback().resume()
            self._depth_unit = float(device.first_depth_sensor().get_depth_scale())
            color = profile.get_stream(rs.stream.color).as_video_stream_profile()
            profile.get_stream(rs.stream.depth)
        except RuntimeError as exc:
            self._pipeline.stop()
            raise VisionError(f"{bag if bag is not None else 'the RealSense'} needs a colour "
                              f"and a depth stream: {exc}") from exc
        self._align = rs.align(rs.stream.color)
        self.intrinsics = intrinsics_from_rs(color.get_intrinsics())
        self.fps = float(color.fps())
        self._is_bag = bag is not None

    def read(self) -> RGBDFrame | None:
        """The next aligned frame; None at the end of a recording (no frame within timeout_s)."""
        while True:  # skip the sets that lack colour or depth
            ok, frames = self._pipeline.try_wait_for_frames(self._timeout_ms)
            if not ok:
                if self._is_bag:
                    return None
                raise VisionError(f"the RealSense sent no frame within {self._timeout_ms} ms")
            arrival = self._clock()
            frames = self._align.process(frames)
            color, depth = frames.get_color_frame(), frames.get_depth_frame()
            if color and depth:
                break
        domain = color.get_frame_timestamp_domain()
        host_time = domain in (self._rs.timestamp_domain.global_time,
                               self._rs.timestamp_domain.system_time)
        stamp = color.get_timestamp() / 1000.0 if host_time else arrival
        rgb = np.asanyarray(color.get_data())
        if rgb.shape[2] == 3 and color.get_profile().format() == self._rs.format.bgr8:
            rgb = rgb[:, :, ::-1]
        depth_m = np.asanyarray(depth.get_data()).astype(np.float32) * np.float32(
            self._depth_unit)
        # A recording's stamps are its own: its transport time is unknown (0).
        transport = 0.0 if self._is_bag else max(self._clock() - stamp, 0.0)
        return RGBDFrame(stamp, np.ascontiguousarray(rgb), depth_m, self.intrinsics,
                         transport_s=transport)

    def close(self) -> None:
        """Stop streaming."""
        self._pipeline.stop()
