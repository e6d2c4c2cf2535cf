"""Chest sensor figures: line parser throughput, and serial line in → sample on the bus.

    uv run --all-extras python -m benchmarks.sensor_bench [--quick]

The latency is measured from outside: the fake board notes the wall time of each line it
writes into the pty; a subscriber on the bus notes when the matching ChestSample arrives. That
includes the pty, the real `huggiebot sensor` process and one Zenoh hop, so it bounds the
service's own line-in → published time from above.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
import timeit
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from benchmarks._common import begin, bench_parser, pct
from common.keys import Keys
from common.messages import ChestSample, ServiceStatus
from services.sensor.protocol import format_line, parse_line
from sim.chestboard import FakeChestBoard
from tests.helpers.bus_probe import Probe
from tests.helpers.procs import free_port


def parser_rate(n: int) -> float:
    rng = np.random.default_rng(0)
    lines = [
        format_line(int(ms), float(p), int(m))
        for ms, p, m in zip(
            np.arange(n) * 22,
            rng.uniform(95_000, 105_000, n),
            rng.integers(0, 1024, n),
            strict=True,
        )
    ]
    best = min(timeit.repeat(lambda: [parse_line(line) for line in lines], number=1, repeat=5))
    return n / best


def ramp() -> Iterator[tuple[float, int]]:
    i = 0
    while True:
        i += 1
        yield 100_000.0 + (i % 50_000) * 0.01, i % 1024


def line_to_bus(seconds: float) -> tuple[list[float], int, ServiceStatus | None]:
    port = free_port()
    env = {**os.environ, "HUGGIEBOT_PORT": str(port), "PYTHONUNBUFFERED": "1"}
    with tempfile.TemporaryDirectory() as tmp:
        link = Path(tmp) / "chest"
        with FakeChestBoard(ramp(), link) as board:
            sensor = subprocess.Popen(
                [sys.executable, "-m", "common.cli", "sensor", "--port", str(link)],
                env=env,
                stderr=subprocess.DEVNULL,
            )
            try:
                with (
                    Probe(port, Keys("huggie").chest_sample, ChestSample) as probe,
                    Probe(port, Keys("huggie").status("sensor"), ServiceStatus) as status,
                ):
                    time.sleep(3.0)  # the sensor connects
                    first = len(board.sent)
                    time.sleep(seconds)
                    sent = board.sent[first:]
                    time.sleep(1.2)
                    last = status.snapshot()[-1] if status.snapshot() else None
                    arrivals = {
                        (round(m.pressure_pa, 2), m.mic): at
                        for m, at in zip(probe.snapshot(), probe.arrivals, strict=False)
                    }
            finally:
                sensor.terminate()
                sensor.wait(timeout=5)
    delays = [
        arrivals[(s.pressure_pa, s.mic)] - s.wall
        for s in sent
        if (s.pressure_pa, s.mic) in arrivals
    ]
    return delays, len(sent), last


def corpus_seconds() -> float:
    """The 32 x 16 corpus generated in memory and written to disk, on one core."""
    from sim.touch.corpus import write_corpus

    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        write_corpus(Path(tmp) / "corpus", users=32, hugs=16, seed=0)
        return time.perf_counter() - start


def main() -> None:
    args = begin(bench_parser(__doc__))
    print(f"line parser: {parser_rate(50_000):,.0f} lines/s on one core (target >= 200,000)")
    print(f"32 x 16 corpus generated and written: {corpus_seconds():.1f} s (target <= 30 s)")
    seconds = 5.0 if args.quick else 30.0
    delays, sent, status = line_to_bus(seconds)
    print(f"ChestSample rate on the bus: {len(delays) / seconds:.1f} Hz (board at 45 Hz)")
    if status is not None:
        d = status.detail
        print(
            "inside the service, serial read -> handed to Zenoh (last 2000 lines): "
            f"p50 {d.get('line_to_publish_p50_ms')} ms, p99 {d.get('line_to_publish_p99_ms')} ms"
        )
    print(
        f"serial line in -> ChestSample received on the bus: p50 {pct(delays, 50) * 1e3:.2f} ms, "
        f"p99 {pct(delays, 99) * 1e3:.2f} ms over {len(delays)}/{sent} lines (target p99 <= 2 ms)"
    )


if __name__ == "__main__":
    main()
