"""Board time, rate and the core, fed with timestamps: no serial port, no bus."""

from __future__ import annotations

import itertools

from services.sensor.core import Sample, SensorCore
from services.sensor.protocol import Fault, format_line, header_line
from services.sensor.timing import WRAP_MS, BoardClock, RateMeter


def test_board_time_follows_the_host_without_its_jitter() -> None:
    clock = BoardClock()
    host0 = 1000.0
    ts = []
    for k in range(200):
        jitter = 0.004 if k % 7 else 0.0  # most lines are a little late, some are on time
        ts.append(clock.to_host(k * 22, host0 + k * 0.022 + jitter))
    steps = [b - a for a, b in itertools.pairwise(ts)]
    assert all(abs(s - 0.022) < 1e-6 for s in steps[10:])
    assert abs(ts[-1] - (host0 + 199 * 0.022)) < 1e-3


def test_millis_wrap_is_not_a_reset() -> None:
    clock = BoardClock()
    a = clock.to_host(WRAP_MS - 11, 500.0)
    b = clock.to_host(11, 500.022)
    assert abs((b - a) - 0.022) < 1e-6
    assert clock.resets == 0


def test_a_board_reset_reanchors() -> None:
    clock = BoardClock()
    clock.to_host(600_000, 100.0)
    t = clock.to_host(5, 100.5)  # millis back to ~0 without a header
    assert clock.resets == 1
    assert abs(t - 100.5) < 1e-6


def test_rate_meter() -> None:
    meter = RateMeter(window_s=2.0)
    for k in range(100):
        meter.add(k / 45)
    assert abs(meter.rate(99 / 45) - 45) < 0.5
    assert meter.rate(99 / 45 + 5) == 0.0


def test_core_sequences_and_counts() -> None:
    core = SensorCore()
    out = [core.feed(header_line(), 0.0)]
    for k in range(90):
        out.append(core.feed(format_line(k * 22, 101_000 + k, k), 10 + k / 45))
    out.append(core.feed(b"garbage\xff", 12.0))
    out.append(core.feed(format_line(1, 101_000, 2)[:-6], 12.0))
    samples = [o for o in out if isinstance(o, Sample)]
    faults = [o for o in out if isinstance(o, Fault)]
    assert [s.seq for s in samples] == list(range(1, 91))
    assert [f.kind for f in faults] == ["garbage", "truncated"]
    status = core.status(now=10 + 89 / 45, connected=True)
    assert status.samples == 90 and not status.rate_low
    assert status.faults["garbage"] == 1 and status.faults["truncated"] == 1
    assert status.headers == 1


def test_low_rate_is_flagged_only_while_connected() -> None:
    core = SensorCore(min_rate_hz=40)
    for k in range(60):
        core.feed(format_line(k * 45, 101_000, 3), k / 22)
    assert core.status(59 / 22, connected=True).rate_low
    assert not core.status(59 / 22, connected=False).rate_low


def test_a_slow_board_clock_is_followed() -> None:
    clock = BoardClock()
    for k in range(1000):  # the board's crystal runs 0.5 % slow: 22 ms of board time per 22.11
        t = clock.to_host(k * 22, 50.0 + k * 0.02211)
    assert abs(t - (50.0 + 999 * 0.02211)) < 0.015
