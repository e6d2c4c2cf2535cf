"""The view's bridge: what each bus message becomes in Rerun (entity paths and archetypes)."""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
import rerun as rr

from common.messages import (
    GESTURES,
    ArmEvent,
    ArmState,
    BehaviorDecision,
    BehaviorState,
    ChestSample,
    ContactEvent,
    DepthFrame,
    GestureEstimate,
    SensorStatus,
    ServiceStatus,
    SimTruth,
    Speech,
    UserObservation,
)
from common.view import paths
from common.view.bridge import Bridge, Entry, Options

pytestmark = pytest.mark.unit

T0 = 1_800_000_000.0
TRUE = list(paths.TRUE_COLORS)


@pytest.fixture(autouse=True)
def strict_rerun() -> Iterator[None]:
    """Bad archetype arguments raise instead of being logged as a warning."""
    rr.set_strict_mode(True)
    yield
    rr.set_strict_mode(False)


def _column(archetype: Any, name: str) -> list[Any]:
    return list(getattr(archetype, name).as_arrow_array().to_pylist())


def _at(entries: list[Entry], path: str) -> list[Any]:
    return [a for p, a in entries if p == path]


def _one(entries: list[Entry], path: str) -> Any:
    found = _at(entries, path)
    assert len(found) == 1, f"{path}: {found}"
    return found[0]


def chest(t: float, pa: float = 101_000.0, mic: int = 300) -> ChestSample:
    return ChestSample(seq=1, t=t, pressure_pa=pa, mic=mic)


def touch(t: float, action: str, since: float | None = None) -> SimTruth:
    fields: dict[str, Any] = {"action": action, "contact": action != "idle"}
    if since is not None:
        fields["since"] = since
    return SimTruth(seq=1, t=t, label="touch", fields=fields)


def gesture(t: float, label: str) -> GestureEstimate:
    p = tuple(0.7 if g == label else 0.1 for g in GESTURES)
    return GestureEstimate(
        seq=1, t=t, window_end_seq=1, label=label, probabilities=p, latency_ms=5.0, gap=False
    )


def arm_state(t: float, phase: str = "embraced", torque: float = 3.0) -> ArmState:
    angles = np.array([[90.0, 200.0, 150.0, 0.0, 10.0, 0.0], [270.0, 160.0, 210.0, 0, 350, 0]])
    return ArmState(seq=1, t=t, phase=phase, angles_deg=angles, torques_nm=np.full((2, 6), torque))


def status(t: float, state: str = "running", errors: int = 0) -> ServiceStatus:
    return ServiceStatus(
        seq=1,
        t=t,
        service="perception",
        state=state,
        uptime_s=1.0,
        received=1,
        published=1,
        dropped_invalid=0,
        dropped_overflow=0,
        handler_errors=errors,
        detail={},
    )


def user(t: float, present: bool = True) -> UserObservation:
    return UserObservation(
        seq=1,
        t=t,
        present=present,
        track_id=1 if present else -1,
        distance_m=1.5 if present else None,
        height_m=1.72 if present else None,
        speed_mps=0.5,
        approaching=True,
        in_personal_space=False,
        bbox=(100, 40, 200, 600) if present else (0, 0, 0, 0),
    )


def test_chest_samples_are_plotted_and_not_coloured_before_any_truth() -> None:
    out = Bridge().entries(chest(T0, 100_900.0, 512))
    assert _column(_one(out, paths.PRESSURE), "scalars") == [100_900.0]
    assert _column(_one(out, paths.MIC), "scalars") == [512.0]
    assert not _at(out, paths.PRESSURE_TRUE)


def test_the_true_touch_colours_the_samples_from_its_own_change_on() -> None:
    bridge = Bridge()
    lane = bridge.entries(touch(T0 + 1.0, "squeeze"))
    assert _column(_one(lane, paths.LANE_TRUE), "state") == ["squeeze"]
    before = _column(_one(bridge.entries(chest(T0 + 0.9)), paths.PRESSURE_TRUE), "scalars")
    after = _column(_one(bridge.entries(chest(T0 + 1.1, 101_500.0)), paths.MIC_TRUE), "scalars")
    assert all(math.isnan(v) for v in before)  # before the first truth: no class
    assert after[TRUE.index("squeeze")] == 300.0
    assert sum(not math.isnan(v) for v in after) == 1


def test_a_refresh_of_the_same_touch_adds_no_span_and_since_places_the_change() -> None:
    bridge = Bridge()
    bridge.entries(touch(T0, "rub"))
    assert bridge.entries(touch(T0 + 1.0, "rub", since=T0)) == []
    late = Bridge()  # a view that joined during the rub learns when it started
    late.entries(touch(T0 + 5.0, "pat", since=T0 + 2.0))
    assert late.true_label_at(T0 + 3.0) == "pat"
    assert late.true_label_at(T0 + 1.0) is None


def test_accidents_are_shown_as_themselves_but_coloured_as_hold_and_idle_ends_spans() -> None:
    bridge = Bridge()
    lane = bridge.entries(touch(T0, "shift"))
    assert _column(_one(lane, paths.LANE_TRUE), "state") == ["shift"]
    assert bridge.true_label_at(T0 + 0.1) == "hold"
    lane = bridge.entries(touch(T0 + 1.0, "idle"))
    assert _column(_one(lane, paths.LANE_TRUE), "state") == [""]
    values = _column(_one(bridge.entries(chest(T0 + 1.5)), paths.PRESSURE_TRUE), "scalars")
    assert all(math.isnan(v) for v in values)


def test_unknown_true_actions_and_other_truth_labels_are_tolerated() -> None:
    bridge = Bridge()
    bridge.entries(touch(T0, "rub"))
    assert _column(_one(bridge.entries(touch(T0 + 1, "dance")), paths.LANE_TRUE), "state") == [""]
    other = SimTruth(seq=1, t=T0, label="arms", fields={"x": 1.0})
    assert bridge.entries(other) == []
    odd = SimTruth(seq=1, t=T0, label="touch", fields={"action": 3, "since": "soon"})
    assert bridge.entries(odd) == []  # still no gesture: no new span


def test_detected_gestures_give_probabilities_and_a_span_per_change() -> None:
    bridge = Bridge()
    first = bridge.entries(gesture(T0, "pat"))
    assert _column(_one(first, paths.PROBABILITIES), "scalars") == pytest.approx(
        [0.1, 0.1, 0.7, 0.1]
    )
    assert _column(_one(first, paths.LANE_DETECTED), "state") == ["pat"]
    assert not _at(bridge.entries(gesture(T0 + 0.2, "pat")), paths.LANE_DETECTED)
    on = bridge.entries(ContactEvent(seq=1, t=T0, on=True, baseline_pa=100_800.0, baseline_mic=3))
    assert _column(_one(on, paths.LANE_CONTACT), "state") == ["contact"]
    ends = bridge.entries(
        ContactEvent(seq=1, t=T0 + 1, on=False, baseline_pa=None, baseline_mic=None)
    )
    assert _column(_one(ends, paths.LANE_DETECTED), "state") == [""]
    assert _column(_one(ends, paths.LANE_CONTACT), "state") == [""]
    gap = _column(_one(ends, paths.PROBABILITIES), "scalars")  # no line across the pause
    assert len(gap) == len(GESTURES) and all(math.isnan(v) for v in gap)


def test_arm_states_give_joints_thresholds_3d_and_phase() -> None:
    bridge = Bridge()
    out = bridge.entries(arm_state(T0))
    assert _column(_one(out, paths.torques("left")), "scalars") == [3.0] * 6
    assert len(_column(_one(out, paths.angles("right")), "scalars")) == 6
    assert _column(_one(out, paths.TORQUE_LIMITS), "scalars") == [20.0, 40.0, -20.0, -40.0]
    strips = _column(_one(out, paths.ARMS_3D), "strips")
    assert len(strips) == 2 and len(strips[0]) == 13
    assert _column(_one(out, paths.LANE_ARMS), "state") == ["embraced"]
    soon = bridge.entries(arm_state(T0 + 0.01))
    assert not _at(soon, paths.TORQUE_LIMITS) and not _at(soon, paths.ARMS_3D)
    assert not _at(soon, paths.LANE_ARMS)
    later = bridge.entries(arm_state(T0 + 1.5, phase="gesture"))
    assert _at(later, paths.TORQUE_LIMITS) and _at(later, paths.ARMS_3D)
    assert _column(_one(later, paths.LANE_ARMS), "state") == ["gesture"]


def test_depth_frames_are_thinned_and_the_person_s_box_follows_the_scale() -> None:
    bridge = Bridge(Options(depth_period_s=0.5, depth_step=2))
    depth = np.full((720, 1280), 2000, dtype=np.uint16)
    frame = DepthFrame(seq=1, t=T0, depth_mm=depth, fx=651.55, fy=651.55, cx=640.0, cy=360.0)
    image = _one(bridge.entries(frame), paths.DEPTH)
    assert image.buffer.as_arrow_array().to_pylist()  # logged
    assert _column(image, "format")[0]["width"] == 640
    assert bridge.entries(DepthFrame(**{**frame.to_dict(), "t": T0 + 0.1})) == []
    assert bridge.entries(DepthFrame(**{**frame.to_dict(), "t": T0 + 0.6}))
    box = _one(bridge.entries(user(T0)), paths.USER_BOX)
    assert _column(box, "centers") == [[100.0, 170.0]]  # (100 + 200/2, 40 + 600/2) / 2
    assert _column(box, "labels") == ["1.72 m tall\n1.5 m away"]


def test_a_person_who_leaves_is_cleared_once() -> None:
    bridge = Bridge()
    bridge.entries(user(T0))
    gone = bridge.entries(user(T0 + 1, present=False))
    assert _at(gone, paths.USER_BOX) and _at(gone, paths.USER_3D)
    assert _column(_one(gone, paths.LANE_USER), "state") == [""]
    assert bridge.entries(user(T0 + 2, present=False)) == []


def _texts(entries: list[Entry]) -> list[tuple[str, str]]:
    return [
        (_column(a, "level")[0], _column(a, "text")[0])
        for _, a in entries
        if isinstance(a, rr.TextLog)
    ]


def test_decisions_speech_states_and_arm_events_are_logged() -> None:
    bridge = Bridge()
    decision = BehaviorDecision(
        seq=1,
        t=T0,
        index=3,
        trigger="rub",
        mode="layered",
        probabilities=(0.02, 0.67, 0.31, 0.0),
        draw=0.4,
        chosen="rub",
        excluded=("squeeze",),
    )
    [(level, line)] = _texts(bridge.entries(decision))
    assert level == "INFO"
    assert "#3: rub -> rub (layered, without squeeze)" in line and "rub .67" in line
    assert "draw 0.400" in line
    [(_, said)] = _texts(bridge.entries(Speech(seq=1, t=T0, text="Can I have a hug, please?")))
    assert said == 'says "Can I have a hug, please?"'
    state = bridge.entries(BehaviorState(seq=1, t=T0, state="inviting", reason="user close"))
    assert _texts(state) == [("INFO", "state inviting: user close")]
    assert _column(_one(state, paths.LANE_BEHAVIOR), "state") == ["inviting"]
    started = ArmEvent(
        seq=1, t=T0, command_id="c1", kind="gesture_started", detail={"gesture": "pat"}
    )
    assert _column(_one(bridge.entries(started), paths.LANE_ROBOT), "state") == ["pat"]
    refused = ArmEvent(seq=1, t=T0, command_id="c2", kind="refused", detail={"why": "stale"})
    assert _texts(bridge.entries(refused)) == [("WARN", "arms refused (c2): why=stale")]
    done = ArmEvent(seq=1, t=T0, command_id="c1", kind="gesture_finished", detail={})
    assert _column(_one(bridge.entries(done), paths.LANE_ROBOT), "state") == [""]


def test_service_warnings_are_logged_when_something_changes() -> None:
    bridge = Bridge()
    assert _texts(bridge.entries(status(T0))) == [("INFO", "perception: running")]
    assert bridge.entries(status(T0 + 1)) == []
    assert _texts(bridge.entries(status(T0 + 2, errors=2))) == [
        ("WARN", "perception: 2 handler errors")
    ]
    assert _texts(bridge.entries(status(T0 + 3, state="failed", errors=2))) == [
        ("WARN", "perception: failed")
    ]
    low = SensorStatus(
        seq=1,
        t=T0,
        port="/dev/pts/3",
        connected=True,
        rate_hz=22.0,
        rate_low=True,
        rate_high=False,
        samples=10,
        parse_errors={},
    )
    assert _texts(bridge.entries(low)) == [("WARN", "chest board: rate low (22.0 Hz)")]
    assert bridge.entries(low) == []
    assert _texts(bridge.liveliness("vision", False)) == [("WARN", "vision is gone")]


def test_every_series_has_as_many_styles_as_values() -> None:
    """SeriesLines names and colours line up with the Scalars logged on the same entity."""
    bridge = Bridge()
    styles = {p: a for p, a in bridge.static() if isinstance(a, rr.SeriesLines)}
    bridge.entries(touch(T0, "rub"))
    logged = [
        *bridge.entries(chest(T0 + 1)),
        *bridge.entries(gesture(T0 + 1, "rub")),
        *bridge.entries(arm_state(T0 + 1)),
    ]
    scalars = {p: a for p, a in logged if isinstance(a, rr.Scalars)}
    assert set(scalars) == set(styles)
    for path, values in scalars.items():
        n = len(_column(values, "scalars"))
        assert len(_column(styles[path], "names")) == n, path
        assert len(_column(styles[path], "colors")) == n, path


def test_everything_logs_into_a_recording() -> None:
    """Every entry is a valid archetype for rr.log (strict mode raises otherwise)."""
    stream = rr.RecordingStream("test_view_bridge")
    stream.memory_recording()
    bridge = Bridge()
    for path, archetype in bridge.static():
        stream.log(path, archetype, static=True)
    messages = [
        touch(T0, "squeeze"),
        chest(T0 + 0.1),
        gesture(T0 + 0.2, "squeeze"),
        arm_state(T0 + 0.3),
        user(T0 + 0.4),
        user(T0 + 0.5, present=False),
        status(T0 + 0.6, errors=1),
    ]
    for msg in messages:
        stream.set_time("t", timestamp=msg.t)
        for path, archetype in bridge.entries(msg):
            stream.log(path, archetype)
