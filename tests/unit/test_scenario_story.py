"""The world's story played from scenario files, driven by a fake robot (pure, no bus)."""

from __future__ import annotations

import pytest

from sim.scenario import parse
from sim.world import Stage, Story, fit_script, timeline_script

pytestmark = pytest.mark.unit

INVITE = "Can I have a hug, please?"


def spec(visitor: str = "", others: str = "", name: str = "s") -> str:
    head = f'[scenario]\nname = "{name}"\nlimit_s = 60\n'
    return f"{head}[[visitor]]\nheight_m = 1.65\n{visitor}\n{others}"


def play(story: Story, until: float, invite_at: float | None = None, close_at_robot: bool = True):
    """Advance in 0.1 s steps; the fake robot invites once at ``invite_at`` and closes the arms
    once the visitor stands at it; returns the stages seen, in order."""
    seen: list[Stage] = []
    t = 0.0
    while t < until and not story.done:
        story.advance(t)
        if not seen or seen[-1] is not story.stage:
            seen.append(story.stage)
        if invite_at is not None and t >= invite_at:
            story.heard(t, INVITE)
            invite_at = None
        if close_at_robot and story.stage is Stage.AT_ROBOT:
            story.arm_event(t, "closed")
        if story.stage is Stage.HUGGING and story.guest and t > story.guest.wish_at:
            story.arm_event(t, "released", "contact_off")
        if not seen or seen[-1] is not story.stage:
            seen.append(story.stage)
        t = round(t + 0.1, 3)
    return seen


def test_an_ordinary_visitor_walks_their_path_is_invited_and_hugs() -> None:
    story = Story(scenarios=(parse(spec('hug = ["hold 3"]')),))
    seen = play(story, 120.0, invite_at=7.0)
    assert seen[:6] == [
        Stage.AWAY,
        Stage.ARRIVING,
        Stage.WAITING,
        Stage.APPROACHING,
        Stage.AT_ROBOT,
        Stage.HUGGING,
    ]
    assert story.done and story.scenes_done == 1 and story.hugs == 1
    assert story.guest is None


def test_a_visitor_who_is_never_invited_gives_up_and_the_scenario_ends() -> None:
    story = Story(scenarios=(parse(spec("give_up_s = 5")),))
    seen = play(story, 60.0)
    assert Stage.APPROACHING not in seen and story.done and story.hugs == 0
    assert any("gave up waiting" in line for line in story.log)


def test_walk_up_does_not_wait_for_the_invitation() -> None:
    walk = 'accept = "walk_up"\nwalk = { start = [0.0, 4.0], waypoints = [{ to = [0.0, 3.0] }] }'
    story = Story(scenarios=(parse(spec(walk)),))
    seen = play(story, 60.0)
    assert Stage.HUGGING in seen and story.hugs == 1


def test_one_step_is_not_a_yes() -> None:
    story = Story(scenarios=(parse(spec('accept = "step"\nstep_m = 0.2\ngive_up_s = 8')),))
    z_before: list[float] = []
    t = 0.0
    while t < 60 and not story.done:
        story.advance(t)
        if story.stage is Stage.WAITING and story.guest and not z_before:
            z_before.append(story.guest.visitor.position(t)[1])
            story.heard(t, INVITE)
        if story.stage is Stage.WAITING and story.guest and t > story.since + 5:
            z_after = story.guest.visitor.position(t)[1]
            assert abs(z_before[0] - z_after - 0.2) < 1e-6
        assert story.stage not in (Stage.APPROACHING, Stage.AT_ROBOT)
        t = round(t + 0.1, 3)
    assert story.done and story.hugs == 0


def test_walk_away_leaves_at_the_invitation() -> None:
    story = Story(scenarios=(parse(spec('accept = "walk_away"')),))
    seen = play(story, 60.0, invite_at=7.0)
    assert seen[:4] == [Stage.AWAY, Stage.ARRIVING, Stage.WAITING, Stage.LEAVING]
    assert story.done and story.hugs == 0


def test_hesitating_waits_before_walking_up() -> None:
    story = Story(scenarios=(parse(spec('accept = "hesitate"\nhesitate_s = 4')),))
    play(story, 7.0, invite_at=6.9)
    g = story.guest
    assert g is not None and story.stage is Stage.APPROACHING
    z_at_invite = g.visitor.position(7.0)[1]
    assert g.visitor.position(10.5)[1] == z_at_invite  # still standing 3.5 s on
    assert g.visitor.position(12.0)[1] < z_at_invite


def test_other_people_walk_in_view_from_their_visitors_entry() -> None:
    passer = (
        "[[person]]\nheight_m = 1.85\n"
        "walk = { start = [-3.0, 1.0], enter_s = 2.0, waypoints = [{ to = [3.0, 1.0] }] }"
    )
    story = Story(scenarios=(parse(spec(others=passer)),))
    story.advance(2.0)  # the first visitor's time
    assert story.stage is Stage.ARRIVING and len(story.others) == 1
    (walker,) = story.others
    assert walker.body.height_m == 1.85
    assert walker.path.waypoint_position(4.0) == (-3.0, 1.0)
    assert walker.path.waypoint_position(7.0) == (0.0, 1.0)


def test_scenarios_play_one_after_another_and_lean_back_ramps() -> None:
    lean = (
        'hug = ["hold 6"]\nend = "lean_back"\n'
        "lean_back = { after_s = 2.0, ramp_n_per_s = 100, max_n = 150 }"
    )
    story = Story(scenarios=(parse(spec(lean, name="a")), parse(spec(name="b"))))
    t, leans = 0.0, []
    while t < 200 and not story.done:
        story.advance(t)
        if story.stage is Stage.WAITING:
            story.heard(t, INVITE)
        if story.stage is Stage.AT_ROBOT:
            story.arm_event(t, "closed")
        if story.stage is Stage.HUGGING and story.guest:
            g = story.guest
            leans.append(story.lean_n(t))
            if t >= g.hug_started + 4.0 or (story.scene == 1 and t > g.wish_at):
                story.arm_event(t, "released", "torque")
        t = round(t + 0.1, 3)
    assert story.done and story.scenes_done == 2 and story.hugs == 2
    assert max(leans) == 150.0 and 0.0 in leans
    assert any("scenario 'b' begins" in line for line in story.log)


def test_fit_script_puts_the_hands_off_at_the_given_time() -> None:
    script = timeline_script((("hold", 3.0), ("rub", 5.0)))
    fitted = fit_script(script, 6.0)
    assert fitted.segments[-1].action.value == "idle"
    assert abs(sum(s.duration_s for s in fitted.segments[:-1]) - 6.0) < 1e-9
    longer = fit_script(script, 12.0)
    assert longer.segments[-2].action.value == "hold"


def test_without_scenarios_the_drawn_story_is_unchanged() -> None:
    story = Story(seed=3)
    story.advance(2.5)
    assert story.stage is Stage.ARRIVING and story.guest is not None
    assert story.guest.spec is None and not story.done


def test_every_shipped_scenario_plays_to_its_end_with_an_obliging_robot() -> None:
    from pathlib import Path

    from sim.scenario import load_all

    specs = load_all(Path(__file__).parents[2] / "scenarios")
    assert len(specs) >= 10
    story = Story(scenarios=specs)
    t = 0.0
    while t < 3600 and not story.done:
        story.advance(t)
        if story.stage is Stage.WAITING:
            story.heard(t, INVITE)
        if story.stage is Stage.AT_ROBOT:
            story.arm_event(t, "closed")
        if story.stage is Stage.HUGGING and story.guest and t > story.guest.wish_at + 0.5:
            story.arm_event(t, "released", "contact_off")
        t = round(t + 0.1, 3)
    assert story.done and story.scenes_done == len(specs)
    hugged = sum(s.expect.hugged is True for s in specs)
    assert story.hugs == hugged
