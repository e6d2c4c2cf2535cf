"""The arms' own gate: sender, age and novelty of every ArmCommand."""

from __future__ import annotations

import pytest

from common.messages import ArmCommandKind
from services.arms import admission, poses
from services.arms.admission import MEMORY, CommandGate
from services.arms.settings import ArmsSettings
from tests.helpers.fake_arms import FakeArms, Rig

pytestmark = pytest.mark.unit

NOW = 1_800_000_000.0


def gate(max_age_s: float = 2.0) -> CommandGate:
    return CommandGate.of(["behavior"], max_age_s)


def test_fresh_new_commands_from_behavior_are_taken() -> None:
    g = gate()
    assert g.check("behavior", 10, NOW - 0.1, "invite", NOW).take
    assert g.check("behavior", 11, NOW, "embrace", NOW).take


def test_a_replay_is_refused_as_a_duplicate_while_fresh_and_as_stale_after() -> None:
    g = gate()
    assert g.check("behavior", 10, NOW, "invite", NOW).take
    dup = g.check("behavior", 10, NOW, "invite", NOW + 0.5)
    assert not dup.take and "duplicate" in (dup.objection or "")
    late = g.check("behavior", 10, NOW, "invite", NOW + 30.0)
    assert not late.take and "stale" in (late.objection or "")
    assert g.check("behavior", 12, NOW + 30.0, "invite", NOW + 30.0).take


def test_stale_and_future_commands_are_refused_and_the_age_check_can_be_off() -> None:
    g = gate(max_age_s=2.0)
    stale = g.check("behavior", 1, NOW - 2.5, "embrace", NOW)
    future = g.check("behavior", 2, NOW + 2.5, "embrace", NOW)
    assert not stale.take and "stale" in (stale.objection or "")
    assert not future.take and "future" in (future.objection or "")
    off = gate(max_age_s=0.0)
    assert off.check("behavior", 1, NOW - 3600, "embrace", NOW).take
    assert not off.check("behavior", 1, NOW - 3600, "embrace", NOW).take, "still no duplicates"


def test_a_sender_not_allowed_is_refused() -> None:
    v = gate().check("perception", 1, NOW, "invite", NOW)
    assert not v.take and "may not command" in (v.objection or "")


def test_two_processes_sending_as_behavior_do_not_lock_each_other_out() -> None:
    """A restarted behavior beside the old one, or an operator's `bus pub`: numbers from
    another run are new numbers."""
    g = gate()
    old_run, new_run = int((NOW - 60) * 1e6), int(NOW * 1e6)
    assert g.check("behavior", new_run + 1, NOW, "invite", NOW).take
    assert g.check("behavior", old_run + 7, NOW, "rest", NOW).take
    assert g.check("behavior", new_run + 2, NOW, "invite", NOW).take


def test_memory_is_bounded_and_outlives_the_freshness_window() -> None:
    g = gate(max_age_s=2.0)
    assert g.check("behavior", 1, NOW, "invite", NOW).take
    assert not g.check("behavior", 1, NOW, "invite", NOW + 1.9).take  # still fresh: duplicate
    for n in range(MEMORY + 10):
        g.check("behavior", 100 + n, NOW + 5, "invite", NOW + 5)
    assert len(g._seen) <= MEMORY
    assert g.remember_s >= 2 * g.max_age_s, "a replay is stale before it is forgotten"


def test_release_and_estop_are_always_taken_but_the_objection_is_kept() -> None:
    """And the end of a held squeeze: whatever only loosens the hold."""
    g = gate()
    assert g.check("behavior", 10, NOW, "invite", NOW).take
    for kind in ("release", "estop", "squeeze_stop"):
        for sender, seq, t in (("behavior", 10, NOW), ("stranger", 20, NOW), ("behavior", 30, 0.0)):
            v = g.check(sender, seq, t, kind, NOW)
            assert v.take and v.objection, (kind, sender, seq, t)
    assert g._seen == {("behavior", 10)}, "an objected command is not remembered as taken"


def test_invite_while_closing_backs_out_to_the_invitation_but_not_once_closed() -> None:
    """A user who changes their mind before contact: behavior sends ``invite`` while the arms
    close; they open back to the hug request pose from where they are. Once closed around
    someone only a release (always taken) lets go."""
    rig = Rig()
    rig.send("invite", "i1")
    rig.run_until("invite_reached", 20)
    rig.send("embrace", "e1", height_m=1.7)
    for _ in range(400):  # the lifts go to the user's height first, then the arms close
        rig.step()
        if poses.closure_deg(fake(rig).angles) > 5.0:
            break
    assert rig.phase() == "closing" and poses.closure_deg(fake(rig).angles) > 2.0
    got = rig.send("invite", "i2")
    assert [e.kind for e in got] == ["accepted"] and rig.phase() == "inviting"
    reached = rig.run_until("invite_reached", 20)
    assert reached.command_id == "i2" and poses.is_open(fake(rig).angles)
    assert "closed" not in rig.kinds()
    rig.send("embrace", "e2", height_m=1.7)
    rig.run_until("closed", 30)
    refused = rig.send("invite", "i3")
    assert refused[0].kind == "refused" and "holding a person" in str(refused[0].detail["reason"])
    assert [e.kind for e in rig.send("release", "r1")][:2] == ["accepted", "released"]


def fake(rig: Rig) -> FakeArms:
    assert isinstance(rig.arms, FakeArms)
    return rig.arms


def test_a_reset_comes_only_on_the_operators_channel_which_carries_nothing_else() -> None:
    refusal = admission.channel_refusal  # looked up here, so the switch-off test reaches it
    assert refusal("reset", on_operator_channel=True) is None
    assert refusal("estop", on_operator_channel=True) is None
    assert "only on arms/operator" in str(refusal("reset", on_operator_channel=False))
    for kind in ArmCommandKind:
        if kind not in (ArmCommandKind.ESTOP, ArmCommandKind.RESET):
            assert refusal(kind, on_operator_channel=False) is None
            assert "carries only estop and reset" in str(refusal(kind, True))
    operators = CommandGate.of(ArmsSettings().operators, 2.0)
    assert operators.check("console", 1, NOW, "reset", NOW).take
    assert operators.check("operator", 1, NOW, "reset", NOW).take
    assert not operators.check("behavior", 2, NOW, "reset", NOW).take  # a reset is no loosening
    assert not operators.check("console", 1, NOW, "reset", NOW + 0.1).take  # a replay
