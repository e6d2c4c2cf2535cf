"""The expected outcome of a scenario, held to made-up facts of a run: passes and failures."""

from __future__ import annotations

import pytest

from sim.scenario import parse
from sim.scenario.outcome import Embrace, Facts, Released, check

pytestmark = pytest.mark.unit

ORDINARY = """
[scenario]
name = "ordinary"
[[visitor]]
height_m = 1.65
[expect]
hugged = true
height_tol_m = 0.05
released_by = "hands_off"
release_within_s = 1.5
"""
PASSER = """
[scenario]
name = "passer"
[[visitor]]
height_m = 1.65
accept = "ignore"
[[person]]
height_m = 1.85
[expect]
embraced = false
"""


def hugged_facts(
    height_sent: float, reason: str = "contact_off", took: float | None = 1.2
) -> Facts:
    return Facts(
        visitors=1,
        hugged={1},
        embraces=[Embrace(10.0, height_sent, 1, "walking up", 1.65)],
        releases=[Released(reason, "behavior", took)],
        finished=True,
    )


def failed(verdict_checks: tuple) -> list[str]:  # type: ignore[type-arg]
    return [c.what for c in verdict_checks if not c.ok]


def test_an_ordinary_hug_passes_with_its_figures() -> None:
    verdict = check(parse(ORDINARY, "o.toml"), hugged_facts(1.67))
    assert verdict.passed, verdict.lines()
    assert verdict.figures["embraces"][0]["height_sent_m"] == 1.67
    assert verdict.lines()[0] == "scenario ordinary: PASS (o.toml)"


def test_a_hug_at_someone_elses_height_fails_on_height() -> None:
    verdict = check(parse(ORDINARY, "o.toml"), hugged_facts(1.79))
    assert not verdict.passed
    assert failed(verdict.checks) == ["embrace height"]
    assert "1.79 m sent for a 1.65 m visitor" in "\n".join(verdict.lines())


def test_the_wrong_release_or_a_slow_one_fails() -> None:
    spec = parse(ORDINARY, "o.toml")
    assert failed(check(spec, hugged_facts(1.65, reason="torque")).checks) == ["released by"]
    assert failed(check(spec, hugged_facts(1.65, took=2.4)).checks) == ["wish to free"]
    assert failed(check(spec, hugged_facts(1.65, took=None)).checks) == ["wish to free"]


def test_nobody_hugged_fails_hugged_and_height() -> None:
    facts = Facts(visitors=1, finished=True)
    verdict = check(parse(ORDINARY, "o.toml"), facts)
    assert failed(verdict.checks) == ["hugged", "embrace height", "released by", "wish to free"]


def test_an_embrace_released_before_it_closed_says_why() -> None:
    embrace = Embrace(10.0, 1.66, 1, "waiting for the arms", 1.65)
    facts = Facts(1, set(), [embrace], [], finished=True, behavior_releases=["stale:chest"])
    verdict = check(parse(ORDINARY, "o.toml"), facts)
    assert failed(verdict.checks) == ["hugged", "released by", "wish to free"]
    told = "\n".join(verdict.lines())
    assert "got hugged nobody (the behavior released: stale:chest)" in told
    assert verdict.figures["behavior_releases"] == ["stale:chest"]


def test_an_embrace_with_a_passer_in_view_is_of_the_wrong_person() -> None:
    spec = parse(PASSER, "p.toml")
    waiting = Embrace(8.0, 1.84, 1, "waiting for an invitation", 1.65)
    verdict = check(spec, Facts(visitors=1, embraces=[waiting], finished=True))
    assert failed(verdict.checks) == ["embraced", "embraces of wrong person"]
    assert verdict.figures["embraces_of_wrong_person"] == 1
    assert check(spec, Facts(visitors=1, finished=True)).passed


def test_an_embrace_with_nobody_coming_is_of_nobody() -> None:
    spec = parse(PASSER.replace("[[person]]\nheight_m = 1.85\n", ""), "s.toml")
    stepped = Embrace(8.0, 1.66, 1, "waiting for an invitation", 1.65)
    verdict = check(spec, Facts(visitors=1, embraces=[stepped], finished=True))
    assert failed(verdict.checks) == ["embraced", "embraces of nobody"]


def test_a_run_cut_short_fails() -> None:
    verdict = check(parse(PASSER, "p.toml"), Facts(visitors=1))
    assert failed(verdict.checks) == ["ran to its end"]
    assert verdict.to_dict()["passed"] is False


def test_the_narration_gathers_each_scenarios_facts_from_the_bus() -> None:
    from common.messages import ArmCommand, ArmEvent, BehaviorState, SimTruth
    from sim.narration import Narrator

    n = Narrator(start_t=1000.0)

    def truth(t: float, stage: str, scene: int, done: int = 0) -> SimTruth:
        fields = {
            "visitor": scene,
            "stage": stage,
            "hugs": 0,
            "scenario": f"s{scene}",
            "scene": scene,
            "scene_visitor": 1,
            "height_m": 1.65,
            "scenes_done": done,
        }
        return SimTruth(seq=int(t), t=t, label="visitor", fields=fields)

    n.hear(truth(1001.0, "walking up", 1))
    lines = n.hear(
        ArmCommand(
            seq=1, t=1002.0, sender="behavior", id="e1", kind="embrace", params={"height_m": 1.7}
        )
    )
    assert lines == ["    2.0 s  embrace sent at 1.70 m (s1 1, walking up, truly 1.65 m)"]
    n.hear(ArmEvent(seq=1, t=1003.0, kind="closed", command_id="e1", detail={}))
    n.hear(truth(1003.5, "hugging", 1))
    n.hear(BehaviorState(seq=2, t=1004.0, state="releasing", reason="contact_off"))
    n.hear(truth(1010.0, "waiting for an invitation", 2, done=1))
    facts = n.scenario_facts()
    assert facts[1].hugged == {1} and facts[1].finished
    assert facts[1].behavior_releases == ["contact_off"]
    assert [e.height_m for e in facts[1].embraces] == [1.7]
    assert not facts[2].hugged and not facts[2].finished and not facts[2].embraces
