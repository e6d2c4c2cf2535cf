"""Foundation figures: codec cost, publish→receive latency, one-hop throughput.

    uv run python -m benchmarks.bus_bench [--quick]

Latency is measured between two OS processes on 127.0.0.1: a publisher process stamps each
ChestSample with the wall clock, this process receives and subtracts. Both peer-to-peer (the
embedded default), through `huggiebot router` (both sides in client mode), and through the
secure router (mutual TLS, the access table; the sensor's and perception's certificates), whose
cost is reported against the plain router in the same run.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time
import timeit
from pathlib import Path

import zenoh

from benchmarks._common import bench_parser, machine, pct
from common.bus import open_session
from common.certs import make_folder
from common.config import BusSettings
from common.keys import Keys
from common.messages import ChestSample
from tests.helpers.procs import free_port

KEY = Keys("bench").chest_sample


def codec_us(n: int) -> float:
    def once() -> None:
        ChestSample.decode(ChestSample(seq=1, t=1.7e9, pressure_pa=101_325.0, mic=12).encode())

    best = min(timeit.repeat(once, number=n, repeat=5))
    return best / n * 1e6


def _settings(mode: str, port: int, certs: str) -> BusSettings:
    return BusSettings(robot="bench", mode=mode, port=port, certs=Path(certs) if certs else None)  # type: ignore[arg-type]


def publisher(mode: str, port: int, rate: float, count: int, certs: str = "") -> None:
    """Child process: wait for the subscriber, then publish ``count`` samples at ``rate``."""
    session = open_session(_settings(mode, port, certs), identity="sensor")
    pub = session.declare_publisher(KEY, congestion_control=zenoh.CongestionControl.BLOCK)
    ready = threading.Event()
    listener = pub.declare_matching_listener(lambda s: ready.set() if s.matching else None)
    ready.wait(10)
    time.sleep(0.3)
    period = 1.0 / rate if rate > 0 else 0.0
    start = time.perf_counter()
    for seq in range(1, count + 1):
        if period:
            target = start + seq * period
            coarse = target - time.perf_counter() - 0.002
            if coarse > 0:
                time.sleep(coarse)  # sleep most of the way, spin the last 2 ms for precision
            while time.perf_counter() < target:
                pass
        pub.put(ChestSample(seq=seq, t=time.time(), pressure_pa=101_325.0, mic=seq % 1024).encode())
    time.sleep(0.5)
    listener.undeclare()
    pub.undeclare()
    session.close()


def measure(mode: str, port: int, rate: float, count: int, certs: str = "") -> dict[str, float]:
    session = open_session(_settings(mode, port, certs), identity="perception")
    latencies: list[float] = []
    arrivals: list[float] = []
    done = threading.Event()

    def on_sample(sample: zenoh.Sample) -> None:
        now = time.time()
        msg = ChestSample.decode(sample.payload.to_bytes())
        latencies.append(now - msg.t)
        arrivals.append(time.perf_counter())
        if msg.seq >= count:
            done.set()

    sub = session.declare_subscriber(KEY, on_sample)
    child = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "benchmarks.bus_bench",
            "--publish",
            mode,
            str(port),
            str(rate),
            str(count),
            certs,
        ],
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    done.wait(timeout=60 + (count / rate if rate else 0))
    child.wait(timeout=30)
    sub.undeclare()
    session.close()
    span = arrivals[-1] - arrivals[0] if len(arrivals) > 1 else float("nan")
    return {
        "received": len(latencies),
        "sent": count,
        "p50_ms": pct(latencies, 50) * 1e3,
        "p99_ms": pct(latencies, 99) * 1e3,
        "rate": (len(arrivals) - 1) / span if span > 0 else float("nan"),
    }


def main() -> None:
    parser = bench_parser(__doc__, quick_help="fewer samples (a smoke run)")
    parser.add_argument("--publish", nargs=5, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.publish:
        mode, port, rate, count, certs = args.publish
        publisher(mode, int(port), float(rate), int(count), certs)
        return
    slow = 90 if args.quick else 900  # 2 s or 20 s at 45 Hz
    flood = 20_000 if args.quick else 100_000
    print(f"machine: {machine()}")
    print(f"ChestSample encode+decode: {codec_us(20_000):.2f} us (target <= 10 us)")
    folder = Path(tempfile.mkdtemp(prefix="bus-bench-certs-"))
    make_folder(folder, ["router", "sensor", "perception"])
    router_port, secure_port = free_port(), free_port()
    routers = [
        subprocess.Popen(
            [
                sys.executable,
                "-m",
                "common.cli",
                "router",
                "--bus-port",
                str(p),
                "--robot",
                "bench",
            ],
            env={**os.environ, **env},
            stderr=subprocess.DEVNULL,
        )
        for p, env in ((router_port, {}), (secure_port, {"HUGGIEBOT_CERTS": str(folder)}))
    ]
    time.sleep(2.0)
    results: dict[str, dict[str, dict[str, float]]] = {}
    try:
        for label, mode, port, where in (
            ("peer-to-peer", "peer", free_port(), ""),
            ("through router", "client", router_port, ""),
            ("secure router", "client", secure_port, str(folder)),
        ):
            at45 = measure(mode, port, 45.0, slow, where)
            fast = measure(mode, port, 10_000.0, flood // 2, where)
            full = measure(mode, port, 0.0, flood, where)
            results[label] = {"at45": at45, "fast": fast, "full": full}
            print(
                f"{label:>15}: 45 Hz p50 {at45['p50_ms']:.3f} ms p99 {at45['p99_ms']:.3f} ms "
                f"({at45['received']}/{at45['sent']} received) | "
                f"10 kHz p50 {fast['p50_ms']:.3f} ms p99 {fast['p99_ms']:.3f} ms | "
                f"flood {full['rate']:,.0f} msg/s p50 {full['p50_ms']:.2f} ms "
                f"p99 {full['p99_ms']:.2f} ms ({full['received']}/{full['sent']} received)"
            )
    finally:
        for router in routers:
            router.terminate()
            router.wait(timeout=5)
        shutil.rmtree(folder, ignore_errors=True)
    plain, secure = results["through router"], results["secure router"]
    print(
        "secure / plain router, same run: 45 Hz p50 "
        f"{secure['at45']['p50_ms'] / plain['at45']['p50_ms']:.2f}x, p99 "
        f"{secure['at45']['p99_ms'] / plain['at45']['p99_ms']:.2f}x; flood throughput "
        f"{secure['full']['rate'] / plain['full']['rate']:.2f}x"
    )
    print("targets: p99 <= 1 ms at 45 Hz; one-hop throughput >= 20,000 msg/s")


if __name__ == "__main__":
    main()
