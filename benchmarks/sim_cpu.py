"""What the simulated camera and vision cost: ``huggiebot sim --quick`` with them and without.

Runs the whole simulated robot twice for ``--seconds`` each, on a loopback bus of its own:
once as it is (the world renders a 1280 x 720 depth frame 15 times a second, vision segments
it) and once with ``--no-camera`` (the world says where its people stand and vision's stand-in
tracks them: no frames, no vision service). For each run it prints

- the process tree's CPU: user + system seconds of the launcher and every child it waited for
  (from ``wait4``), and that as a share of one core over the run;
- the machine's busy time over the run, both cores, from ``/proc/stat`` (anything else running
  counts too: run it on a quiet machine);
- the bytes put on the bus (every payload under ``huggiebot/``, heard by a subscriber here);
- the hugs the robot gave, from the launcher's end summary;

and then the ratio of the two. The start-up (the services' imports and the bus) is inside
the window, the same for both runs.

    uv run --frozen python -m benchmarks.sim_cpu [--seconds 60] [--model PATH]
"""

from __future__ import annotations

import os
import re
import subprocess
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import zenoh

from benchmarks._common import begin, bench_parser
from common.bus import open_session
from common.config import BusSettings
from sim.default_model import ensure_model
from tests.helpers.procs import HUGGIEBOT, free_port, loopback_env


@dataclass(frozen=True)
class Figures:
    seconds: float
    tree_cpu_s: float
    busy_s: float
    """Both cores' busy time over the run, from /proc/stat."""
    bus_mb: float
    hugs: int


def busy_jiffies() -> tuple[int, int]:
    """(busy, total) jiffies of all cores since boot: /proc/stat's first line."""
    with open("/proc/stat") as fh:
        values = [int(v) for v in fh.readline().split()[1:]]
    idle = values[3] + values[4]  # idle and iowait
    return sum(values) - idle, sum(values)


class BusBytes:
    """Every payload's length on the run's bus."""

    def __init__(self, port: int) -> None:
        self.bytes = 0
        self._lock = threading.Lock()
        self._session = open_session(BusSettings(port=port))
        self._sub = self._session.declare_subscriber("huggiebot/**", self._on)

    def _on(self, sample: zenoh.Sample) -> None:
        with self._lock:
            self.bytes += len(sample.payload)

    def close(self) -> int:
        self._sub.undeclare()
        self._session.close()
        return self.bytes


def run_sim(model: Path, seconds: float, camera: bool, work: Path) -> Figures:
    port = free_port()
    env = loopback_env(port, status_period_s=1.0)
    argv = [*HUGGIEBOT, "sim", "--quick", "--no-face", "--model", str(model)]
    argv += ["--duration", str(seconds), "--summary-every", "30", "--runs-dir", str(work)]
    if not camera:
        argv.append("--no-camera")
    out = work / ("camera.txt" if camera else "no-camera.txt")
    bus = BusBytes(port)
    busy0, _ = busy_jiffies()
    started = time.monotonic()
    with open(out, "wb") as log:
        proc = subprocess.Popen(argv, env=env, stdout=log, stderr=subprocess.STDOUT)
    _pid, status, usage = os.wait4(proc.pid, 0)
    elapsed = time.monotonic() - started
    busy1, _ = busy_jiffies()
    payload = bus.close()
    if os.waitstatus_to_exitcode(status) != 0:
        raise SystemExit(f"huggiebot sim failed; its output: {out}")
    text = out.read_text()
    hugs = re.search(r"== \d+ visitor\(s\), (\d+) hug\(s\)", text)
    tick = os.sysconf("SC_CLK_TCK")
    return Figures(
        elapsed,
        usage.ru_utime + usage.ru_stime,
        (busy1 - busy0) / tick,
        payload / 1e6,
        int(hugs.group(1)) if hugs else 0,
    )


def report(name: str, f: Figures) -> None:
    cores = os.cpu_count() or 1
    print(
        f"{name:>11}: {f.seconds:5.1f} s; process tree CPU {f.tree_cpu_s:6.1f} s "
        f"({f.tree_cpu_s / f.seconds:4.0%} of one core); machine busy {f.busy_s:6.1f} s of "
        f"{cores * f.seconds:.0f} core-s ({f.busy_s / (cores * f.seconds):4.0%}); bus "
        f"{f.bus_mb:8.1f} MB ({f.bus_mb / f.seconds:5.2f} MB/s); hugs {f.hugs}"
    )


def main() -> None:
    parser = bench_parser(__doc__, quick_help="20 s per run instead of --seconds")
    parser.add_argument("--seconds", type=float, default=60.0, help="length of each run")
    parser.add_argument(
        "--model", type=Path, default=Path("models/gesture.onnx"), help="gesture model"
    )
    args = begin(parser)
    seconds = 20.0 if args.quick else args.seconds
    ensure_model(args.model)
    with tempfile.TemporaryDirectory(prefix="sim-cpu-") as tmp:
        work = Path(tmp)
        with_camera = run_sim(args.model, seconds, True, work)
        report("camera", with_camera)
        without = run_sim(args.model, seconds, False, work)
        report("--no-camera", without)
    print(
        f"ratio camera / --no-camera: process tree CPU "
        f"{with_camera.tree_cpu_s / without.tree_cpu_s:.2f}x, machine busy "
        f"{with_camera.busy_s / without.busy_s:.2f}x, bus bytes "
        f"{with_camera.bus_mb / max(without.bus_mb, 1e-9):.0f}x"
    )


if __name__ == "__main__":
    main()
