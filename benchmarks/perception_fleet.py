"""A fleet of synthetic chest streams against one perception process (see perception_bench)."""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from benchmarks._common import pct
from common.bus import open_session
from common.config import BusSettings
from common.keys import Keys
from common.messages import ChestSample, GestureEstimate, ServiceStatus
from tests.helpers.bus_probe import Probe
from tests.helpers.procs import free_port

RATE = 45.0


def publish(port: int, robots: int, seconds: float) -> None:
    """Every robot: 1 s untouched, then hands on (+60 Pa), at 45 Hz, until ``seconds``."""
    session = open_session(BusSettings(port=port))
    pubs = [session.declare_publisher(Keys(f"r{i:03d}").chest_sample) for i in range(robots)]
    rng = np.random.default_rng(0)
    time.sleep(1.0)
    start = time.perf_counter()
    k = 0
    while True:
        k += 1
        target = start + k / RATE
        now = time.perf_counter()
        if now < target:
            time.sleep(target - now)
        elapsed = k / RATE
        if elapsed > seconds:
            break
        rise = 60.0 if elapsed > 1.0 else 0.0
        noise = rng.normal(0, 2.0, robots)
        mic = rng.integers(5, 60, robots)
        t = time.time()
        for i, pub in enumerate(pubs):
            msg = ChestSample(seq=k, t=t, pressure_pa=101_000.0 + rise + noise[i], mic=int(mic[i]))
            pub.put(msg.encode())
    for pub in pubs:
        pub.undeclare()
    session.close()


def fleet(model: Path, robots: int, seconds: float) -> None:
    port = free_port()
    env = {**os.environ, "HUGGIEBOT_PORT": str(port), "HUGGIEBOT_RUNTIME_INBOX": "100000"}
    perception = subprocess.Popen(
        [sys.executable, "-m", "common.cli", "perception", "--all-robots", "--model", str(model)],
        env=env,
        stderr=subprocess.DEVNULL,
    )
    try:
        with (
            Probe(port, Keys.fleet().perception_gesture, GestureEstimate) as gestures,
            Probe(port, Keys("huggie").status("perception"), ServiceStatus) as status,
        ):
            time.sleep(2.0)
            subprocess.run(
                [
                    sys.executable,
                    "-m",
                    "benchmarks.perception_fleet",
                    str(port),
                    str(robots),
                    str(seconds),
                ],
                env=env,
                check=True,
                timeout=seconds + 60,
            )
            time.sleep(2.0)
            got = gestures.snapshot()
            last = status.snapshot()[-1] if status.snapshot() else None
    finally:
        perception.terminate()
        perception.wait(timeout=10)
    # per robot: contact after 1 s (+3 samples of hysteresis), the baseline's 150 samples,
    # then one estimate at once and one every 10 samples
    after_baseline = (seconds - 1.0) * RATE - 3 - 150
    expected = robots * (1 + max(0, int(after_baseline)) // 10)
    latency = [g.latency_ms for g in got]
    dropped = last.dropped_overflow if last else -1
    print(
        f"fleet of {robots} robots at 45 Hz ({robots * 45:,} samples/s): "
        f"{len(got)}/{expected} expected gesture estimates, inbox overflow {dropped}, "
        f"in-process latency p50 {pct(latency, 50):.1f} ms p99 {pct(latency, 99):.1f} ms"
    )


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("port", type=int)
    parser.add_argument("robots", type=int)
    parser.add_argument("seconds", type=float)
    args = parser.parse_args()
    publish(args.port, args.robots, args.seconds)


if __name__ == "__main__":
    main()
