"""Consent and identity in the hug state machine: a sustained walk into reach is the answer to
the invitation, a changed mind before contact sends the arms back, and heights and walks are
the attended track's own. ``HugRules.paper()`` keeps v3.0's rising edge: each case below also
shows what v3.0 did (the failures the consent rules fix)."""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence

import pytest

from services.behavior.core import (
    ArmsReport,
    Command,
    ContactOn,
    Event,
    HugMemory,
    HugRules,
    MoveArms,
    Phase,
    ServicesReady,
    StaleInput,
    StateChanged,
    Tick,
    UserGone,
    UserSeen,
    initial_state,
    step,
)
from services.behavior.settings import BehaviorSettings, hug_rules
from tests.helpers.behavior_script import PAPER, arm, feed

pytestmark = pytest.mark.unit

OURS = HugRules()
V3 = HugRules.paper()
FPS = 3.0  # vision's rate on the robot's two cores (2-3 frames a second)
USER, PASSER = 1, 2


def frame(
    t: float,
    distance_m: float,
    *,
    track: int = USER,
    height_m: float = 1.65,
    approaching: bool = False,
) -> UserSeen:
    return UserSeen(t, True, distance_m, height_m, approaching, True, track)


def walk(
    t0: float,
    d0: float,
    d1: float,
    speed_mps: float,
    *,
    approaching: bool = True,
    track: int = USER,
    height_m: float = 1.65,
) -> Iterator[UserSeen]:
    """Frames of a walk from d0 to d1 at ``speed_mps`` (vision's flag as given), then the
    last frame at d1."""
    n = max(1, math.ceil(abs(d0 - d1) / speed_mps * FPS))
    for i in range(n + 1):
        d = d0 + (d1 - d0) * i / n
        yield frame(
            t0 + i / FPS, round(d, 4), track=track, height_m=height_m, approaching=approaching
        )


def stand(t0: float, t1: float, d: float, **kw: object) -> Iterator[UserSeen]:
    n = round((t1 - t0) * FPS)
    for i in range(n + 1):
        yield frame(t0 + i / FPS, d, **kw)  # type: ignore[arg-type]


def start(rules: HugRules) -> HugMemory:
    state, _ = feed(initial_state(PAPER, rules), [ServicesReady(0.0), UserGone(0.5)])
    return state


def run(state: HugMemory, events: Sequence[Event]) -> tuple[HugMemory, list[Command]]:
    out: list[Command] = []
    for e in events:
        state, cmds = step(state, e)
        out += cmds
    return state, out


def embrace_at(cmds: Sequence[Command]) -> list[MoveArms]:
    return arm(cmds, "embrace")


def reasons(cmds: Sequence[Command]) -> list[str]:
    return [c.reason for c in cmds if isinstance(c, StateChanged)]


def closing(rules: HugRules = OURS) -> tuple[HugMemory, float]:
    """Invited at 2.5 m, walked in at 1 m/s: closing, the user at 0.9 m still coming."""
    state, cmds = run(start(rules), [*stand(1.0, 2.0, 2.5), *walk(2.0, 2.5, 0.9, 1.0)])
    assert state.phase is Phase.CLOSING and embrace_at(cmds)
    return state, 2.0 + 1.6


# ------------------------------------------------------------------------------ acceptance


def test_walking_in_from_3_m_while_invited_is_embraced_once_inside_reach() -> None:
    """Invited mid-walk at 2.6 m: the walk under way is the answer (v3.0 waited for a rising
    edge that never came and lowered the arms at the invitation timeout)."""
    frames = list(walk(1.0, 3.0, 0.5, 1.0))
    state, cmds = run(start(OURS), frames)
    [embrace] = embrace_at(cmds)
    at = next(f for f in frames if f.t == embrace.t)
    assert at.distance_m is not None and 0.5 < at.distance_m <= OURS.reach_m
    assert "user_walked_in" in reasons(cmds) and state.phase is Phase.CLOSING
    v3, v3_cmds = run(start(V3), frames)
    assert v3.phase is Phase.INVITING and not embrace_at(v3_cmds)


def test_a_02_m_step_and_stop_is_not_acceptance() -> None:
    """v3.0 took the step's rising edge for consent and closed on someone who stayed put."""
    frames = [
        *stand(1.0, 3.0, 1.2),
        *walk(3.0, 1.2, 1.0, 1.0),
        *stand(3.3, 10.0, 1.0),
    ]
    state, cmds = run(start(OURS), [*frames, Tick(20.0)])
    assert state.phase is Phase.INVITING and not embrace_at(cmds)
    v3, v3_cmds = run(start(V3), frames)
    assert v3.phase is Phase.CLOSING and embrace_at(v3_cmds)


def test_a_slow_walker_unseen_by_the_approaching_flag_is_embraced() -> None:
    """0.25 m/s from 2.5 m, vision's ``approaching`` never set: the distances tell."""
    frames = [*stand(1.0, 2.0, 2.5), *walk(2.0, 2.5, 0.5, 0.25, approaching=False)]
    _, cmds = run(start(OURS), frames)
    [embrace] = embrace_at(cmds)
    at = next(f for f in frames if f.t == embrace.t)
    assert at.distance_m is not None and at.distance_m <= OURS.reach_m
    v3, v3_cmds = run(start(V3), frames)
    assert not embrace_at(v3_cmds) and v3.phase is Phase.INVITING


def test_inside_reach_but_not_walked_far_enough_is_not_acceptance() -> None:
    """Invited standing at 1.0 m and stepping to 0.8 m: inside reach, but no walk in."""
    frames = [*stand(1.0, 2.0, 1.0), *walk(2.0, 1.0, 0.8, 0.5), *stand(2.5, 6.0, 0.8)]
    state, cmds = run(start(OURS), frames)
    assert state.phase is Phase.INVITING and not embrace_at(cmds)


def test_walking_off_and_coming_back_is_acceptance_on_the_way_back() -> None:
    frames = [*stand(1.0, 2.0, 2.0), *walk(2.0, 2.0, 3.0, 1.0), *walk(3.2, 3.0, 0.6, 1.0)]
    state, cmds = run(start(OURS), frames)
    assert state.phase is Phase.CLOSING and len(embrace_at(cmds)) == 1


# -------------------------------------------------------------------------- changed minds


def test_a_user_who_stops_while_closing_gets_the_invitation_back() -> None:
    state, t = closing()
    state, cmds = run(state, list(stand(t, t + 3.0, 0.9)))
    assert arm(cmds) == [MoveArms(arm(cmds)[0].t, "invite", {"reason": "user_stopped"})]
    assert state.phase is Phase.INVITING and reasons(cmds) == ["user_stopped"]
    v3, _ = closing(V3)
    v3, v3_cmds = run(v3, list(stand(t, t + 3.0, 0.9)))
    assert v3.phase is Phase.CLOSING and not arm(v3_cmds), "v3.0 closes on air"


def test_a_user_who_turns_away_while_closing_gets_the_invitation_back() -> None:
    state, t = closing()
    state, cmds = run(state, list(walk(t, 0.9, 2.0, 1.0)))
    assert [c.kind for c in arm(cmds)] == ["invite"]
    assert state.phase is Phase.INVITING and reasons(cmds) == ["user_turned_away"]


def test_a_user_who_arrives_and_stands_at_the_chest_is_closed_on() -> None:
    """Standing at the robot is waiting for the arms, not a changed mind; so is vanishing
    from the camera there."""
    state, t = closing()
    state, cmds = run(state, [*walk(t, 0.9, 0.5, 1.0), *stand(t + 0.5, t + 5.0, 0.5)])
    state, more = step(state, UserGone(t + 5.5))
    assert state.phase is Phase.CLOSING and not arm([*cmds, *more])
    state, cmds = step(state, ArmsReport(t + 6.0, "closed"))
    assert state.phase is Phase.EMBRACED


def test_nobody_there_while_closing_lowers_the_arms() -> None:
    """Last seen at 0.9 m, then nothing for longer than a stop takes: not at the chest."""
    state, t = closing()
    state, cmds = step(state, UserGone(t + OURS.stall_s + 0.1))
    assert [c.kind for c in arm(cmds)] == ["rest"] and state.phase is Phase.IDLE
    assert reasons(cmds) == ["user_gone"]


def test_a_user_lost_from_view_while_walking_in_inside_reach_is_still_closed_on() -> None:
    """A short visitor leaves the image about 0.9 m from the camera: lost while still coming
    closer inside reach, they are at the chest (someone walking off is seen retreating)."""
    state, t = closing()
    state, cmds = step(state, UserGone(t + 0.3))
    assert not arm(cmds) and state.phase is Phase.CLOSING


def test_someone_else_while_the_user_is_at_the_chest_changes_nothing() -> None:
    """The user out of view at the chest, vision attends a passer-by across the room: still
    the same hug, and the passer's walk is not read as the user's."""
    state, t = closing()
    state, _ = step(state, UserGone(t + 0.3))
    frames = [frame(t + 0.5 + 0.3 * i, 2.0 + 0.2 * i, track=PASSER) for i in range(6)]
    state, cmds = run(state, frames)
    assert not arm(cmds) and state.phase is Phase.CLOSING
    assert state.track_id == USER
    state, cmds = step(state, UserGone(t + 2.3))  # the passer gone too: the user is still here
    assert not arm(cmds) and state.phase is Phase.CLOSING
    state, cmds = step(state, frame(t + 2.5, 1.05, track=PASSER))
    assert not arm(cmds)  # a passer-by just inside reach behind the user (seen at 1.11 m)


def test_someone_stepping_between_the_user_and_the_robot_stops_the_embrace() -> None:
    state, t = closing()
    state, cmds = step(state, frame(t + 0.3, 0.75, track=PASSER))
    assert reasons(cmds) == ["user_changed"] and state.phase is Phase.INVITING


def test_vision_going_from_a_walking_in_user_to_a_passer_behind_them_changes_nothing() -> None:
    """A 1.35 m visitor last seen at 0.87 m, coming in; vision then attends a passer-by
    crossing 1.45 m away behind them, never reporting the visitor gone."""
    state, t = closing()
    frames = [frame(t + 0.2 + 0.2 * i, 1.45, track=PASSER) for i in range(8)]
    state, cmds = run(state, frames)
    assert not arm(cmds) and state.phase is Phase.CLOSING


def test_vision_switching_from_the_user_at_the_chest_to_someone_beyond_reach_changes_nothing() -> (
    None
):
    """Vision may go from the user, last seen at 0.63 m, straight to a passer-by behind them."""
    state, t = closing()
    state, _ = run(state, list(walk(t, 0.9, 0.63, 1.0)))
    frames = [frame(t + 0.5 + 0.3 * i, 1.45, track=PASSER) for i in range(10)]
    state, cmds = run(state, frames)
    assert not arm(cmds) and state.phase is Phase.CLOSING


def test_hands_on_the_back_end_the_checks_of_the_approach() -> None:
    """Contact while closing: the user is hugging, standing still or not."""
    state, t = closing()
    state, _ = step(state, ContactOn(t + 0.1, has_baseline=False))
    state, cmds = run(state, list(stand(t + 0.2, t + 4.0, 0.9)))
    assert state.phase is Phase.CLOSING and not arm(cmds)


def test_arms_that_closed_before_the_way_back_reached_them_are_released() -> None:
    state, t = closing()
    state, _ = run(state, list(stand(t, t + 3.0, 0.9)))
    assert state.phase is Phase.INVITING
    state, cmds = step(state, ArmsReport(t + 3.1, "closed"))
    assert [c.kind for c in arm(cmds)] == ["release"] and state.phase is Phase.RELEASING


def test_the_invitation_stays_open_after_a_back_off_and_the_user_can_still_come() -> None:
    state, t = closing()
    state, _ = run(state, list(stand(t, t + 3.0, 0.9)))
    state, cmds = run(state, list(walk(t + 3.3, 0.9, 0.5, 0.5)))
    assert state.phase is Phase.CLOSING and embrace_at(cmds)


def test_a_release_while_closing_is_still_immediate() -> None:
    """Nothing of the approach delays a release: a torque release, unusable chest data."""
    state, t = closing()
    state, _ = step(state, ContactOn(t + 0.1, has_baseline=False))
    state, cmds = step(state, ArmsReport(t + 0.2, "released", {"reason": "torque"}))
    assert [c.kind for c in arm(cmds)] == ["release"] and state.phase is Phase.IDLE
    state, t = closing()
    state, cmds = step(state, StaleInput(t + 0.1, "chest"))
    assert [c.kind for c in arm(cmds)] == ["release"] and state.phase is Phase.RELEASING


# ------------------------------------------------------------------------ several people


def test_a_change_of_attended_track_while_closing_stops_and_says_so() -> None:
    state, t = closing()
    state, cmds = step(state, frame(t + 0.3, 0.9, track=PASSER, height_m=1.85))
    assert [(c.kind, c.params) for c in arm(cmds)] == [("invite", {"reason": "user_changed"})]
    assert state.phase is Phase.INVITING and reasons(cmds) == ["user_changed"]
    v3, _ = closing(V3)
    v3, v3_cmds = step(v3, frame(t + 0.3, 0.9, track=PASSER, height_m=1.85))
    assert v3.phase is Phase.CLOSING and not arm(v3_cmds)


def test_heights_of_another_track_are_not_averaged_in() -> None:
    """A 1.85 m passer attended for four frames in front of a 1.65 m user, who then walks in:
    v3.0 embraced at 1.81 m (4 of the 5 heights the passer's)."""
    frames = [
        *stand(1.0, 2.0, 1.6, height_m=1.65),
        *(frame(2.3 + i / FPS, 1.0, track=PASSER, height_m=1.85) for i in range(4)),
        *walk(3.7, 1.6, 0.6, 1.0, height_m=1.65),
    ]
    _, cmds = run(start(OURS), frames)
    [embrace] = embrace_at(cmds)
    assert embrace.params["height_m"] == pytest.approx(1.65)
    _, v3_cmds = run(start(V3), frames)
    [v3_embrace] = embrace_at(v3_cmds)
    assert v3_embrace.params["height_m"] == pytest.approx((4 * 1.85 + 1.65) / 5)


def test_a_passer_crossing_in_front_cannot_trigger_the_embrace() -> None:
    """A passer at 1.0 m, new to the robot: their walk starts when attention reaches them,
    and walking sideways is no fall of their distance."""
    frames = [
        *stand(1.0, 2.0, 2.4),
        *(frame(2.3 + i / FPS, 1.0 - 0.02 * i, track=PASSER, height_m=1.85) for i in range(5)),
        *stand(4.0, 6.0, 2.4),
    ]
    state, cmds = run(start(OURS), frames)
    assert state.phase is Phase.INVITING and not embrace_at(cmds)


# ------------------------------------------------------------------------------ settings


def test_the_consent_settings_are_checked() -> None:
    for bad in ({"reach_m": 0.0}, {"approach_m": math.nan}, {"arrived_m": 1.2}, {"stall_s": -1}):
        with pytest.raises(ValueError):
            HugRules(**bad)  # type: ignore[arg-type]
    assert OURS.consent_rules and not V3.consent_rules
    assert OURS.arrived_m < OURS.reach_m


def test_the_consent_settings_reach_the_rules_and_paper_mode_turns_them_off() -> None:
    ours = hug_rules(BehaviorSettings(reach_m=1.3, approach_m=0.4, stall_s=2.0))
    assert (ours.reach_m, ours.approach_m, ours.stall_s, ours.consent_rules) == (
        1.3,
        0.4,
        2.0,
        True,
    )
    assert not hug_rules(BehaviorSettings(paper_mode=True)).consent_rules
