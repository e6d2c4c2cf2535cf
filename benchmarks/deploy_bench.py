"""The deployment's figures: the Docker stage's time (cold and cached), image sizes, time to
healthy, and how long a person stays held after ``docker restart`` / ``docker kill`` mid-hug.

    sudo uv run --all-extras python -m benchmarks.deploy_bench [--cold]

Runs ``scripts/docker-test`` (root) and prints the figures its steps report. ``--cold`` gives
the engine an empty data root of its own (no image, no build layer; the Debian root file
system stays cached, as the fresh-machine test that runs before it in CI leaves it).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from benchmarks._common import machine

REPO = Path(__file__).resolve().parent.parent
PREFIX = "docker-test: "


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cold", action="store_true", help="an empty image cache")
    args = parser.parse_args()
    if os.geteuid() != 0:
        print("deploy_bench: needs root (scripts/docker-test starts dockerd)", file=sys.stderr)
        return 1
    env = dict(os.environ)
    empty = tempfile.TemporaryDirectory(dir="/var/tmp") if args.cold else contextlib.nullcontext()
    with empty as cache:
        if cache is not None:
            env["HUGGIEBOT_DOCKER_CACHE"] = cache
        started = time.monotonic()
        done = subprocess.run(
            [str(REPO / "scripts" / "docker-test")],
            env=env,
            capture_output=True,
            text=True,
            check=False,
        )
        wall = time.monotonic() - started
    figures = [
        line.split(PREFIX, 1)[1]
        for line in (done.stdout + done.stderr).splitlines()
        if PREFIX in line
    ]
    print(f"machine: {machine()}")
    print(
        f"Docker stage ({'cold' if args.cold else 'cached'}): {wall / 60:.1f} min, "
        f"exit {done.returncode}"
    )
    for figure in figures:
        print(f"  {figure}")
    if done.returncode != 0:
        print(done.stdout[-3000:], file=sys.stderr)
    return done.returncode


if __name__ == "__main__":
    sys.exit(main())
