"""Vision figures: core frames/s on one core, and depth frame in → UserObservation out.

    uv run --all-extras python -m benchmarks.vision_bench [--quick]

1. The core alone, pinned to one CPU with OpenCV on one thread, on 1280 x 720 RealSense-like
   frames of a person walking in (rendered and noised beforehand, so only vision is timed).
2. A real `huggiebot vision` process fed those frames over the bus at 30 Hz: the service's own
   figure (frame arrives in its mailbox → UserObservation handed to Zenoh) from its status, and
   the figure seen from outside (frame published → its UserObservation received here), which
   adds encoding and two Zenoh hops of a 1.8 MB frame and a small reply.
"""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time

import cv2
import numpy as np
import zenoh

from benchmarks._common import begin, bench_parser, pct
from common.bus import open_session
from common.config import BusSettings
from common.keys import Keys
from common.messages import DepthFrame, ServiceStatus, UserObservation
from common.runtime import wait_for_services
from services.vision import preview
from services.vision.core import FrameResult, VisionCore
from services.vision.settings import VisionSettings
from sim.camera.camera import CameraSim
from sim.camera.noise import NoiseModel
from sim.camera.scenario import two_people, walk_in
from tests.helpers.bus_probe import Probe
from tests.helpers.procs import free_port

KEYS = Keys("huggie")


def frames(n: int) -> list[DepthFrame]:
    sim = CameraSim(walk_in(wait_s=1.0), rate_hz=30, noise=NoiseModel(), seed=1)
    return [sim.frame(i / 30) for i in range(n)]


def core_rate(batch: list[DepthFrame], repeat: int) -> tuple[float, list[float]]:
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    cv2.setNumThreads(1)
    times = []
    for r in range(repeat):
        core = VisionCore(VisionSettings())
        for f in batch:
            shifted = DepthFrame(seq=f.seq, t=f.t + r * 100, depth_mm=f.depth_mm, fx=f.fx,
                                 fy=f.fy, cx=f.cx, cy=f.cy)  # fmt: skip
            start = time.perf_counter()
            core.process(shifted)
            times.append(time.perf_counter() - start)
    return len(times) / sum(times), times


def preview_ms(batch: list[DepthFrame]) -> float:
    core = VisionCore(VisionSettings())
    costs = []
    for f in batch:
        result = core.process(f)
        if isinstance(result, FrameResult):
            start = time.perf_counter()
            preview.encode(preview.draw(f, result, 320, 4.5), 1, f.t, 70)
            costs.append(time.perf_counter() - start)
    return float(np.median(costs)) * 1e3


def sim_ms(n: int) -> tuple[float, float]:
    sim = CameraSim(two_people(), noise=NoiseModel())
    render, noise = [], []
    for i in range(n):
        a = time.perf_counter()
        clean = sim.depth_m(i / 30)
        b = time.perf_counter()
        sim.depth_mm(i / 30, clean)
        noise.append(time.perf_counter() - b)
        render.append(b - a)
    return float(np.median(render)) * 1e3, float(np.median(noise)) * 1e3


def through_the_bus(batch: list[DepthFrame], seconds: float) -> tuple[list[float], object]:
    port = free_port()
    env = {**os.environ, "HUGGIEBOT_PORT": str(port), "PYTHONUNBUFFERED": "1"}
    env["HUGGIEBOT_RUNTIME_STATUS_PERIOD_S"] = "0.5"
    vision = subprocess.Popen(
        [sys.executable, "-m", "common.cli", "vision"], env=env, stderr=subprocess.DEVNULL
    )
    received: dict[float, float] = {}
    lock = threading.Lock()

    def on_user(sample: zenoh.Sample) -> None:
        obs = UserObservation.decode(sample.payload.to_bytes())
        with lock:
            received[obs.t] = time.time()

    sent: list[float] = []
    try:
        session = open_session(BusSettings(port=port))
        sub = session.declare_subscriber(KEYS.vision_user, on_user)
        pub = session.declare_publisher(KEYS.camera_depth)
        with Probe(port, KEYS.status("vision"), ServiceStatus) as status:
            wait_for_services(session, KEYS, ["vision"], timeout_s=20)
            time.sleep(1.0)
            start = time.time()
            i = 0
            while time.time() - start < seconds:
                f = batch[i % len(batch)]
                t = time.time()
                pub.put(DepthFrame(seq=i + 1, t=t, depth_mm=f.depth_mm, fx=f.fx, fy=f.fy,
                                   cx=f.cx, cy=f.cy).encode())  # fmt: skip
                sent.append(t)
                i += 1
                time.sleep(max(0.0, start + i / 30 - time.time()))
            time.sleep(1.2)
            last = status.snapshot()[-1] if status.snapshot() else None
        sub.undeclare()
        pub.undeclare()
        session.close()
    finally:
        vision.terminate()
        vision.wait(timeout=5)
    with lock:
        delays = [received[t] - t for t in sent if t in received]
    print(f"  frames sent {len(sent)}, answered {len(delays)}")
    return delays, last


def main() -> None:
    args = begin(bench_parser(__doc__))
    batch = frames(60 if args.quick else 120)
    render, noise = sim_ms(10 if args.quick else 30)
    print(f"simulated camera, two people: render {render:.1f} ms + noise {noise:.1f} ms a frame")
    print(f"preview draw + JPEG: {preview_ms(batch[:30]):.2f} ms (at 2 Hz)")
    delays, status = through_the_bus(batch, 4.0 if args.quick else 20.0)
    if isinstance(status, ServiceStatus):
        d = status.detail
        print(
            "inside the service, frame in mailbox -> UserObservation to Zenoh: "
            f"p50 {d.get('frame_to_publish_p50_ms')} ms, p99 {d.get('frame_to_publish_p99_ms')} "
            f"ms (target p99 <= 20 ms); skipped {d.get('skipped')}, processed {d.get('processed')}"
        )
    print(
        "frame published -> its UserObservation received (two Zenoh hops, 1.8 MB out): "
        f"p50 {pct(delays, 50) * 1e3:.2f} ms, p99 {pct(delays, 99) * 1e3:.2f} ms"
    )
    rate, times = core_rate(batch, 2 if args.quick else 5)
    print(
        f"vision core, 1280x720 depth, one core: {rate:.0f} frames/s (target >= 30); "
        f"per frame p50 {pct(times, 50) * 1e3:.2f} ms, p99 {pct(times, 99) * 1e3:.2f} ms"
    )


if __name__ == "__main__":
    main()
