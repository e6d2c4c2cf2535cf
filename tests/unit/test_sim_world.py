"""The simulated world's story, driven by hand: no bus, no processes."""

from __future__ import annotations

import numpy as np
import pytest

from sim.touch.labels import Action, Label
from sim.touch.person import sample_person
from sim.touch.script import ONE_GESTURE_CHOICES, one_gesture_script
from sim.world import AT_ROBOT_M, LEAN_MAX_N, TOUCH_HZ, Pace, Stage, Story

pytestmark = pytest.mark.unit


def run_until(story: Story, stage: Stage, t: float, limit: float, step: float = 0.1) -> float:
    while story.stage is not stage:
        assert t < limit, (story.stage, story.log)
        t += step
        story.advance(t)
    return t


def test_a_visitor_is_invited_walks_up_hugs_and_leaves() -> None:
    story = Story(seed=3)
    t = run_until(story, Stage.ARRIVING, 0.0, 10.0)
    story.heard(t, "Can I have a hug, please?")  # heard while still walking in
    t = run_until(story, Stage.APPROACHING, t, 30.0)
    t = run_until(story, Stage.AT_ROBOT, t, 40.0)
    assert story.torso_present
    assert story.guest is not None
    assert story.guest.visitor.position(t)[1] <= AT_ROBOT_M + 0.01
    assert story.touch_sample(t) is None  # hands only land once the arms have closed
    story.arm_event(t, "closed")
    assert story.stage is Stage.HUGGING and story.hugs == 1
    felt = [story.touch_sample(t + k / 45) for k in range(45 * 8)]
    assert any(f is not None and f[0] > 20 for f in felt)  # the hands raise the pressure
    story.arm_event(t + 9, "released", "command")
    assert story.stage is Stage.LEAVING
    assert not story.torso_present
    run_until(story, Stage.AWAY, t + 9, t + 40)


def test_nobody_invites_them_so_they_leave() -> None:
    story = Story(seed=0)
    t = run_until(story, Stage.WAITING, 0.0, 20.0)
    run_until(story, Stage.LEAVING, t, t + 60.0)
    assert "nobody invited them" in story.log[-1]


def test_a_leaner_pushes_back_harder_and_harder_until_released() -> None:
    for seed in range(40):
        story = Story(seed=seed)
        t = run_until(story, Stage.ARRIVING, 0.0, 10.0)
        assert story.guest is not None
        if story.guest.leans_back:
            break
    else:
        raise AssertionError("no leaner among 40 visitors")
    story.heard(t, "Can I have a hug, please?")
    t = run_until(story, Stage.AT_ROBOT, t, 40.0)
    story.arm_event(t, "closed")
    g = story.guest
    assert g is not None and g.hug is not None
    assert story.lean_n(t) == 0.0
    assert story.lean_n(g.lean_at + 0.5) > 0
    assert story.lean_n(g.lean_at + 10) == LEAN_MAX_N
    story.arm_event(g.lean_at + 1, "released", "torque")
    assert "torque" in story.log[-1]
    assert story.lean_n(g.lean_at + 2) == 0.0


def hugging(seed: int) -> tuple[Story, float]:
    """A story whose first visitor has just been embraced (at the returned time)."""
    story = Story(seed=seed)
    t = run_until(story, Stage.ARRIVING, 0.0, 10.0)
    story.heard(t, "Can I have a hug, please?")
    t = run_until(story, Stage.AT_ROBOT, t, 40.0)
    story.arm_event(t, "closed")
    return story, t


def test_the_touch_truth_names_what_every_played_sample_really_is() -> None:
    """Followed at twice the board rate, the truth's action and contact are those of the
    sample the chest plays at that moment, for every sample; each change falls on a sample."""
    story, start = hugging(seed=3)
    g = story.guest
    assert g is not None and g.hug is not None
    assert story.touch_changes(start - 1.0) == []  # before the arms closed: nothing new
    changes = []
    for k in range(int((len(g.hug.t) / TOUCH_HZ + 1.0) * 90)):
        now = start + k / 90 + 0.003
        changes += story.touch_changes(now)
        truth = story.touch_now
        i = int((now - g.hug_started) * TOUCH_HZ)
        if i < len(g.hug.t):
            assert Action(truth.action).label == Label(int(g.hug.label[i])), (k, truth)
            assert truth.contact == bool(g.hug.contact[i]), (k, truth)
        else:
            assert truth.action == "idle" and not truth.contact
        assert (truth.visitor, truth.hug) == (1, 1)
    times = [c.at for c in changes]
    assert times == sorted(times) and len(set(times)) == len(times)
    assert all(
        abs((c.at - start) * TOUCH_HZ - round((c.at - start) * TOUCH_HZ)) < 1e-6 for c in changes
    )
    actions = {c.action for c in changes}
    assert {"hold", "idle"} <= actions and actions & {"rub", "pat", "squeeze"}, actions
    assert changes[-1].action == "idle"


def test_the_touch_truth_ends_when_the_visitor_leaves_mid_hug() -> None:
    story, start = hugging(seed=3)
    story.touch_changes(start + 5.0)
    assert story.touch_now.contact
    story.arm_event(start + 5.5, "released", "command")  # they leave at once
    assert story.stage is Stage.LEAVING
    changes = story.touch_changes(start + 60.0)
    assert [(c.at, c.action, c.contact) for c in changes][-1:] == [(start + 5.5, "idle", False)]
    assert all(c.at <= start + 5.5 for c in changes)
    assert story.touch_sample(start + 6.0) is None  # and the chest agrees: nothing played


def _hugged(pace: Pace, seed: int = 5) -> Story:
    story = Story(seed=seed, pace=pace)
    t = run_until(story, Stage.ARRIVING, 0.0, 10.0)
    story.heard(t, "Can I have a hug, please?")
    t = run_until(story, Stage.AT_ROBOT, t, 60.0)
    story.arm_event(t, "closed")
    assert story.stage is Stage.HUGGING
    return story


@pytest.mark.parametrize("what", ONE_GESTURE_CHOICES)
def test_a_one_gesture_hug_holds_its_baseline_then_does_that_one_thing(what: str) -> None:
    script = one_gesture_script(
        sample_person(np.random.default_rng(1)), what, np.random.default_rng(2)
    )
    actions = [seg.action.value for seg in script.segments]
    assert actions[0] == "idle" and actions[-1] == "idle"
    assert actions[1] == "hold" and script.segments[1].duration_s >= 3.4  # the 150-sample baseline
    expected = {"hold": ["hold"], "regrip": ["hold", "regrip", "hold"]}.get(
        what, ["hold", what, "hold"]
    )
    assert actions[1:-1] == expected
    assert script.segments[-2].duration_s >= 3.5  # room for the proactive answer after 1.5 s


def test_every_visitor_hugs_the_chosen_way_and_leans_back_as_told() -> None:
    for lean in ("always", "never"):
        story = _hugged(Pace.quick(hug=("squeeze",), lean_back=(lean,)))
        assert story.guest is not None and story.guest.hug is not None
        assert any(seg.action is Action.SQUEEZE for seg in story.guest.hug.segments)
        assert story.guest.leans_back is (lean == "always")
        assert (story.guest.lean_at < float("inf")) is (lean == "always")
    plain = _hugged(Pace.quick())
    chosen = _hugged(Pace.quick(hug=("rub",), lean_back=("never",)))
    assert plain.guest is not None and chosen.guest is not None
    assert plain.guest.body == chosen.guest.body  # the same seed meets the same people


def test_an_unknown_hug_or_lean_back_is_refused_with_the_choices() -> None:
    with pytest.raises(ValueError, match="regrip"):
        Pace(hug=("rub", "tickle"))
    with pytest.raises(ValueError, match="sometimes"):
        Pace(lean_back=("maybe",))


def test_the_visitors_take_the_hugs_and_the_ways_out_in_turn() -> None:
    pace = Pace.quick(hug=("rub", "regrip"), lean_back=("never", "always"))
    rng = np.random.default_rng(0)
    person = sample_person(rng)
    assert [seg.action for seg in pace.script(1, person, rng).segments][2] is Action.RUB
    assert [seg.action for seg in pace.script(2, person, rng).segments][2] is Action.REGRIP
    assert [seg.action for seg in pace.script(3, person, rng).segments][2] is Action.RUB
    assert [pace.leans_back(n, rng) for n in (1, 2, 3, 4)] == [False, True, False, True]


def test_alone_the_visitor_hugs_the_chest_on_their_own_and_leaves_when_done() -> None:
    """--only-chest: nobody invites and no arm closes, yet the chest is hugged."""
    story = Story(seed=3, pace=Pace.quick(hug=("rub",)), alone=True)
    t = run_until(story, Stage.HUGGING, 0.0, 40.0)
    assert story.hugs == 1 and not story.invited
    g = story.guest
    assert g is not None and g.hug is not None and not g.leans_back
    assert "hands on the chest" in story.log[-1]
    changes = []
    while story.stage is Stage.HUGGING:
        assert story.touch_sample(t) is not None or t >= g.hands_off_at
        changes += story.touch_changes(t)
        t += 1 / TOUCH_HZ
        story.advance(t)
    assert "the hug is over" in story.log[-1]
    assert t >= g.hug_started + len(g.hug.t) / TOUCH_HZ
    assert [c.action for c in changes] == ["idle", "hold", "rub", "hold", "idle"]
    run_until(story, Stage.AWAY, t, t + 30.0)
    run_until(story, Stage.HUGGING, t, t + 60.0)  # and the next one comes
    assert story.hugs == 2


def test_alone_nobody_leans_back_but_the_same_people_come() -> None:
    with_robot = Story(seed=4, pace=Pace.quick(lean_back=("always",)))
    alone = Story(seed=4, pace=Pace.quick(lean_back=("always",)), alone=True)
    for story in (with_robot, alone):
        run_until(story, Stage.ARRIVING, 0.0, 10.0)
    assert with_robot.guest is not None and alone.guest is not None
    assert with_robot.guest.leans_back and not alone.guest.leans_back
    assert with_robot.guest.body == alone.guest.body


def test_the_first_visitor_comes_only_once_the_robot_is_up() -> None:
    """A behavior that starts with someone already in front of it waits for them to leave, so
    the world sends nobody before the robot says it is ready."""
    story = Story(seed=0, wait_for_robot=True)
    for k in range(300):
        story.advance(k * 0.1)
    assert story.stage is Stage.AWAY and story.visitors == 0
    story.robot_up(30.0)
    story.robot_up(31.0)  # said again every status period: once is what counts
    story.advance(31.9)
    assert story.visitors == 0
    run_until(story, Stage.ARRIVING, 31.9, 32.5)
    assert story.visitors == 1
