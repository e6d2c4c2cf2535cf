"""The lean-back threshold: 20 Nm, raised only for a gesture's motion, by as much as its swing
at that moment asks, within a budget, and relative to the squeeze's own torque during a held
squeeze; never above the paper's 40 Nm."""

from __future__ import annotations

import numpy as np
import pytest

from services.arms import gestures, poses
from services.arms.limits import ELBOW
from services.arms.release import ReleaseThreshold
from services.arms.settings import ArmsSettings
from tests.helpers.fake_arms import FakeArms, Rig

pytestmark = pytest.mark.unit

S = ArmsSettings()
RIGHT_ELBOW = (1, ELBOW)


def hugging() -> Rig:
    rig = Rig()
    rig.embrace(contact=20.0)
    rig.run(0.5)
    return rig


def arms(rig: Rig) -> FakeArms:
    assert isinstance(rig.arms, FakeArms)
    return rig.arms


def lean_on_right_elbow(rig: Rig, extra_nm: float) -> None:
    """The person leans back: extra torque on the right elbow, in the direction it holds."""
    sign = poses.INWARD[RIGHT_ELBOW]

    def extra(_t: float) -> np.ndarray:
        out = np.zeros((2, 6))
        out[RIGHT_ELBOW] = sign * extra_nm
        return out

    arms(rig).extra = extra


def lean_needed(rig: Rig, ramp_nm_per_s: float = 20.0, limit_s: float = 3.0) -> float:
    """Ramp the lean up until the arms let go; the extra torque it took, Nm."""
    start = len(rig.events)
    for i in range(round(limit_s / 0.01)):
        extra = ramp_nm_per_s * 0.01 * i
        lean_on_right_elbow(rig, extra)
        rig.step()
        if any(e.kind == "released" for e in rig.events[start:]):
            return extra
    raise AssertionError(f"not released by {ramp_nm_per_s * limit_s} Nm of lean")


def released_by(rig: Rig) -> dict[str, object]:
    found = [e for e in rig.events if e.kind == "released"]
    assert found, rig.kinds()
    return dict(found[0].detail)


def test_after_a_gestures_motion_the_plain_threshold_is_back() -> None:
    rig = hugging()
    rig.send("gesture", "g", gesture="rub")
    rig.run_until("gesture_finished", 3)
    lean_on_right_elbow(rig, 16.0)  # with the ~6 Nm hold: over 20, under 40
    rig.step()
    assert released_by(rig)["threshold_nm"] == S.release_nm


def test_a_gesture_right_after_another_is_raised_only_after_a_plain_gap() -> None:
    """The arms take a new gesture as soon as the last one ends: its first ``raise_gap_s``
    runs at the plain threshold, so 40 Nm never lasts longer than one gesture's motion."""
    rig = hugging()
    rig.send("gesture", "g1", gesture="rub")
    rig.run_until("gesture_finished", 3)
    rig.send("gesture", "g2", gesture="pat")
    rig.run(0.1)
    lean_on_right_elbow(rig, 16.0)
    rig.step()
    assert released_by(rig)["threshold_nm"] == S.release_nm


def test_gestures_chained_as_behavior_does_are_each_raised() -> None:
    """behavior answers again 2.5 s after a 2 s gesture: after the plain gap, raised again."""
    rig = hugging()
    rig.send("gesture", "g1", gesture="rub")
    rig.run(2.5)
    rig.send("gesture", "g2", gesture="pat")
    rig.run(0.3)
    limits = rig.core.release.limits(rig.now)
    assert (limits > S.release_nm).all() and (limits <= S.release_nm + S.raise_pat_nm).all()


def test_raised_windows_never_join_up_whatever_the_gestures() -> None:
    rng = np.random.default_rng(3)
    t = 0.0
    threshold = ReleaseThreshold(S)
    for _ in range(60):
        t += float(rng.uniform(0.05, 3.0))
        threshold.gesture_started(t, S.gesture_s, gestures.fixed("squeeze", t, S.gesture_s))
    samples = np.array(
        [(threshold.limits(u) > S.release_nm).all() for u in np.arange(0.0, t + 3.0, 0.01)]
    )
    longest = run = 0
    for value in samples:
        run = run + 1 if value else 0
        longest = max(longest, run)
    assert longest * 0.01 <= S.gesture_s + 0.011
    rises = np.flatnonzero(np.diff(samples.astype(int)) == 1)
    falls = np.flatnonzero(np.diff(samples.astype(int)) == -1)
    for rise in rises:
        before = falls[falls < rise]
        if len(before):
            assert (rise - before[-1]) * 0.01 >= S.raise_gap_s - 0.011


def test_a_held_squeeze_keeps_no_raised_threshold_once_it_has_settled() -> None:
    rig = hugging()
    rig.send("squeeze_start", "s")
    rig.run(5.0)
    assert rig.phase() == "squeezing"
    limits = rig.core.release.limits(rig.now)
    assert (limits < S.release_gesture_nm).all()
    lean_on_right_elbow(rig, 20.0)
    rig.step()
    detail = released_by(rig)
    assert detail["reason"] == "torque"
    assert S.release_nm <= float(str(detail["threshold_nm"])) < S.release_gesture_nm


def test_leaning_out_of_a_held_squeeze_takes_no_more_than_out_of_a_plain_hug() -> None:
    plain = lean_needed(hugging())
    squeezing = hugging()
    squeezing.send("squeeze_start", "s")
    squeezing.run(2.0)
    needed = lean_needed(squeezing)
    assert S.squeeze_margin_share * plain - 0.5 <= needed <= plain + 0.5


def test_the_squeeze_threshold_stays_between_the_papers_two() -> None:
    threshold = ReleaseThreshold(S)
    for i in range(30):
        threshold.note(i * 0.01, np.full((2, 6), 2.0))
    threshold.squeeze_started(0.3, gestures.held_squeeze(0.3, S.squeeze_ramp_s))
    t = 0.3
    while t < 0.3 + S.squeeze_ramp_s + S.squeeze_settle_s + 0.05:
        t += 0.01
        threshold.note(t, np.full((2, 6), 35.0))
    limits = threshold.limits(t)
    assert (limits == S.release_gesture_nm).all()  # 35 + 18 capped at 40
    threshold.squeeze_ended()
    assert (threshold.limits(t) == S.release_nm).all()


def test_the_raise_follows_the_gestures_swing_and_ends_with_its_motion() -> None:
    """A squeeze: no raise at its start, the full raise while it holds tight (lagged a
    little, as the torque is), the plain threshold again once its motion is over."""
    rig = hugging()
    start = rig.now
    assert rig.send("gesture", "g", gesture="squeeze")[0].kind == "accepted"
    limits = []
    while rig.now < start + S.gesture_s + 0.3:
        limits.append((round(rig.now - start, 3), float(rig.core.release.limits(rig.now).max())))
        rig.step()
    assert limits[0] == (0.0, S.release_nm)
    peak = S.release_nm + S.raise_squeeze_nm
    held = [v for t, v in limits if 0.4 * S.gesture_s <= t <= 0.65 * S.gesture_s]
    assert held and all(v == pytest.approx(peak) for v in held)
    assert all(v <= peak + 1e-9 for _, v in limits)
    assert all(v == S.release_nm for t, v in limits if t >= S.gesture_s + 0.015)
    ramp = [v for t, v in limits if t <= 0.35 * S.gesture_s]
    assert ramp == sorted(ramp), "the raise grows with the swing"
