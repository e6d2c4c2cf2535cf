"""The arms' own gate: sender, age and sequence of every ArmCommand."""

from __future__ import annotations

from services.arms.admission import CommandGate

NOW = 1_800_000_000.0


def gate(max_age_s: float = 2.0) -> CommandGate:
    return CommandGate.of(["behavior"], max_age_s)


def test_a_fresh_growing_command_from_behavior_is_taken() -> None:
    g = gate()
    assert g.check("behavior", 10, NOW - 0.1, "invite", NOW).take
    assert g.check("behavior", 11, NOW, "embrace", NOW).take


def test_duplicates_and_replays_are_refused_with_their_reason() -> None:
    g = gate()
    assert g.check("behavior", 10, NOW, "invite", NOW).take
    dup = g.check("behavior", 10, NOW, "invite", NOW)
    old = g.check("behavior", 3, NOW, "invite", NOW)
    assert not dup.take and "duplicate" in (dup.objection or "")
    assert not old.take and "replayed" in (old.objection or "")
    assert g.check("behavior", 12, NOW, "invite", NOW).take  # the refusals moved nothing


def test_stale_and_future_commands_are_refused_and_the_age_check_can_be_off() -> None:
    g = gate(max_age_s=2.0)
    stale = g.check("behavior", 1, NOW - 2.5, "embrace", NOW)
    future = g.check("behavior", 2, NOW + 2.5, "embrace", NOW)
    assert not stale.take and "stale" in (stale.objection or "")
    assert not future.take and "future" in (future.objection or "")
    assert gate(max_age_s=0.0).check("behavior", 1, NOW - 3600, "embrace", NOW).take


def test_a_sender_not_allowed_is_refused() -> None:
    v = gate().check("perception", 1, NOW, "invite", NOW)
    assert not v.take and "may not command" in (v.objection or "")


def test_a_restarted_sender_goes_on_above_its_old_numbers() -> None:
    g = gate()
    first_run = int((NOW - 60) * 1e6)
    assert g.check("behavior", first_run + 500, NOW, "invite", NOW).take
    assert g.check("behavior", int(NOW * 1e6), NOW, "invite", NOW).take


def test_release_and_estop_are_always_taken_but_the_objection_is_kept() -> None:
    g = gate()
    assert g.check("behavior", 10, NOW, "invite", NOW).take
    for kind in ("release", "estop"):
        for sender, seq, t in (("behavior", 1, NOW), ("stranger", 20, NOW), ("behavior", 30, 0.0)):
            v = g.check(sender, seq, t, kind, NOW)
            assert v.take and v.objection, (kind, sender, seq, t)
    assert g.last_seq == {"behavior": 10}, "an objected command moves no sequence forward"
