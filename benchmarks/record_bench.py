"""Recording and replay figures: does ``huggiebot record`` keep up, what it costs, and how
exactly ``huggiebot replay`` keeps the recorded timing.

1. The whole simulated robot (``huggiebot sim --quick``, depth frames included) recorded for
   ``--seconds``: messages, MB, messages missing by sequence number, dropped by the recorder,
   and the recorder's CPU seconds per MB recorded.
2. Every non-image key at ten times its robot rate (a synthetic publisher of real messages,
   about 6,600 per second): published against recorded, per key.
3. Replay at 1x of the simulated robot's recording (its non-image keys) into a second
   recorder: the timing error of each arrival against the recorded spacing, p50/p99/max.

    uv run --frozen python -m benchmarks.record_bench [--seconds 30]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks._common import machine, pct
from tests.helpers.procs import HUGGIEBOT, free_port, loopback_env

# key (relative to the robot) → robot rate, Hz: what the simulated robot publishes
ROBOT_RATES = {
    "chest/sample": 45.0,
    "chest/status": 1.0,
    "vision/user": 15.0,
    "perception/gesture": 4.5,
    "arms/state": 100.0,
    "driver/arms/left/feedback": 100.0,
    "driver/arms/right/feedback": 100.0,
    "driver/arms/left/command": 100.0,
    "driver/arms/right/command": 100.0,
    "sim/truth": 60.0,
    "sim/person": 10.0,
    "heartbeat/behavior": 10.0,
    "heartbeat/perception": 10.0,
    **{f"status/{s}": 1.0 for s in ("sensor", "vision", "perception", "behavior", "arms")},
}


def _run(args: list[str], env: dict[str, str], log: Path) -> subprocess.Popen[bytes]:
    with open(log, "wb") as out:
        return subprocess.Popen(args, env=env, stdout=out, stderr=subprocess.STDOUT)


def _cpu_s(proc: subprocess.Popen[bytes], timeout: float) -> float:
    """Wait for a child and return its user + system CPU seconds."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        pid, _status, usage = os.wait4(proc.pid, os.WNOHANG)
        if pid:
            proc.returncode = 0
            return usage.ru_utime + usage.ru_stime
        time.sleep(0.05)
    proc.kill()
    raise RuntimeError(f"{proc.args!r} did not finish in {timeout} s")


def _summary(path: Path) -> dict[str, str]:
    from common.recording import read_info

    return read_info(path).metadata.get("huggiebot.summary", {})


def whole_robot(work: Path, seconds: float) -> Path:
    env = loopback_env(free_port())
    out = work / "robot.mcap"
    rec = _run([*HUGGIEBOT, "record", "-o", str(out), "--quiet"], env, work / "rec.log")
    time.sleep(1.0)
    sim = _run(
        [*HUGGIEBOT, "sim", "--quick", "--duration", str(seconds), "--summary-every", "60"],
        env,
        work / "sim.log",
    )
    sim.wait(timeout=seconds + 240)
    time.sleep(1.0)
    rec.send_signal(2)
    cpu = _cpu_s(rec, 60)
    s = _summary(out)
    mb = out.stat().st_size / 1e6
    raw = sum(_raw_sizes(out).values()) / 1e6
    print(f"\n1. the whole simulated robot for {seconds:.0f} s (depth frames included)")
    print(f"   messages recorded        {s.get('records')}")
    print(f"   payload                  {raw:.1f} MB ({mb:.1f} MB on disk, lz4 chunks)")
    print(f"   missing by seq           {s.get('missing_by_seq')}  ({s.get('missing_per_key')})")
    print(f"   dropped by the recorder  {s.get('dropped_by_recorder')}")
    print(f"   recorder CPU             {cpu:.1f} s = {cpu / raw * 1e3:.0f} ms per MB of payload")
    return out


def _raw_sizes(path: Path) -> dict[str, int]:
    from common.recording import read_records

    sizes: dict[str, int] = {}
    for r in read_records(path, note=lambda _m: None):
        sizes[r.key] = sizes.get(r.key, 0) + len(r.payload)
    return sizes


PUBLISHER = r"""
import heapq, json, sys, time
import zenoh
from common.bus import open_session
from common.config import Source
from common.messages import wire_encoding
from common.runtime import ServiceSettings
from benchmarks.record_bench import ROBOT_RATES
from tests.helpers.sample_messages import sample_message
factor, seconds = float(sys.argv[1]), float(sys.argv[2])
session = open_session(ServiceSettings.load(Source()).bus)
pubs = {}
for key in ROBOT_RATES:
    cls = type(sample_message(key, 1, time.time()))
    pubs[key] = session.declare_publisher(f"huggiebot/huggie/{key}", encoding=wire_encoding(cls))
time.sleep(1.5)
start = time.monotonic()
due = [(start, key) for key in ROBOT_RATES]
heapq.heapify(due)
sent = {key: 0 for key in ROBOT_RATES}
while due:
    when, key = heapq.heappop(due)
    if when > start + seconds:
        continue
    delay = when - time.monotonic()
    if delay > 0:
        time.sleep(delay)
    sent[key] += 1
    pubs[key].put(sample_message(key, sent[key], time.time()).encode())
    heapq.heappush(due, (when + 1.0 / (ROBOT_RATES[key] * factor), key))
elapsed = time.monotonic() - start
time.sleep(0.5)
session.close()
print(json.dumps({"sent": sent, "elapsed": elapsed}))
"""


def ten_times(work: Path, seconds: float) -> None:
    env = {**loopback_env(free_port()), "PYTHONPATH": str(Path(__file__).resolve().parents[1])}
    out = work / "tenx.mcap"
    rec = _run([*HUGGIEBOT, "record", "-o", str(out), "--quiet"], env, work / "rec10.log")
    time.sleep(1.0)
    pub = subprocess.run(
        [sys.executable, "-c", PUBLISHER, "10", str(seconds)],
        env=env,
        capture_output=True,
        text=True,
        timeout=seconds + 60,
        check=True,
    )
    report = json.loads(pub.stdout.strip().splitlines()[-1])
    time.sleep(1.0)
    rec.send_signal(2)
    cpu = _cpu_s(rec, 60)
    counts: dict[str, int] = {}
    from common.recording import read_records

    for r in read_records(out, note=lambda _m: None):
        rel = r.key.split("/", 2)[2]
        counts[rel] = counts.get(rel, 0) + 1
    sent, elapsed = report["sent"], report["elapsed"]
    total_sent = sum(sent.values())
    total_got = sum(counts.get(k, 0) for k in sent)
    s = _summary(out)
    print(f"\n2. every non-image key at 10x its robot rate for {seconds:.0f} s")
    print(
        f"   published {total_sent} ({total_sent / elapsed:.0f}/s), recorded {total_got}, "
        f"missing by seq {s.get('missing_by_seq')}, recorder CPU {cpu:.1f} s"
    )
    for key, n in sorted(sent.items()):
        got = counts.get(key, 0)
        flag = "" if got == n else f"  <- {n - got} lost"
        print(f"   {key:<28} {ROBOT_RATES[key] * 10:7.0f} Hz  sent {n:6d}  recorded {got:6d}{flag}")


def replay_timing(work: Path, source: Path) -> None:
    env = loopback_env(free_port())
    out = work / "again.mcap"
    rec = _run([*HUGGIEBOT, "record", "-o", str(out), "--quiet"], env, work / "rec2.log")
    time.sleep(1.0)
    replay = [*HUGGIEBOT, "replay", str(source), "--keep-time", "--quiet"]
    replay += ["--exclude", "camera/**", "--exclude", "vision/preview"]
    played = subprocess.run(replay, env=env, check=True, timeout=600, capture_output=True)
    time.sleep(0.5)
    rec.send_signal(2)
    _cpu_s(rec, 60)
    from common.recording import LIVELINESS, read_records

    def pairs(path: Path) -> dict[tuple[str, bytes], int]:
        return {
            (r.key, r.payload): r.log_ns
            for r in read_records(path, note=lambda _m: None)
            if r.kind != LIVELINESS and not r.key.endswith(("camera/depth", "vision/preview"))
        }

    original, again = pairs(source), pairs(out)
    common_keys = [k for k in original if k in again]
    o = np.array([original[k] for k in common_keys], dtype=np.int64)
    a = np.array([again[k] for k in common_keys], dtype=np.int64)
    err_ms = np.abs(((a - a[0]) - (o - o[0])) / 1e6)
    err_ms = np.abs(err_ms - np.median(err_ms))  # the constant latency is not a timing error
    print("\n3. replay at 1x into a second recorder (non-image keys)")
    print(f"   the player's own lateness: {played.stderr.decode().strip().splitlines()[-1]}")
    print(f"   messages {len(common_keys)} of {len(original)} matched")
    print(
        f"   timing error p50 {pct(err_ms, 50):.2f} ms, p99 {pct(err_ms, 99):.2f} ms, "
        f"max {err_ms.max():.2f} ms (target p99 <= 2 ms)"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=30.0)
    args = parser.parse_args()
    print(f"machine: {machine()}")
    with tempfile.TemporaryDirectory(prefix="record-bench-") as tmp:
        work = Path(tmp)
        recording = whole_robot(work, args.seconds)
        ten_times(work, min(args.seconds, 15.0))
        replay_timing(work, recording)


if __name__ == "__main__":
    main()
