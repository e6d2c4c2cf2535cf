"""Where depth frames come from, behind one small interface.

- ``BusSource``: DepthFrames on ``camera/depth`` — what the simulator and replays publish.
- ``RealSenseSource``: an Intel RealSense through pyrealsense2, live, or playing a recording
  (``rs.config.enable_device_from_file``; librealsense ≥ 2.57 records ROS 2 ``.db3`` files and
  still plays the older ROS 1 ``.bag`` ones).

Every source hands DepthFrames (uint16 millimetres + pinhole intrinsics) to one ``emit``
callback; ``run(stop)`` produces until ``stop`` is set or a recording ends.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from common.fields import Scalar
from common.messages import DepthFrame
from common.runtime import Service

log = logging.getLogger("huggiebot.vision")

Emit = Callable[[DepthFrame], None]
RETRY_S = 2.0
WAIT_MS = 1000
PLAUSIBLE_UNIX_S = 1e9  # device timestamps above this are wall-clock milliseconds already


class DepthSource(Protocol):
    description: str

    def start(self, emit: Emit) -> None:
        """Called once before the service runs."""

    def run(self, stop: threading.Event) -> None:
        """Produce frames until ``stop`` is set, or return early when a recording ends."""

    def stats(self) -> dict[str, Scalar]: ...


class BusSource:
    """Frames published by someone else on ``camera/depth`` (decoding and validation, and
    counting what fails them, are the runtime's)."""

    def __init__(self, service: Service, key: str) -> None:
        self.service = service
        self.key = key
        self.description = f"bus {key}"
        self.frames = 0

    def start(self, emit: Emit) -> None:
        def on_frame(frame: DepthFrame, _key: str) -> None:
            self.frames += 1
            emit(frame)

        self.service.subscribe(self.key, DepthFrame, on_frame)

    def run(self, stop: threading.Event) -> None:
        stop.wait()

    def stats(self) -> dict[str, Scalar]:
        return {"source_frames": self.frames}


class RealSenseSource:
    """A live RealSense (``bag_file`` None) or a recording played through the same SDK."""

    def __init__(
        self,
        *,
        bag_file: Path | None = None,
        serial: str = "",
        width: int = 1280,
        height: int = 720,
        fps: int = 30,
        real_time: bool = True,
        loop: bool = False,
        clock: Callable[[], float] = time.time,
    ) -> None:
        self.bag_file = bag_file
        self.serial = serial
        self.size = (width, height, fps)
        self.real_time = real_time
        self.loop = loop
        self.clock = clock
        self.description = f"RealSense recording {bag_file}" if bag_file else "RealSense camera"
        self.emit: Emit | None = None
        self.frames = 0
        self.skipped = 0
        self.timeouts = 0
        self.connected = False
        self.ended = False
        self._last_number: int | None = None
        self._time = _Timeline()

    def start(self, emit: Emit) -> None:
        self.emit = emit

    def stats(self) -> dict[str, Scalar]:
        return {
            "source_frames": self.frames,
            "source_skipped": self.skipped,
            "source_timeouts": self.timeouts,
            "camera_connected": self.connected,
        }

    def run(self, stop: threading.Event) -> None:
        import pyrealsense2 as rs

        missing = 0
        while not stop.is_set():
            if self.bag_file is None and not self._device_present(rs):
                missing += 1
                if missing in (1, 10) or missing % 100 == 0:
                    log.warning(
                        "no RealSense camera%s; retrying every %.0f s", self._which, RETRY_S
                    )
                stop.wait(RETRY_S)
                continue
            missing = 0
            pipeline = rs.pipeline()
            try:
                profile = pipeline.start(self._config(rs))
            except RuntimeError as exc:
                if self.bag_file is not None:
                    raise RuntimeError(f"cannot play {self.bag_file}: {exc}") from exc
                log.warning("no RealSense camera (%s); retrying every %.0f s", exc, RETRY_S)
                stop.wait(RETRY_S)
                continue
            self.connected = True
            log.info("%s started", self.description)
            try:
                if self.bag_file is not None:
                    profile.get_device().as_playback().set_real_time(self.real_time)
                finished = self._stream(rs, pipeline, profile, stop)
            finally:
                self.connected = False
                pipeline.stop()
            if finished and not self.loop:
                self.ended = True
                log.info("recording %s ended after %d frames", self.bag_file, self.frames)
                return

    @property
    def _which(self) -> str:
        return f" with serial {self.serial}" if self.serial else ""

    def _device_present(self, rs: Any) -> bool:
        """Look before starting: the SDK's pipeline.start waits ~15 s for an absent camera."""
        serials = [d.get_info(rs.camera_info.serial_number) for d in rs.context().query_devices()]
        return bool(serials) and (not self.serial or self.serial in serials)

    def _config(self, rs: Any) -> Any:
        cfg = rs.config()
        if self.bag_file is not None:
            cfg.enable_device_from_file(str(self.bag_file), repeat_playback=False)
            return cfg
        if self.serial:
            cfg.enable_device(self.serial)
        width, height, fps = self.size
        cfg.enable_stream(rs.stream.depth, width, height, rs.format.z16, fps)
        return cfg

    def _stream(self, rs: Any, pipeline: Any, profile: Any, stop: threading.Event) -> bool:
        """Frames until stop (False) or the end of a recording (True)."""
        playback = profile.get_device().as_playback() if self.bag_file is not None else None
        while not stop.is_set():
            ok, frames = pipeline.try_wait_for_frames(WAIT_MS)
            if not ok:
                if playback is not None and playback.current_status() == rs.playback_status.stopped:
                    return True
                self.timeouts += 1
                if playback is None and self.timeouts % 5 == 0:
                    log.warning("no depth frame from the camera for %d s", self.timeouts)
                continue
            depth = frames.get_depth_frame()
            if not depth:
                continue
            frame = self._convert(rs, depth)
            if frame is not None and self.emit is not None:
                self.frames += 1
                self.emit(frame)
        return False

    def _convert(self, rs: Any, depth: Any) -> DepthFrame | None:
        number = int(depth.get_frame_number())
        if self._last_number is not None and number > self._last_number + 1:
            self.skipped += number - self._last_number - 1
        self._last_number = number
        raw = np.asanyarray(depth.get_data())
        units_mm = float(depth.get_units()) * 1000.0
        if abs(units_mm - 1.0) < 1e-6:
            mm = raw.astype(np.uint16, copy=True)
        else:
            mm = np.clip(np.rint(raw * units_mm), 0, 65535).astype(np.uint16)
        intr = depth.profile.as_video_stream_profile().get_intrinsics()
        return DepthFrame(
            seq=number + 1,
            t=self._time.map(float(depth.get_timestamp()) / 1000.0, self.clock),
            depth_mm=mm,
            fx=float(intr.fx),
            fy=float(intr.fy),
            cx=float(intr.ppx),
            cy=float(intr.ppy),
        )


class _Timeline:
    """Device seconds → message time: wall-clock stamps pass through; others (a recording's
    relative times, a device's hardware clock) start at the wall clock and keep their spacing.
    A recording that plays again continues after its last frame instead of going back."""

    def __init__(self) -> None:
        self.offset: float | None = None
        self.last = 0.0

    def map(self, device_s: float, clock: Callable[[], float]) -> float:
        if self.offset is None:
            self.offset = 0.0 if device_s > PLAUSIBLE_UNIX_S else clock() - device_s
        t = device_s + self.offset
        if t <= self.last:
            self.offset += self.last - t + 1e-3
            t = self.last + 1e-3
        self.last = t
        return t
