"""Board time, rate and the core, fed with timestamps: no serial port, no bus."""

from __future__ import annotations

import itertools

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from common.config import ConfigError, Source, load
from services.sensor.core import Sample, SensorCore
from services.sensor.protocol import Fault, format_line, header_line
from services.sensor.settings import SensorSettings
from services.sensor.timing import WRAP_MS, BoardClock, RateMeter

pytestmark = pytest.mark.unit


def host(clock: BoardClock, ms: int, arrival: float) -> float:
    """A line the clock must take (not an old one)."""
    t = clock.to_host(ms, arrival)
    assert t is not None
    return t


def test_board_time_follows_the_host_without_its_jitter() -> None:
    clock = BoardClock()
    host0 = 1000.0
    ts = []
    for k in range(200):
        jitter = 0.004 if k % 7 else 0.0  # most lines are a little late, some are on time
        ts.append(host(clock, k * 22, host0 + k * 0.022 + jitter))
    steps = [b - a for a, b in itertools.pairwise(ts)]
    assert all(abs(s - 0.022) < 1e-6 for s in steps[10:])
    assert abs(ts[-1] - (host0 + 199 * 0.022)) < 1e-3


def test_millis_wrap_is_not_a_reset() -> None:
    clock = BoardClock()
    a = host(clock, WRAP_MS - 11, 500.0)
    b = host(clock, 11, 500.022)
    assert abs((b - a) - 0.022) < 1e-6
    assert clock.resets == 0


def test_a_board_reset_reanchors() -> None:
    clock = BoardClock()
    host(clock, 600_000, 100.0)
    t = host(clock, 5, 100.5)  # millis back to ~0 without a header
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
        t = host(clock, k * 22, 50.0 + k * 0.02211)
    assert abs(t - (50.0 + 999 * 0.02211)) < 0.015


# ------------------------------------------------------------------ the time base never steps back


def feed_run(core: SensorCore, ms0: int, arrival0: float, n: int) -> list[Sample | Fault | None]:
    """``n`` lines 22 ms apart from board time ``ms0``, arriving 22 ms apart from ``arrival0``."""
    return [
        core.feed(format_line((ms0 + k * 22) % WRAP_MS, 101_000, 3), arrival0 + k * 0.022)
        for k in range(n)
    ]


def sample_times(out: list[Sample | Fault | None]) -> list[float]:
    return [o.t for o in out if isinstance(o, Sample)]


def test_a_reset_right_after_boot_never_steps_back() -> None:
    """The board resets 0.8 s after boot and its header is lost: millis() goes back by less
    than a reset's usual jump, which once pushed t back by up to 0.8 s."""
    core = SensorCore()
    out: list[Sample | Fault | None] = [core.feed(header_line(), 99.9)]
    out += feed_run(core, 100, 100.0, 32)  # ms 100 .. 782
    out += feed_run(core, 50, 100.0 + 32 * 0.022, 40)  # the reset: ms back to 50, no header
    times = sample_times(out)
    assert all(b > a for a, b in itertools.pairwise(times))
    assert core.clock.resets == 1
    assert core.faults["out_of_order"] <= 2  # the lines it took to see it was a reset
    assert abs(times[-1] - (100.0 + 71 * 0.022)) < 1e-3  # re-anchored on the host clock


def test_an_old_line_is_dropped_and_counted() -> None:
    core = SensorCore()
    out = feed_run(core, 10_000, 100.0, 20)
    old = core.feed(format_line(10_000 + 5 * 22, 101_000, 3), 100.0 + 20 * 0.022)
    assert isinstance(old, Fault) and old.kind == "out_of_order"
    out += feed_run(core, 10_000 + 21 * 22, 100.0 + 21 * 0.022, 20)
    times = sample_times(out)
    assert len(times) == 40 and all(b > a for a, b in itertools.pairwise(times))
    assert core.faults["out_of_order"] == 1 and core.clock.resets == 0
    assert core.status(100.0 + 41 * 0.022, connected=True).faults["out_of_order"] == 1


def test_an_old_line_from_before_a_wrap_is_dropped_not_a_second_wrap() -> None:
    core = SensorCore()
    out = feed_run(core, WRAP_MS - 5 * 22, 100.0, 10)  # wraps after the 5th line
    old = core.feed(format_line(WRAP_MS - 2 * 22, 101_000, 3), 100.0 + 10 * 0.022)
    assert isinstance(old, Fault) and old.kind == "out_of_order"
    out += feed_run(core, 11 * 22 - 5 * 22, 100.0 + 11 * 0.022, 10)
    times = sample_times(out)
    assert len(times) == 20 and all(0 < b - a < 0.05 for a, b in itertools.pairwise(times))
    assert core.clock.wraps == 1


def test_a_burst_of_lines_read_at_once_still_gets_increasing_times() -> None:
    """The second line of a chunk is less delayed than the first: its offset is lower by
    exactly the spacing, which once gave both lines the same t."""
    clock = BoardClock()
    a = host(clock, 0, 10.0)
    b = host(clock, 22, 10.0)
    assert b > a


@settings(max_examples=300, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.sampled_from(["line", "line", "line", "old", "reset", "header", "wrap", "burst"]),
            st.integers(0, 3000),
            st.floats(0.0, 0.2),
        ),
        min_size=1,
        max_size=120,
    )
)
def test_published_time_is_strictly_monotonic_whatever_the_board_does(
    ops: list[tuple[str, int, float]],
) -> None:
    """Resets (with or without a header, right after boot or not), wrap-arounds, old lines,
    lines read in one chunk and late lines: t never repeats and never goes back."""
    core = SensorCore()
    ms, host, arrival, last = 0, 1000.0, 1000.0, None
    for op, n, late in ops:
        if op == "header":
            core.feed(header_line(), arrival)
            ms = n % 900
            continue
        if op == "reset":
            ms = n % 900
        elif op == "wrap":
            ms = WRAP_MS - 1 - n % 100
        elif op in ("line", "burst"):
            ms = (ms + 22) % WRAP_MS
        if op != "burst":  # a burst: read in the same chunk as the line before
            host += 0.022
            arrival = max(arrival, host + late)
        line_ms = (ms - 1 - n) % WRAP_MS if op == "old" else ms
        out = core.feed(format_line(line_ms, 101_000, 3), arrival)
        if isinstance(out, Sample):
            assert last is None or out.t > last, (op, out.t, last)
            last = out.t


# ------------------------------------------------------------------------- the rate band


def feed_rate(core: SensorCore, hz: float, seconds: float) -> float:
    """Lines at ``hz`` for ``seconds``; returns the last arrival."""
    n = int(hz * seconds)
    for k in range(n):
        core.feed(format_line(round(k * 1000 / hz), 101_000, 3), k / hz)
    return (n - 1) / hz


@pytest.mark.parametrize(("hz", "band"), [(22.0, "low"), (45.0, "ok"), (90.0, "high")])
def test_a_rate_outside_the_band_is_flagged_on_its_side(hz: float, band: str) -> None:
    core = SensorCore(min_rate_hz=40.0, max_rate_hz=50.0)
    now = feed_rate(core, hz, 3.0)
    status = core.status(now, connected=True)
    assert status.rate_band == band
    assert status.rate_low == (band == "low")
    assert core.status(now, connected=False).rate_band == "ok"


def test_lines_read_in_one_chunk_at_connect_are_not_a_high_rate() -> None:
    core = SensorCore()
    for k in range(6):
        core.feed(format_line(k * 22, 101_000, 3), 10.0)
    assert core.status(10.01, connected=True).rate_band == "ok"


def test_the_band_comes_from_the_settings() -> None:
    env = {"HUGGIEBOT_SENSOR_MAX_RATE_HZ": "60", "HUGGIEBOT_SENSOR_MIN_RATE_HZ": "30"}
    s = load(SensorSettings, "sensor", Source(env=env))
    assert (s.min_rate_hz, s.max_rate_hz) == (30.0, 60.0)
    assert load(SensorSettings, "sensor", Source(env={})).max_rate_hz == 50.0
    with pytest.raises(ConfigError, match="max_rate_hz"):
        load(SensorSettings, "sensor", Source(env={"HUGGIEBOT_SENSOR_MAX_RATE_HZ": "40"}))
