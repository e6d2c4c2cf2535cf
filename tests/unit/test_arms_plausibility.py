"""Joint readings the arm could not have produced are refused before the controller sees them."""

from __future__ import annotations

import numpy as np
import pytest

from services.arms import poses
from services.arms.plausibility import PlausibilityCheck

pytestmark = pytest.mark.unit

ZERO = np.zeros(6)
START = poses.HUG_REQUEST[0].copy()


def test_a_smoothly_moving_arm_passes() -> None:
    check = PlausibilityCheck()
    for i in range(200):
        angles = START + np.array([0.0, 0.3, -0.3, 0.0, 0.0, 0.0]) * i  # 30°/s at 100 Hz
        assert check.check(angles, np.full(6, 30.0), np.full(6, 5.0), i * 0.01) is None


def test_a_jump_faster_than_the_arm_can_move_is_refused_and_not_kept() -> None:
    check = PlausibilityCheck()
    assert check.check(START, ZERO, ZERO, 0.0) is None
    forged = START + np.array([0.0, 30.0, 0.0, 0.0, 0.0, 0.0])
    why = check.check(forged, ZERO, ZERO, 0.005)
    assert why is not None and "jumped 30.0°" in why
    assert check.check(START, ZERO, ZERO, 0.01) is None  # the real stream carries on


def test_interleaved_forged_readings_are_refused_every_time() -> None:
    check = PlausibilityCheck()
    refused = 0
    for i in range(100):
        real = START + np.array([0.0, 0.01 * i, 0.0, 0.0, 0.0, 0.0])
        refused += check.check(real, ZERO, ZERO, i * 0.01) is not None
        refused += check.check(real + 30.0, ZERO, ZERO, i * 0.01 + 0.005) is not None
    assert refused == 100


def test_impossible_values_are_refused() -> None:
    cases = [
        (START + np.array([0.0, 200.0, 0.0, 0, 0, 0]), ZERO, ZERO, "outside its"),
        (START, np.full(6, 500.0), ZERO, "faster than a JACO"),
        (START, ZERO, np.full(6, 300.0), "more than a JACO holds"),
    ]
    for angles, velocities, torques, why in cases:
        got = PlausibilityCheck().check(angles, velocities, torques, 0.0)
        assert got is not None and why in got, got


def test_after_a_long_gap_the_arm_may_be_anywhere() -> None:
    """The driver opened the arms on its own while the controller was away."""
    check = PlausibilityCheck()
    assert check.check(START, ZERO, ZERO, 0.0) is None
    moved = START + np.array([0.0, -25.0, 25.0, 0.0, 0.0, 0.0])
    assert check.check(moved, ZERO, ZERO, 5.0) is None
