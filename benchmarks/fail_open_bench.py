"""How long a person stays held when something fails, and how hard they must lean to get out.

Runs the fault-injection suite (tests/integration/test_fail_open.py: the whole simulated
robot, real processes, the MuJoCo arms, a simulated visitor in them) ``--runs`` times and
prints, per case, the median and the largest time from the fault (or the visitor's wish to
leave) to no arm touching them, read from the simulator's contact forces; then the lean-back
force each kind of hug needed. Targets: at most 1.5 s in every case, 1.0 s where the arms'
opening speed allows; a held squeeze needs no more lean than a plain hug. Then the router
killed mid-hug on the secure bus (tests/integration/test_fail_open_router.py, read from
arms-sim's own contact file), ``--runs`` times; then the lean-back in every phase, in-process
(benchmarks/lean_release_bench.py).

    uv run --all-extras python -m benchmarks.fail_open_bench --runs 3
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks import lean_release_bench
from benchmarks._common import machine

TARGET_S = 1.5


def run_suite(out: Path) -> tuple[int, float]:
    env = {**os.environ, "HUGGIEBOT_FAULT_RESULTS": str(out)}
    started = time.monotonic()
    code = subprocess.call(
        [
            sys.executable,
            "-m",
            "pytest",
            "-q",
            "-p",
            "no:cacheprovider",
            "tests/integration/test_fail_open.py",
        ],
        env=env,
    )
    return code, time.monotonic() - started


def router_kill() -> float | None:
    """One run of the router-kill case: seconds to free, from its printed line."""
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "pytest",
            "-q",
            "-s",
            "-p",
            "no:cacheprovider",
            "tests/integration/test_fail_open_router.py",
        ],
        capture_output=True,
        text=True,
        check=False,
    ).stdout
    found = re.search(r"router killed: free after ([0-9.]+) s", out)
    return float(found.group(1)) if found else None


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=3, help="how many times to run the suite")
    args = parser.parse_args()
    by_case: dict[str, list[dict[str, Any]]] = defaultdict(list)
    passed = 0
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.runs):
            out = Path(tmp) / f"run{i}.json"
            code, took = run_suite(out)
            passed += code == 0
            print(f"run {i + 1}/{args.runs}: exit {code} in {took:.0f} s", flush=True)
            if out.exists():
                for outcome in json.loads(out.read_text()):
                    by_case[outcome["case"]].append(outcome)
    print(f"\nmachine: {machine()}")
    print(f"suite passed {passed} of {args.runs} runs\n")
    print(f"| case | from | median s | max s | runs | target {TARGET_S} s |")
    print("|---|---|---|---|---|---|")
    for case, outcomes in by_case.items():
        free = np.array([o["free_s"] for o in outcomes])
        since = outcomes[0]["since"]
        met = "met" if free.max() <= TARGET_S else "**not met**"
        print(
            f"| {case} | {since} | {np.median(free):.2f} | {free.max():.2f} | {len(free)} | {met} |"
        )
    leans = {c: o for c, o in by_case.items() if c.startswith("lean-back")}
    if leans:
        print("\n| lean-back | force at release, N (median, max) | lean start → released, s |")
        print("|---|---|---|")
        for case, outcomes in leans.items():
            force = np.array([o["notes"]["force_n"] for o in outcomes])
            react = np.array([o["notes"]["to_release_s"] for o in outcomes])
            print(
                f"| {case.removeprefix('lean-back, ')} | {np.median(force):.0f}, "
                f"{force.max():.0f} | {np.median(react):.2f} |"
            )
    routers = [router_kill() for _ in range(args.runs)]
    measured = [r for r in routers if r is not None]
    print(
        "\nrouter SIGKILL mid-hug (secure bus), from arms-sim's contact file: "
        + ", ".join(f"{r:.2f} s" for r in measured)
        + (f" ({len(routers) - len(measured)} runs failed)" if len(measured) < len(routers) else "")
    )
    print("\nlean-back in every phase, in-process (benchmarks/lean_release_bench.py):")
    lean_release_bench.table()
    return 0 if passed == args.runs else 1


if __name__ == "__main__":
    raise SystemExit(main())
