"""The consent sweep's trial: rendered frames through the whole vision core, behavior's rules,
the arms in MuJoCo (sim/study/approach.py)."""

from __future__ import annotations

import pytest

from sim.study.approach import ApproachCase, run_approach

pytestmark = pytest.mark.robot  # the whole robot in lockstep, on rendered depth frames


@pytest.mark.parametrize("paper_mode", [False, True])
def test_a_visitor_who_walks_up_is_embraced_as_themselves_at_their_height(
    paper_mode: bool,
) -> None:
    r = run_approach(ApproachCase(1.70, 0.0, 1.0, 0), paper_mode=paper_mode)
    assert r.invited_at is not None and r.walk_start is not None
    assert r.embraces == 1 and r.embraced_whom == "visitor"
    assert r.height_error_m is not None and abs(r.height_error_m) < 0.08
    assert r.closed_at is not None and r.closed_on_visitor
    assert r.accept_to_closed_s is not None and r.accept_to_closed_s > 0


def test_a_step_and_stop_is_not_consent_with_our_rules_but_was_in_v3() -> None:
    case = ApproachCase(1.70, 0.0, 1.0, 0, answer="step_and_stop")
    assert run_approach(case).embrace_at is None
    assert run_approach(case, paper_mode=True).embrace_at is not None
