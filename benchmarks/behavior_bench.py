"""Behavior figures: event in → command out, inside the service, and the core's step alone.

    uv run python -m benchmarks.behavior_bench [--events N] [--rate HZ]

A real behavior shell runs on a real Zenoh session in this process (its worker on a thread). A
driver process (this script with ``--drive``) stands in for vision, perception and the arms
with the integration tests' stand-in (``tests.helpers.behavior_world.Neighbours``, streams off,
message times of its own): it walks the shell into a hug, then publishes GestureEstimates
("rub"), each stamped 3 s of message time after the last, so every one is past the 2.5 s ignore
window and gets a fresh Eq. 3 draw. In this process, timed with perf_counter: from the shell's
GestureEstimate handler being entered (after the runtime decoded the message) to
``Publisher.put`` of the ArmCommand returning (handed to Zenoh): the message → event mapping,
``core.step`` (which here also closes the previous ignore window) and building the command. The
shell publishes arm commands before the records (decision, state changes) and their log lines.
Draws of "hold" publish no command and are not counted. Measured with the service's INFO log
lines formatted (into /dev/null) and with logging off. The driver times the round trip: gesture
put → its ArmCommand received. Also ``core.step`` alone.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import statistics
import subprocess
import sys
import threading
import time
from importlib.metadata import version
from typing import Any

import zenoh

from benchmarks._common import machine, pct
from common.config import BusSettings, RuntimeSettings
from common.keys import Keys
from common.logs import ConsoleFormatter
from common.messages import ArmCommand, BehaviorState, GestureEstimate
from common.runtime import Service, ServiceSettings
from services.behavior import core, eq3
from services.behavior.settings import BehaviorSettings, prepare
from services.behavior.shell import BehaviorShell
from tests.helpers.behavior_world import Neighbours, User
from tests.helpers.procs import free_port, wait_until

KEYS = Keys("bench")
GAP_S = 3.0  # message time between gestures: longer than the 2.5 s ignore window


class TimedShell(BehaviorShell):
    """The real shell, with perf_counter taken at the handler and after the command's put."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.entered: float | None = None
        self.samples: list[float] = []

    def on_gesture(self, m: GestureEstimate, key: str) -> None:
        self.entered = time.perf_counter()
        super().on_gesture(m, key)
        self.entered = None

    def send_arm(self, c: core.MoveArms) -> None:
        super().send_arm(c)
        if self.entered is not None:
            self.samples.append(time.perf_counter() - self.entered)


# ------------------------------------------------------------------------- the driver process


class Driver:
    """Vision, perception and the arms (the tests' stand-in, on message time of its own):
    publishes their messages, hears the arm commands."""

    def __init__(self, port: int) -> None:
        self.world = Neighbours(port, robot="bench", alive=(), stream=False)
        self.phase = ""
        self.sent: dict[float, float] = {}  # gesture message t → perf_counter at put
        self.heard: list[tuple[float, bytes]] = []  # decoded afterwards: keep the GIL free
        session = self.world.session
        self.subs = [
            session.declare_subscriber(KEYS.arms_command, self._on_command),
            session.declare_subscriber(KEYS.behavior_state, self._on_state),
        ]

    def user(self, t: float, approaching: bool, present: bool = True) -> None:
        self.world.user = User(present, approaching, 1.0 if approaching else 2.5)
        self.world.see(t)

    def gesture(self, t: float) -> None:
        self.sent[t] = time.perf_counter()
        self.world.send_gesture("rub", t)

    def into_a_hug(self, t0: float) -> None:
        deadline = time.monotonic() + 10
        while self.phase != "inviting":  # until the two processes have met
            if time.monotonic() > deadline:
                raise RuntimeError("the behavior shell never invited")
            self.user(t0, False, present=False)  # it invites once it has seen its space empty
            self.user(t0, False)
            time.sleep(0.05)
        self.user(t0 + 0.1, False)
        self.user(t0 + 0.2, True)
        wait_until(lambda: self.phase == "closing", 5)
        self.world.send_arm_event("closed", t0 + 0.3)
        self.world.send_contact(True, t0 + 0.4)
        wait_until(lambda: self.phase == "hugging", 5)

    def wire(self) -> list[float]:
        """Gesture put → its ArmCommand received (the command carries the gesture's t)."""
        out = []
        for arrived, payload in self.heard:
            m = ArmCommand.decode(payload)
            start = self.sent.get(m.t)
            if m.kind == "gesture" and start is not None:
                out.append(arrived - start)
        return out

    def _on_command(self, sample: zenoh.Sample) -> None:
        self.heard.append((time.perf_counter(), sample.payload.to_bytes()))

    def _on_state(self, sample: zenoh.Sample) -> None:
        self.phase = BehaviorState.decode(sample.payload.to_bytes()).state

    def close(self) -> None:
        for sub in self.subs:
            sub.undeclare()
        self.world.close()


def drive(port: int, events: int, rate: float) -> None:
    """The child process: a hug, then ``events`` gestures at ``rate``; prints the round trips."""
    driver = Driver(port)
    try:
        t0 = time.time()
        driver.into_a_hug(t0)
        start = time.perf_counter()
        for i in range(events):
            delay = start + i / rate - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
            driver.gesture(t0 + 1.0 + GAP_S * i)
        time.sleep(0.5)
        print(json.dumps(driver.wire()))
    finally:
        driver.close()


# ------------------------------------------------------------------------ the service process


def start_service(port: int) -> tuple[Service, TimedShell, threading.Thread]:
    # The gestures' message times run far ahead of this host's clock (3 s each, 250 a second).
    settings = ServiceSettings(
        bus=BusSettings(robot="bench", port=port), runtime=RuntimeSettings(max_skew_s=0.0)
    )
    service = Service("behavior", settings)
    prepared = prepare(BehaviorSettings(seed=1, needed=()))
    shell = TimedShell(service, prepared)
    worker = threading.Thread(target=service.run, kwargs={"install_signals": False}, daemon=True)
    worker.start()
    wait_until(lambda: service.state == "running", 10)
    return service, shell, worker


def service_figures(events: int, rate: float, log_lines: bool) -> dict[str, list[float]]:
    root = logging.getLogger()
    sink = open(os.devnull, "w")  # noqa: SIM115 (closed below)
    handler = logging.StreamHandler(sink)
    handler.setFormatter(ConsoleFormatter("behavior"))
    root.addHandler(handler)
    root.setLevel(logging.INFO if log_lines else logging.CRITICAL)
    port = free_port()
    service, shell, worker = start_service(port)
    args = ["--drive", "--port", str(port), "--events", str(events), "--rate", str(rate)]
    try:
        child = subprocess.run(
            [sys.executable, "-m", "benchmarks.behavior_bench", *args],
            capture_output=True,
            text=True,
            timeout=60 + events / rate,
            check=True,
        )
    finally:
        service.stop()
        worker.join(5)
        root.removeHandler(handler)
        sink.close()
    return {"handler": shell.samples, "wire": json.loads(child.stdout.splitlines()[-1])}


def core_figures(events: int) -> list[float]:
    """``step`` on the service's path: a rub every 3 s of message time, each answered afresh."""
    b = core.Behavior(eq3.load_model(), core.HugRules(), seed=1)
    for setup in (
        core.ServicesReady(0.0),
        core.UserGone(0.5),
        core.UserSeen(1.0, True, 1.0, 1.7, False, True),
        core.UserSeen(1.1, True, 1.0, 1.7, False, True),
        core.UserSeen(1.2, True, 1.0, 1.7, True, True),
        core.ArmsReport(2.0, "closed"),
        core.ContactOn(3.0, has_baseline=True),
    ):
        b.handle(setup)
    state, out = b.state, []
    for i in range(events):
        event = core.GestureDetected(4.0 + GAP_S * i, "rub")
        began = time.perf_counter()
        state, _ = core.step(state, event)
        out.append(time.perf_counter() - began)
    return out


def line(name: str, values: list[float]) -> str:
    us = [v * 1e6 for v in values]
    return (
        f"{name:<48} n={len(us):>5}  median {statistics.median(us):7.1f} µs  "
        f"p99 {pct(us, 99):7.1f} µs  max {max(us):8.1f} µs"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--events", type=int, default=3000, help="gestures per service run")
    parser.add_argument("--rate", type=float, default=250.0, help="gestures per second")
    parser.add_argument("--drive", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--port", type=int, default=0, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.drive:
        drive(args.port, args.events, args.rate)
        return
    print(f"machine: {machine()}")
    print(f"eclipse-zenoh {version('eclipse-zenoh')}, peer mode, 127.0.0.1, two processes")
    print(line("core.step alone, same path", core_figures(20_000)))
    for log_lines in (True, False):
        got = service_figures(args.events, args.rate, log_lines)
        label = "INFO log lines" if log_lines else "logging off"
        print(line(f"handler → ArmCommand put, {label}", got["handler"]))
        print(line(f"gesture → ArmCommand round trip, {label}", got["wire"]))


if __name__ == "__main__":
    main()
