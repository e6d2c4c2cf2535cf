"""The simulated world's story, driven by hand: no bus, no processes."""

from __future__ import annotations

from sim.world import AT_ROBOT_M, LEAN_MAX_N, Stage, Story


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
