"""``huggiebot sim``: the whole robot in simulation on this machine.

The simulated world stands where the hardware stands: a fake chest board on a pseudo-terminal
(fed by the touch model: nobody, then a visitor's hug, then nobody...), and the real services
run unchanged against it as separate processes on the bus. The launcher supervises them
(restarting one that dies, as compose would), prints a one-line summary every few seconds and
stops everything cleanly on Ctrl-C or after ``--duration``.
"""

from __future__ import annotations

import argparse
import logging
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from common import logs
from common.cli import COMMANDS
from common.config import Source
from common.messages import BehaviorState, SensorStatus, ServiceStatus, SimTruth
from common.runtime import Service, ServiceSettings
from sim.chestboard import FakeChestBoard
from sim.touch.stream import Sample, endless_session

log = logging.getLogger("huggiebot.sim")

# What the robot is made of, and what of it exists yet (the rest is said, not hidden).
NOT_YET_BUILT = ("perception", "vision", "arms")


def configure(parser: argparse.ArgumentParser) -> None:
    parser.description = __doc__.split("\n\n")[1] if __doc__ else ""
    parser.add_argument(
        "--duration", type=float, default=0.0, help="stop after S seconds (0: run until Ctrl-C)"
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of the simulated people")
    parser.add_argument(
        "--summary-every", type=float, default=2.0, help="seconds between summary lines"
    )
    parser.add_argument(
        "--no-behavior", action="store_true", help="do not start the behavior service"
    )


@dataclass
class Child:
    name: str
    args: list[str]
    env: dict[str, str]
    log_path: Path
    popen: subprocess.Popen[bytes] | None = None
    restarts: int = 0
    next_start: float = 0.0

    def start(self) -> None:
        with open(self.log_path, "ab") as out:
            self.popen = subprocess.Popen(
                self.args, env=self.env, stdout=out, stderr=out, stdin=subprocess.DEVNULL
            )

    def stop(self) -> None:
        if self.popen is not None and self.popen.poll() is None:
            self.popen.send_signal(signal.SIGTERM)
            try:
                self.popen.wait(timeout=3)
            except subprocess.TimeoutExpired:
                self.popen.kill()
                self.popen.wait(timeout=3)


@dataclass
class Dashboard:
    sensor: SensorStatus | None = None
    behavior: BehaviorState | None = None
    truth: str = "-"
    services: dict[str, ServiceStatus] = field(default_factory=dict)

    def line(self, elapsed: float) -> str:
        parts = [f"{elapsed:6.0f} s"]
        if self.sensor is not None:
            faults = sum(v for v in self.sensor.parse_errors.values() if isinstance(v, int))
            low = " LOW" if self.sensor.rate_low else ""
            parts.append(f"chest {self.sensor.rate_hz:4.1f} Hz{low}, {faults} bad lines")
        else:
            parts.append("chest: no status yet")
        parts.append(f"touch truth: {self.truth}")
        if self.behavior is not None:
            parts.append(f"behavior: {self.behavior.state} ({self.behavior.reason})")
        alive = sorted(name for name, st in self.services.items() if st.state == "running")
        parts.append(f"running: {', '.join(alive) or '-'}")
        return " | ".join(parts)


def touch_source(rng: np.random.Generator, truth: list[Sample]) -> Iterator[tuple[float, int]]:
    """The touch model's endless session, noting each sample for the truth publisher."""
    for sample in endless_session(rng):
        truth[:] = [sample]
        yield sample.pressure_pa, sample.mic


def run(args: argparse.Namespace, source: Source) -> int:
    settings = ServiceSettings.load(source)
    logs.setup("sim", settings.log)
    workdir = Path(tempfile.mkdtemp(prefix="huggiebot-sim-"))
    world = Service("sim", settings)
    keys = world.keys
    latest: list[Sample] = []
    board = FakeChestBoard(
        touch_source(np.random.default_rng(args.seed), latest), workdir / "huggiechest"
    )
    truth_pub = world.publisher(keys.sim_truth, SimTruth)
    dash = Dashboard()
    world.subscribe(keys.chest_status, SensorStatus, lambda m, _k: setattr(dash, "sensor", m))
    world.subscribe(keys.behavior_state, BehaviorState, lambda m, _k: setattr(dash, "behavior", m))
    world.subscribe(
        keys.status("*"), ServiceStatus, lambda m, _k: dash.services.__setitem__(m.service, m)
    )

    env = {**os.environ, **_bus_env(settings)}
    cli = [sys.executable, "-m", "common.cli"]
    children = [
        Child("sensor", [*cli, "sensor", "--port", str(board.link)], env, workdir / "sensor.log")
    ]
    if not args.no_behavior and "behavior" in COMMANDS:
        children.append(Child("behavior", [*cli, "behavior"], env, workdir / "behavior.log"))

    def publish_truth() -> None:
        if latest:
            s = latest[0]
            dash.truth = f"{s.label.name.lower()}{' (contact)' if s.contact else ''}"
            truth_pub.put(
                SimTruth(
                    seq=truth_pub.next_seq(),
                    t=time.time(),
                    label=s.label.name.lower(),
                    fields={"contact": s.contact, "pressure_pa": s.pressure_pa, "mic": s.mic},
                )
            )

    started = time.monotonic()

    def supervise() -> None:
        now = time.monotonic()
        for child in children:
            code = child.popen.poll() if child.popen else None
            if code is not None and child.next_start == 0.0:
                child.restarts += 1
                child.next_start = now + min(5.0, 0.5 * 2**child.restarts)
                log.warning(
                    "%s exited with code %s; restarting (see %s)", child.name, code, child.log_path
                )
            if child.next_start and now >= child.next_start:
                child.next_start = 0.0
                child.start()
        if args.duration and now - started >= args.duration:
            world.stop()

    def start_world() -> None:
        board.start()
        for child in children:
            child.start()
        log.info(
            "simulation up: fake chest board on %s; services: %s; logs in %s",
            board.link,
            ", ".join(c.name for c in children),
            workdir,
        )
        log.info("not built yet, so not running: %s", ", ".join(NOT_YET_BUILT))

    world.on_start(start_world)
    world.every(1.0 / 45.0, publish_truth)
    world.every(0.2, supervise)
    world.every(
        args.summary_every, lambda: print(dash.line(time.monotonic() - started), flush=True)
    )
    try:
        return world.run()
    finally:
        for child in reversed(children):
            child.stop()
        board.stop()
        log.info("simulation stopped; logs kept in %s", workdir)


def _bus_env(settings: ServiceSettings) -> dict[str, str]:
    """The children meet the launcher on the same bus, whatever layer configured it."""
    bus = settings.bus
    env = {
        "HUGGIEBOT_ROBOT": bus.robot,
        "HUGGIEBOT_MODE": bus.mode,
        "HUGGIEBOT_PORT": str(bus.port),
    }
    if bus.connect is not None:
        env["HUGGIEBOT_CONNECT"] = ",".join(bus.connect)
    return env
