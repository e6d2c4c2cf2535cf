"""Runtime faults on real processes over a real bus on 127.0.0.1: what a service survives,
what it counts, and what makes it do its safe action and exit with EXIT_FAILED (70)."""

from __future__ import annotations

import signal
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import msgpack
import pytest
import zenoh

from common.bus import open_session
from common.config import BusSettings, RuntimeSettings
from common.keys import Keys
from common.messages import ArmCommand, ArmEvent, ChestSample, ServiceStatus
from common.runtime import EXIT_FAILED, Service, ServiceSettings
from tests.helpers.bus_probe import Probe
from tests.helpers.fault_service import BAD_MIC, BOOM, NAME
from tests.helpers.procs import Proc, Procs, wait_until

pytestmark = pytest.mark.service

KEYS = Keys("huggie")
FAULTY = [sys.executable, "-m", "tests.helpers.fault_service"]
INJECT = {"HUGGIEBOT_FAULT_INJECTION": "1"}
NOW = time.time()
MALFORMED = [
    ["joint_feedback", 1, 1, NOW, "left", ["x"] * 6, [0.0] * 6, [0.0] * 6],
    ["depth_frame", 1, 1, NOW, [[-1] * 4] * 3, 600.0, 600.0, 2.0, 1.5],
]


class Raw:
    """The test's end of the bus: raw payloads or messages on any key."""

    def __init__(self, port: int) -> None:
        self.session = open_session(BusSettings(port=port))
        self.pubs: dict[str, zenoh.Publisher] = {}
        self.seq = 0

    def put(self, key: str, payload: bytes) -> None:
        if key not in self.pubs:
            self.pubs[key] = self.session.declare_publisher(key)
        self.pubs[key].put(payload)

    def sample(self, mic: int = 3, t: float | None = None) -> None:
        self.seq += 1
        msg = ChestSample(seq=self.seq, t=time.time() if t is None else t, pressure_pa=1e5, mic=mic)
        self.put(KEYS.chest_sample, msg.encode())

    def command(self, cmd_id: str) -> None:
        self.seq += 1
        msg = ArmCommand(
            seq=self.seq, t=time.time(), sender="behavior", id=cmd_id, kind="rest", params={}
        )
        self.put(KEYS.arms_command, msg.encode())

    def close(self) -> None:
        for pub in self.pubs.values():
            pub.undeclare()
        self.session.close()


@pytest.fixture
def raw(bus_port: int) -> Iterator[Raw]:
    tx = Raw(bus_port)
    yield tx
    tx.close()


@pytest.fixture
def status(bus_port: int) -> Iterator[Probe[ServiceStatus]]:
    with Probe(bus_port, KEYS.status(NAME), ServiceStatus) as probe:
        yield probe


@pytest.fixture
def events(bus_port: int) -> Iterator[Probe[ArmEvent]]:
    with Probe(bus_port, KEYS.arms_event, ArmEvent) as probe:
        yield probe


def last(status: Probe[ServiceStatus]) -> ServiceStatus | None:
    got = status.snapshot()
    return got[-1] if got else None


def handled(status: Probe[ServiceStatus]) -> int:
    s = last(status)
    value = s.detail.get("handled", 0) if s else 0
    return value if isinstance(value, int) else 0


def mics(status: Probe[ServiceStatus]) -> set[object]:
    """The ``mic`` of the last sample handled, as every status so far gave it."""
    return {s.detail.get("last_mic") for s in status.snapshot()}


def serving(procs: Procs, raw: Raw, status: Probe[ServiceStatus], env: dict[str, str]) -> Proc:
    """Start the fault service and send samples until one was handled (the bus is wired)."""
    proc = procs.start(FAULTY, name="faulty", env=env)

    def one_handled() -> bool:
        assert proc.popen.poll() is None, proc.stderr()
        raw.sample()
        return handled(status) >= 1

    wait_until(one_handled, timeout=20, poll=0.2)
    return proc


def acknowledged(raw: Raw, events: Probe[ArmEvent], cmd_id: str) -> None:
    """Send a command until the service acknowledges it (its critical path is wired)."""

    def seen() -> bool:
        raw.command(cmd_id)
        return any(e.command_id == cmd_id and e.kind == "accepted" for e in events.snapshot())

    wait_until(seen, timeout=10, poll=0.2)


def test_malformed_messages_do_not_kill_a_service(
    procs: Procs, raw: Raw, status: Probe[ServiceStatus]
) -> None:
    proc = serving(procs, raw, status, env={})
    for wire in MALFORMED:
        raw.put(KEYS.chest_sample, msgpack.packb(wire))
    raw.put(KEYS.chest_sample, b"garbage")
    raw.sample(mic=5)
    wait_until(lambda: 5 in mics(status), timeout=10)
    wait_until(lambda: (s := last(status)) and s.dropped_invalid == 3, timeout=10)
    assert proc.popen.poll() is None
    assert "dropped invalid message on huggiebot/huggie/chest/sample" in proc.stderr()
    proc.signal(signal.SIGTERM)
    assert proc.wait(timeout=5) == 0


def test_a_failing_handler_is_counted_and_the_service_goes_on(
    procs: Procs, raw: Raw, status: Probe[ServiceStatus]
) -> None:
    proc = serving(procs, raw, status, env={})
    raw.sample(mic=BAD_MIC)
    wait_until(lambda: (s := last(status)) and s.handler_errors == 1, timeout=10)
    raw.sample(mic=5)
    wait_until(lambda: 5 in mics(status), timeout=10)
    assert "is the bad one" in proc.stderr() and "Traceback" in proc.stderr()
    proc.signal(signal.SIGTERM)
    assert proc.wait(timeout=5) == 0  # handler errors alone do not fail the service


def test_a_failing_critical_handler_runs_the_safe_action_and_exits_70(
    procs: Procs, raw: Raw, status: Probe[ServiceStatus], events: Probe[ArmEvent]
) -> None:
    proc = serving(procs, raw, status, env={})
    acknowledged(raw, events, "c1")
    raw.command(BOOM)
    assert proc.wait(timeout=10) == EXIT_FAILED
    assert "SAFE ACTION: critical handler" in proc.stdout()
    assert "RuntimeError: command handler bug" in proc.stdout()
    wait_until(lambda: any(e.kind == "fault" for e in events.snapshot()), timeout=5)
    wait_until(lambda: (s := last(status)) and s.state == "failed", timeout=5)
    final = last(status)
    assert final is not None and final.handler_errors == 1


def test_a_hardware_thread_that_raises_ends_the_process_with_70(
    procs: Procs, raw: Raw, status: Probe[ServiceStatus], events: Probe[ArmEvent]
) -> None:
    proc = serving(procs, raw, status, env=INJECT)
    assert "fault injection enabled" in proc.stderr()
    proc.signal(signal.SIGUSR2)
    assert proc.wait(timeout=10) == EXIT_FAILED
    assert (
        "SAFE ACTION: thread hardware failed: RuntimeError: injected fault at hardware loop"
        in proc.stdout()
    )
    wait_until(lambda: any(e.kind == "fault" for e in events.snapshot()), timeout=5)


def test_sigusr1_makes_the_critical_handler_fail_and_the_process_exit_70(
    procs: Procs, raw: Raw, status: Probe[ServiceStatus], events: Probe[ArmEvent]
) -> None:
    proc = serving(procs, raw, status, env=INJECT)
    acknowledged(raw, events, "c1")
    proc.signal(signal.SIGUSR1)
    proc.wait_for_output("fault injection: SIGUSR1", timeout=5)
    raw.command("c2")
    assert proc.wait(timeout=10) == EXIT_FAILED
    assert "RuntimeError: injected fault" in proc.stdout()
    assert not any(e.command_id == "c2" for e in events.snapshot())


def test_a_message_far_from_the_clock_is_refused_and_later_ones_handled(
    procs: Procs, raw: Raw, status: Probe[ServiceStatus]
) -> None:
    proc = serving(procs, raw, status, env={})
    raw.sample(mic=5, t=1e10)
    wait_until(lambda: (s := last(status)) and s.dropped_invalid == 1, timeout=10)
    proc.wait_for_output(r"t=10000000000\.000 is \+\d+\.\d s from this host's clock", 5)
    raw.sample(mic=6)
    wait_until(lambda: 6 in mics(status), timeout=10)
    assert 5 not in mics(status)
    assert proc.popen.poll() is None


# A service built the way every service is (ServiceSpec, an option onto its section) whose
# hardware thread dies of a real exception, not an injected one, once the test says so.
DYING = """
import argparse, os, sys
from dataclasses import dataclass
from common.config import Source, setting
from common.runtime import Option, ServiceSpec

@dataclass(frozen=True)
class DyingSettings:
    trigger: str = setting("", "the thread dies once this file exists")

SPEC = ServiceSpec("dying", DyingSettings, (Option("--trigger", "trigger", "file"),))
parser = argparse.ArgumentParser()
SPEC.add_options(parser)
service, settings = SPEC.start(parser.parse_args(), Source())

def hardware(stop):
    while not os.path.exists(settings.trigger):
        if stop.wait(0.01):
            return
    raise OSError("the serial port went away")

service.thread(hardware, name="hardware")
service.on_failure(lambda reason: print("SAFE ACTION:", reason, flush=True))
sys.exit(service.run())
"""


def test_a_thread_that_dies_for_real_ends_the_process_with_70(
    procs: Procs, bus_port: int, tmp_path: Path
) -> None:
    trigger = tmp_path / "die"
    with Probe(bus_port, KEYS.status("dying"), ServiceStatus) as status:
        proc = procs.start([sys.executable, "-c", DYING, "--trigger", str(trigger)], name="dying")
        wait_until(lambda: (s := last(status)) and s.state == "running", timeout=20)
        assert proc.popen.poll() is None
        trigger.touch()
        assert proc.wait(timeout=10) == EXIT_FAILED
        assert "SAFE ACTION: thread hardware failed: OSError: the serial port went away" in (
            proc.stdout()
        )
        assert "Traceback" in proc.stderr()
        wait_until(lambda: (s := last(status)) and s.state == "failed", timeout=5)


def test_bus_echo_survives_malformed_messages_and_marks_skewed_ones(procs: Procs, raw: Raw) -> None:
    echo = procs.huggiebot("bus", "echo", "**", "--timeout", "60", name="echo")
    echo.wait_for_output("bus open", timeout=10)

    def echoed(mic: int) -> bool:
        return any(f"mic={mic}" in line for line in echo.lines())

    def warm() -> bool:
        raw.sample(mic=1)
        return echoed(1)

    wait_until(warm, timeout=15, poll=0.2)
    raw.put(KEYS.driver_feedback("left"), msgpack.packb(MALFORMED[0]))
    raw.put(KEYS.camera_depth, msgpack.packb(MALFORMED[1]))
    raw.sample(mic=2, t=1e10)
    raw.sample(mic=777)
    wait_until(lambda: echoed(777), timeout=10)
    assert echo.popen.poll() is None
    skewed = next(line for line in echo.lines() if "mic=2" in line)
    assert "from this host's clock]" in skewed
    echo.signal(signal.SIGTERM)
    assert echo.wait(timeout=5) == 0
    assert "2 invalid message(s) dropped" in echo.stderr()


def test_a_critical_publisher_sends_with_command_qos(bus_port: int) -> None:
    """In this process, on the real bus: the samples carry the declared priority and
    congestion control."""
    settings = ServiceSettings(bus=BusSettings(port=bus_port), runtime=RuntimeSettings())
    service = Service("qos", settings, announce=False)
    critical = service.publisher(KEYS.arms_command, ArmCommand, critical=True)
    normal = service.publisher(KEYS.chest_sample, ChestSample)
    seen: dict[str, tuple[zenoh.Priority, zenoh.CongestionControl, bool]] = {}
    lock = threading.Lock()

    def on_sample(sample: zenoh.Sample) -> None:
        with lock:
            seen[str(sample.key_expr)] = (
                sample.priority,
                sample.congestion_control,
                sample.express,
            )

    session = open_session(BusSettings(port=bus_port))
    sub = session.declare_subscriber(KEYS.all, on_sample)
    runner = threading.Thread(target=service.run, kwargs={"install_signals": False})
    runner.start()
    try:
        wait_until(lambda: service.state == "running", timeout=10)

        def both_seen() -> bool:
            critical.put(
                ArmCommand(seq=1, t=time.time(), sender="behavior", id="c", kind="rest", params={})
            )
            normal.put(ChestSample(seq=1, t=time.time(), pressure_pa=1e5, mic=1))
            with lock:
                return len(seen) == 2

        wait_until(both_seen, timeout=10, poll=0.2)
    finally:
        service.stop()
        runner.join(timeout=5)
        sub.undeclare()
        session.close()
    assert seen[KEYS.arms_command] == (
        zenoh.Priority.INTERACTIVE_HIGH,
        zenoh.CongestionControl.BLOCK,
        True,
    )
    assert seen[KEYS.chest_sample] == (zenoh.Priority.DATA, zenoh.CongestionControl.DROP, False)
