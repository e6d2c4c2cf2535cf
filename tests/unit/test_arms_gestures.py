"""The robot's gestures as offsets: the paper's joints, sizes and timing (§4)."""

from __future__ import annotations

import numpy as np
import pytest

from services.arms import gestures
from services.arms.limits import VELOCITY_LIMITS
from services.arms.poses import INWARD

pytestmark = pytest.mark.unit

DURATION = 2.0


def trace(track: gestures.OffsetTrack, until: float, dt: float = 0.005) -> np.ndarray:
    return np.array([track.sample(t)[0] for t in np.arange(0.0, until, dt)])


def extrema(signal: np.ndarray) -> list[float]:
    """Values at the turning points of a 1-D signal (and its end)."""
    d = np.diff(signal)
    turns = [i + 1 for i in range(len(d) - 1) if d[i] * d[i + 1] < 0 and abs(d[i]) > 0]
    return [round(float(signal[i]), 3) for i in turns]


def test_rub_lifts_the_left_shoulder_3_degrees_twice() -> None:
    track = gestures.rub(0.0, DURATION)
    x = trace(track, DURATION + 0.2)
    assert extrema(x[:, 0, 0]) == [3.0, 0.0, 3.0]
    assert x[-1, 0, 0] == pytest.approx(0.0)
    moved = np.abs(x).max(axis=0) > 1e-9
    assert moved.sum() == 1 and moved[0, 0]
    assert track.end_s == pytest.approx(DURATION)


def test_pat_bends_the_left_elbow_plus_3_minus_6_twice_then_back() -> None:
    track = gestures.pat(0.0, DURATION)
    x = trace(track, DURATION + 0.2)
    assert extrema(x[:, 0, 2]) == [3.0, -3.0, 3.0, -3.0]
    assert x[-1, 0, 2] == pytest.approx(0.0)
    moved = np.abs(x).max(axis=0) > 1e-9
    assert moved.sum() == 1 and moved[0, 2]
    assert track.end_s == pytest.approx(DURATION)


def test_squeeze_moves_shoulders_1_and_elbows_3_degrees_inward_then_back() -> None:
    track = gestures.squeeze(0.0, DURATION)
    x = trace(track, DURATION + 0.2)
    peak = x[np.argmax(np.abs(x[:, 0, 2]))]
    assert np.allclose(peak[:, 1:3] * INWARD[:, 1:3], [[1.0, 3.0], [1.0, 3.0]])
    assert np.abs(peak[:, [0, 3, 4, 5]]).max() == 0
    assert np.abs(x[-1]).max() == pytest.approx(0.0)
    assert track.end_s == pytest.approx(DURATION)


def test_the_held_squeeze_stays_tight_until_eased_off() -> None:
    track = gestures.held_squeeze(0.0, 0.5)
    for t in (0.5, 3.0, 30.0):
        assert np.allclose(track.sample(t)[0], gestures.squeeze_offset())
        assert not track.finished(t)
    track.ease_off(30.0, 0.5)
    assert not track.finished(30.2)
    assert track.finished(30.5)
    assert np.abs(track.sample(30.5)[0]).max() == pytest.approx(0.0)


def test_gestures_start_and_end_at_rest_and_stay_under_the_speed_limits() -> None:
    for name in gestures.GESTURE_NAMES:
        track = gestures.fixed(name, 0.0, DURATION)
        _, v0, a0 = track.sample(0.0)
        _, v1, a1 = track.sample(track.end_s)
        assert np.abs(np.stack([v0, a0, v1, a1])).max() == pytest.approx(0.0, abs=1e-9)
        assert (track.peak_speed() <= VELOCITY_LIMITS).all()
        speeds = np.array([np.abs(track.sample(t)[1]).max() for t in np.arange(0, DURATION, 0.001)])
        assert speeds.max() == pytest.approx(track.peak_speed().max(), rel=0.01)


def test_layered_gestures_add_up() -> None:
    held = gestures.held_squeeze(0.0, 0.5)
    rub = gestures.rub(1.0, DURATION)
    total, _, _ = gestures.total([held, rub], 1.5)
    assert total[0, 0] == pytest.approx(3.0)
    assert np.allclose(total[:, 1:3], gestures.squeeze_offset()[:, 1:3])
    lo, hi = gestures.extremes([held, rub])
    assert hi[0, 0] == pytest.approx(3.0) and lo[0, 2] == pytest.approx(-3.0)


def test_an_unknown_gesture_is_named_in_the_error() -> None:
    with pytest.raises(ValueError, match="hug"):
        gestures.fixed("hug", 0.0, DURATION)
