"""Simulated frames → a real RealSense recording, written by the SDK itself.

pyrealsense2's software device plays the camera: a depth sensor with one Z16 video stream
carrying the frames' intrinsics and a depth unit of 1 mm, and ``rs.recorder`` writes what it
streams, exactly as it would record a D435. The file then plays back through
``rs.config.enable_device_from_file`` like any recording. librealsense ≥ 2.57 writes ROS 2
bags (``.db3``, SQLite) and refuses any other extension; it still *plays* ROS 1 ``.bag`` files.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from common.messages import DepthFrame

WAIT_MS = 2000


def record(frames: Iterable[DepthFrame], path: Path, fps: int = 30) -> int:
    """Write every frame (all of one size and intrinsics) to ``path``; returns the count."""
    import pyrealsense2 as rs

    if path.suffix != ".db3":
        raise ValueError(f"{path}: librealsense records ROS 2 bags only; use a .db3 name")
    stream = iter(frames)
    first = next(stream, None)
    if first is None:
        raise ValueError("no frames to record")
    height, width = first.depth_mm.shape
    device = rs.software_device()
    sensor = device.add_sensor("Stereo Module")
    intr = rs.intrinsics()
    intr.width, intr.height = width, height
    intr.fx, intr.fy, intr.ppx, intr.ppy = first.fx, first.fy, first.cx, first.cy
    intr.model = rs.distortion.none
    intr.coeffs = [0.0] * 5
    video = rs.video_stream()
    video.type, video.index, video.uid = rs.stream.depth, 0, 0
    video.width, video.height, video.fps, video.bpp = width, height, fps, 2
    video.fmt = rs.format.z16
    video.intrinsics = intr
    profile = sensor.add_video_stream(video).as_video_stream_profile()
    sensor.add_read_only_option(rs.option.depth_units, 0.001)
    recorder = rs.recorder(str(path), device)
    queue = rs.frame_queue(4)
    sensor.open(profile)
    sensor.start(queue)
    count = 0
    try:
        for count, frame in enumerate(itertools.chain([first], stream), start=1):
            if frame.depth_mm.shape != (height, width):
                raise ValueError(f"frame {count} is {frame.depth_mm.shape}, not {(height, width)}")
            pixels = np.ascontiguousarray(frame.depth_mm, dtype=np.uint16)
            sw = rs.software_video_frame()
            sw.pixels = pixels
            sw.bpp, sw.stride = 2, width * 2
            sw.timestamp = frame.t * 1000.0
            sw.domain = rs.timestamp_domain.system_time
            sw.frame_number = count - 1
            sw.profile = profile
            sensor.on_video_frame(sw)
            queue.wait_for_frame(WAIT_MS)
    finally:
        sensor.stop()
        sensor.close()
        del recorder  # the recorder writes the file's end when it goes
    return count
