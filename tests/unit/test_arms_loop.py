"""The fixed-rate loop on a fake clock, and the settings' cross-checks."""

from __future__ import annotations

import dataclasses
import threading

import pytest

from common.config import ConfigError
from services.arms.loop import FixedRateLoop
from services.arms.settings import ArmsSettings, check

pytestmark = pytest.mark.unit


class FakeClock:
    """Time moves only when the loop sleeps (or a tick takes long)."""

    def __init__(self) -> None:
        self.t = 100.0
        self.late: dict[int, float] = {}
        self.sleeps = 0

    def now(self) -> float:
        return self.t

    def sleep_until(self, deadline: float, stop: threading.Event) -> None:
        self.sleeps += 1
        self.t = max(self.t, deadline) + self.late.get(self.sleeps, 0.0)


def test_ticks_come_on_absolute_deadlines_and_late_ones_are_counted() -> None:
    clock = FakeClock()
    stop = threading.Event()
    times: list[float] = []

    def tick(now: float) -> None:
        times.append(now)
        if len(times) == 20:
            clock.t += 0.025  # a tick that takes 25 ms: more than two periods
        if len(times) >= 60:
            stop.set()

    clock.late = {6: 0.003}  # the sixth wake-up (tick 5) is 3 ms late
    loop = FixedRateLoop(0.01, tick, clock)
    loop.run(stop)
    assert len(times) == 60
    assert times[5] - times[4] == pytest.approx(0.013)
    assert times[6] - times[5] == pytest.approx(0.007)  # deadlines do not drift
    assert loop.overruns == 1
    assert times[30] - times[29] == pytest.approx(0.01)
    jitter = loop.jitter_ms()
    assert jitter["loop_jitter_p50_ms"] == pytest.approx(0.0, abs=1e-6)
    assert jitter["loop_jitter_p99_ms"] > 2.0


def test_settings_that_would_confuse_contact_with_leaning_back_are_refused() -> None:
    s = ArmsSettings()
    assert check(s) is s
    with pytest.raises(ConfigError, match="below release_nm"):
        check(dataclasses.replace(s, stop_elbow_nm=25.0))
    with pytest.raises(ConfigError, match="release_gesture_nm"):
        check(dataclasses.replace(s, release_gesture_nm=10.0))
