"""Fake chest board on a real pty → a real `huggiebot sensor` process → the bus."""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from common.keys import Keys
from common.messages import ChestSample, SensorStatus, ServiceStatus
from sim.chestboard import FakeChestBoard, Sent
from tests.helpers.bus_probe import Probe
from tests.helpers.procs import Procs, wait_until

pytestmark = pytest.mark.service
KEYS = Keys("huggie")
SETTLE = 20
"""Lines after the sensor connects before its board clock has settled on the lines' delay."""


def ramp_source() -> Iterator[tuple[float, int]]:
    """Distinct, known values: every sample can be found again in what was sent."""
    i = 0
    while True:
        i += 1
        yield 100_000.0 + (i % 5000) * 0.37, i % 1024


def match_sent(got: list[ChestSample], sent: list[Sent]) -> None:
    """Each received sample is one the board sent, in the order it was sent."""
    index = {(s.pressure_pa, s.mic): i for i, s in enumerate(sent)}
    positions = [index.get((round(m.pressure_pa, 2), m.mic)) for m in got]
    assert None not in positions, "a sample arrived that the board never sent"
    assert positions == sorted(positions)


@pytest.fixture
def board(tmp_path: Path) -> Iterator[FakeChestBoard]:
    with FakeChestBoard(ramp_source(), tmp_path / "huggiechest") as b:
        yield b


def start_sensor(procs: Procs, board: FakeChestBoard, *extra: str) -> None:
    sensor = procs.huggiebot("sensor", "--port", str(board.link), *extra, name="sensor")
    sensor.wait_for_output("chest board connected", timeout=15)


def test_samples_arrive_at_the_board_rate_with_the_values_sent(
    procs: Procs, board: FakeChestBoard, bus_port: int
) -> None:
    """Every line the board sends arrives, in order and stamped on the board's clock (how fast
    that is on this machine: benchmarks/sensor_bench.py)."""
    with Probe(bus_port, KEYS.chest_sample, ChestSample) as probe:
        start_sensor(procs, board)
        wait_until(lambda: len(probe.snapshot()) >= SETTLE + 2 * 45, timeout=10)
        got = probe.snapshot()
        assert abs(got[-1].t - time.time()) < 0.5
    seqs = [m.seq for m in got]
    assert seqs == list(range(seqs[0], seqs[0] + len(got)))  # numbered without a gap
    match_sent(got, board.sent)
    index = {(s.pressure_pa, s.mic): s for s in board.sent}
    lines = [index[(round(m.pressure_pa, 2), m.mic)] for m in got]
    first = board.sent.index(lines[0])
    assert board.sent[first : first + len(got)] == lines  # none of the board's lines lost
    times = np.array([m.t for m in got])
    assert np.all(np.diff(times) > 0)
    board_ms = np.array([line.ms for line in lines[SETTLE:]])
    since = times[SETTLE:] - times[SETTLE]
    assert np.abs(since - (board_ms - board_ms[0]) / 1000).max() < 0.05
    assert probe.invalid == 0


def test_faults_are_counted_never_published_and_replug_resumes(
    procs: Procs, board: FakeChestBoard, bus_port: int
) -> None:
    with (
        Probe(bus_port, KEYS.chest_sample, ChestSample) as samples,
        Probe(bus_port, KEYS.chest_status, SensorStatus) as status,
    ):
        start_sensor(procs, board)
        wait_until(lambda: len(samples.snapshot()) >= 10, timeout=10)
        sensor = procs.started[0]
        board.inject(garbage_lines=5, bad_checksum_lines=4, truncated_lines=3, out_of_range_lines=2)
        for kind in ("garbage", "bad_checksum", "truncated", "out_of_range"):
            sensor.wait_for_output(rf"bad line from the chest board \({kind}, 1 so far\)", 5)
        board.reset()
        wait_until(lambda: any(s.parse_errors["board_resets"] for s in status.snapshot()), 5)
        board.unplug()
        sensor.wait_for_output("chest board not available", timeout=5)  # and retrying
        before_replug = len(samples.snapshot())
        board.replug()
        replugged = time.monotonic()
        wait_until(lambda: len(samples.snapshot()) > before_replug + 5, timeout=5)
        first_after = samples.snapshot()[before_replug]
        assert first_after.t - time.time() < 1.0
        assert time.monotonic() - replugged < 2.0 + 0.5

        def counted() -> SensorStatus | None:
            last = status.snapshot()[-1:] or [None]
            s = last[0]
            ok = (
                s is not None
                and s.connected
                and s.parse_errors["garbage"] >= 5
                and s.parse_errors["bad_checksum"] >= 4
                and s.parse_errors["truncated"] >= 3
                and s.parse_errors["out_of_range"] >= 2
                and s.parse_errors["board_resets"] >= 1
            )
            return s if ok else None

        wait_until(counted, timeout=5)
        got = samples.snapshot()
        match_sent(got, board.sent)
        seqs = [m.seq for m in got]
        assert seqs == sorted(set(seqs))
        assert samples.invalid == 0
        assert sensor.popen.poll() is None
        err = sensor.stderr()
        assert "chest board disconnected" in err and "Traceback" not in err


def test_a_low_rate_is_flagged_within_three_seconds(
    procs: Procs, board: FakeChestBoard, bus_port: int
) -> None:
    with Probe(bus_port, KEYS.chest_status, SensorStatus) as status:
        start_sensor(procs, board)
        wait_until(lambda: any(not s.rate_low and s.rate_hz > 40 for s in status.snapshot()), 10)
        board.set_rate(22.0)
        slowed = time.monotonic()
        wait_until(lambda: status.snapshot()[-1].rate_low, timeout=3.5)
        assert time.monotonic() - slowed <= 3.5
        low = status.snapshot()[-1]
        assert 15 < low.rate_hz < 40
        procs.started[0].wait_for_output("below 40.0 Hz", timeout=2)


def test_a_high_rate_is_flagged_in_the_status_detail(
    procs: Procs, board: FakeChestBoard, bus_port: int
) -> None:
    """SensorStatus has no high-rate flag: the band is in the service status's detail."""
    with (
        Probe(bus_port, KEYS.chest_status, SensorStatus) as chest,
        Probe(bus_port, KEYS.status("sensor"), ServiceStatus) as status,
    ):
        start_sensor(procs, board)
        wait_until(lambda: any(s.detail.get("rate_band") == "ok" for s in status.snapshot()), 10)
        board.set_rate(90.0)
        wait_until(lambda: status.snapshot()[-1].detail.get("rate_band") == "high", timeout=4.5)
        procs.started[0].wait_for_output("above 50.0 Hz", timeout=2)
        last = chest.snapshot()[-1]
        assert last.rate_hz > 50 and not last.rate_low


def test_an_absent_port_is_retried_and_reported(
    procs: Procs, tmp_path: Path, bus_port: int
) -> None:
    link = tmp_path / "later"
    with Probe(bus_port, KEYS.chest_status, SensorStatus) as status:
        sensor = procs.huggiebot("sensor", "--port", str(link), name="sensor")
        sensor.wait_for_output("chest board not available", timeout=15)
        wait_until(lambda: status.snapshot() and not status.snapshot()[-1].connected, timeout=5)
        with (
            Probe(bus_port, KEYS.chest_sample, ChestSample) as samples,
            FakeChestBoard(ramp_source(), link),
        ):
            wait_until(lambda: len(samples.snapshot()) > 5, timeout=5)
        assert sensor.popen.poll() is None
