"""The jerk-limited reference: bounds hold, targets are reached without overshoot."""

from __future__ import annotations

import numpy as np
import pytest

from services.arms.motion import JerkLimitedReference, joint_delta, stop_distance

pytestmark = pytest.mark.unit

DT = 0.01


def run(ref: JerkLimitedReference, steps: int = 2000) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    p, v, a = [], [], []
    for _ in range(steps):
        ref.step(DT)
        p.append(ref.p.copy())
        v.append(ref.v.copy())
        a.append(ref.a.copy())
        if ref.settled():
            break
    return np.array(p), np.array(v), np.array(a)


@pytest.mark.parametrize("distance", [0.3, 3.0, -6.0, 40.0, -120.0])
@pytest.mark.parametrize(("speed", "accel", "jerk"), [(20.0, 60.0, 300.0), (36.0, 150.0, 3000.0)])
def test_moves_stay_inside_their_bounds_and_stop_on_target(
    distance: float, speed: float, accel: float, jerk: float
) -> None:
    ref = JerkLimitedReference(np.zeros((2, 6)), accel, jerk)
    target = np.zeros((2, 6))
    target[0, 1] = distance
    ref.go(target, np.full((2, 6), speed))
    p, v, a = run(ref)
    assert ref.settled()
    assert ref.p[0, 1] == pytest.approx(distance, abs=0.01)
    assert np.abs(v).max() <= speed + 1e-6
    assert np.abs(a).max() <= accel + 1e-6
    assert np.abs(np.diff(a[:, 0, 1])).max() / DT <= jerk * 1.0001
    overshoot = np.max(np.sign(distance) * p[:, 0, 1]) - abs(distance)
    assert overshoot <= 0.01
    assert np.all(p[:, 1] == 0) and np.all(p[:, 0, [0, 2, 3, 4, 5]] == 0)


def test_a_long_move_cruises_at_the_fixed_speed() -> None:
    ref = JerkLimitedReference(np.zeros((2, 6)), 60.0, 300.0)
    target = np.zeros((2, 6))
    target[1, 2] = 60.0
    ref.go(target, np.full((2, 6), 20.0))
    _, v, _ = run(ref)
    cruising = np.abs(v[:, 1, 2] - 20.0) < 0.01
    assert cruising.sum() * DT > 1.5


def test_joints_of_an_arm_arrive_together() -> None:
    ref = JerkLimitedReference(np.zeros((2, 6)), 60.0, 300.0)
    target = np.zeros((2, 6))
    target[0, 1], target[0, 2] = 40.0, -10.0
    ref.go(target, np.full((2, 6), 20.0))
    p, _, _ = run(ref)
    arrive = [int(np.argmax(np.abs(p[:, 0, j] - target[0, j]) < 0.05)) for j in (1, 2)]
    assert abs(arrive[0] - arrive[1]) * DT < 0.3


def test_retargeting_mid_move_keeps_the_bounds() -> None:
    ref = JerkLimitedReference(np.zeros((2, 6)), 60.0, 300.0)
    target = np.zeros((2, 6))
    target[0, 1] = 50.0
    ref.go(target, np.full((2, 6), 20.0))
    for _ in range(150):
        ref.step(DT)
    target[0, 1] = -20.0
    ref.go(target, np.full((2, 6), 20.0))
    _, v, a = run(ref)
    assert ref.p[0, 1] == pytest.approx(-20.0, abs=0.01)
    assert np.abs(np.diff(a[:, 0, 1])).max() / DT <= 300.0 * 1.0001
    assert np.abs(v).max() <= 20.0 + 1e-6


def test_continuous_joints_take_the_short_way_round() -> None:
    here = np.zeros((2, 6))
    here[0, 0] = 359.0
    there = np.zeros((2, 6))
    there[0, 0] = 1.0
    assert joint_delta(there, here)[0, 0] == pytest.approx(2.0)
    here[0, 1], there[0, 1] = 300.0, 60.0  # joint 2 has end stops: no wrapping
    assert joint_delta(there, here)[0, 1] == pytest.approx(-240.0)


def test_stop_distance_matches_a_simulated_hard_stop() -> None:
    v, a, amax, jmax = np.array([20.0]), np.array([10.0]), 60.0, 300.0
    predicted = float(stop_distance(v, a, amax, jmax)[0])
    # brake: jerk -J until -A, hold, jerk +J back to zero accel when v hits zero
    pos, vel, acc, dt = 0.0, 20.0, 10.0, 1e-4
    while vel > 0:
        t_release = -acc / jmax
        coasting = vel + acc * t_release + 0.5 * jmax * t_release**2
        jerk = jmax if coasting <= 0 else -jmax
        acc = float(np.clip(acc + jerk * dt, -amax, amax))
        vel += acc * dt
        pos += vel * dt
    assert predicted == pytest.approx(pos, rel=0.02)
