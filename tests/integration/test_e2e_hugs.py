"""End-to-end hugs: the whole simulated robot, one full hug per case, judged from the bus.

One ``huggiebot sim --quick`` (every service a real process on a real bus on 127.0.0.1, the
chest board on a pty, the JACO arms in MuJoCo) meets six visitors in turn, each doing one
known thing between holds (``--hug``, sim/touch/script.py ``one_gesture_script``): a hold, a
rub, a pat, a squeeze, a re-grip, and a hold that ends by leaning back (``--lean-back``). Each
test takes its visitor from approach to release: they are invited and embraced, and then what
the robot did is checked against the rules as it happened (``tests/helpers/e2e_rules.py``):
the 2.5 s ignore window after a discrete answer, the modal squeeze held until perception says
hold, a proactive answer only after 1.5 s of held contact and always after it, every gesture
felt while free answered at once; release by hands off (free, from the arm simulator's
contacts, within a bound of the wish) and by leaning back (torque release); a re-grip that
does not release. Eq. 3 draws: the rules are asked for what was drawn, never for a draw.

Perception may miss a visitor's gesture (it is a classifier): the test then says so in a
warning and checks every rule that still applies. Nothing is retried: a failure is a failure.
The seed is chosen for its scripts (sim/world.py plays the same visitors for the same seed):
seed 4's re-grip takes the hands off for 0.36 s, long enough for perception to say contact off
and shorter than the 0.5 s guard, as a re-grip is (the script draws 0.35-0.45 s), and its rub,
pat and squeeze last 2.5-3.3 s, long enough to be felt. The last test stops the launcher with
Ctrl-C and reads what it told: the event lines and the end summary (sim/narration.py) of the
same run.

The cases share one simulated robot, started once; the module takes about 175 s on a 2-core
machine, nearly all of it the visitors' own time (walking up, being held, leaving). It needs the
machine to itself: on an overloaded one vision falls behind the camera (a failure then names
vision's frame rate).
"""

from __future__ import annotations

import re
import time
import warnings
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

import pytest

from tests.helpers import e2e_rules as rules
from tests.helpers.e2e_hug import Hug, HugLog
from tests.helpers.procs import Proc, free_port, loopback_env, processes
from tests.helpers.sim_console import RELEASE, interrupt_and_read
from tests.helpers.sim_rig import KEYS

pytestmark = pytest.mark.robot

SEED = 4
VISITORS = ("hold", "rub", "pat", "squeeze", "regrip", "hold")
WAYS_OUT = ("never", "never", "never", "never", "never", "always")
FREE_BOUND_S = 3.0
"""Hands off or leaning back to free, on a loaded machine (the arms open in about 1.3 s here;
the target and the measured figures are in docs/arms.md)."""
CAMERA_HZ = 15.0  # sim/world_shell.py: the simulated depth camera's rate
FIRST_VISITOR_S = 120.0
"""Start-up (every service ready) and the first visitor's whole hug."""
NEXT_VISITOR_S = 75.0
"""One visitor from arrival to leaving is about 25 s; a closing may take up to 20 s."""


class Run:
    """The simulated robot and what the bus said, visitor by visitor."""

    def __init__(self, sim: Proc, log: HugLog, runs: Path) -> None:
        self.sim = sim
        self.log = log
        self.runs = runs
        self.hugs: dict[int, Hug] = {}
        self.started = time.monotonic()

    def visitor(self, number: int) -> Hug:
        """Visitor ``number``'s hug, once they have left; they must have been embraced."""
        if number not in self.hugs:
            waited = FIRST_VISITOR_S + NEXT_VISITOR_S * (number - 1)
            left = max(NEXT_VISITOR_S, waited - (time.monotonic() - self.started))
            self.hugs[number] = self.log.wait_over(number, left)
        hug = self.hugs[number]
        assert hug.embraced, f"visitor {number} was never embraced:\n{hug.story()}\n{_vision(hug)}"
        return hug


def _vision(hug: Hug) -> str:
    """What vision said while the visitor walked up (why an approach was not seen)."""
    seen = [u for u in hug.users if u.present]
    if not hug.users:
        return "vision said nothing"
    span = hug.users[-1].t - hug.users[0].t
    rate = (len(hug.users) - 1) / span if span > 0 else 0.0
    approaching = sum(u.approaching for u in seen)
    return (
        f"vision: {len(hug.users)} observations at {rate:.1f} Hz (the camera sends "
        f"{CAMERA_HZ:.0f}; fewer means vision fell behind), {len(seen)} with someone, "
        f"{approaching} approaching; distances "
        f"{[round(u.distance_m or 0, 2) for u in seen[:40]]}"
    )


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory, gesture_model: Path) -> Iterator[Run]:
    workdir = tmp_path_factory.mktemp("e2e-hugs")
    port = free_port()
    with processes(workdir, loopback_env(port)) as procs:
        sim = procs.huggiebot(
            "sim",
            "--quick",
            "--seed",
            str(SEED),
            "--model",
            str(gesture_model),
            "--no-face",
            "--summary-every",
            "5",
            "--hug",
            ",".join(VISITORS),
            "--lean-back",
            ",".join(WAYS_OUT),
            "--runs-dir",
            str(workdir / "runs"),
            name="sim",
        )
        log = HugLog(port, KEYS, sim.stderr)  # the sim's first visitor comes seconds later
        try:
            yield Run(sim, log, workdir / "runs")
        finally:
            log.close()


def _check(hug: Hug, broken: list[str]) -> None:
    assert not broken, f"visitor {hug.number}: " + "; ".join(broken) + f"\n{hug.story()}"


def _bout(hug: Hug, action: str) -> tuple[float, float]:
    """When the visitor's hands did ``action`` (truth), start and end."""
    for i, c in enumerate(hug.touches):
        if c.action == action:
            end = hug.touches[i + 1].since if i + 1 < len(hug.touches) else hug.end
            return c.since, end
    raise AssertionError(f"visitor {hug.number}'s hands never did {action}:\n{hug.story()}")


def _felt(hug: Hug, label: str, start: float, end: float) -> list[float]:
    """When perception said ``label`` during the bout (its window reaches 0.8 s back)."""
    return [e.t for e in hug.estimates if e.label == label and start <= e.t <= end + 0.8]


def _hands_off_release(hug: Hug) -> None:
    _check(
        hug,
        [
            *rules.no_release_before_hands_off(hug),
            *rules.held_until_wish(hug),
            *rules.freed_after_wish(hug, FREE_BOUND_S),
            *rules.released_by(hug, "command", asked="contact_off"),
        ],
    )


def _answered(hug: Hug, label: str, modes: tuple[str, ...]) -> None:
    """The visitor's ``label`` was felt and the robot answered it with a draw in one of
    ``modes``; or perception missed it, which is said, not hidden."""
    start, end = _bout(hug, label)
    felt = _felt(hug, label, start, end)
    if not felt:
        warnings.warn(
            f"perception never felt visitor {hug.number}'s {label} ({end - start:.1f} s of it): "
            "the answer to it cannot be checked, the other rules are",
            stacklevel=2,
        )
        return
    answers = [d for d in hug.decisions if d.trigger == label and d.mode in modes]
    answers = [d for d in answers if start <= d.t <= end + 0.8]
    if not answers:
        _check(hug, [f"{label} felt {len(felt)} times during the bout and never answered"])


# ------------------------------------------------------------------------------- the cases


def test_hold_is_answered_proactively_after_a_held_second_and_a_half(run: Run) -> None:
    hug = run.visitor(1)
    _check(hug, rules.every_rule(hug))
    assert [d for d in hug.decisions if d.mode == "proactive"], "a long hold, never answered"
    misread = {e.label for e in hug.estimates} - {"hold"}
    if misread:
        warnings.warn(f"perception felt {misread} in visitor 1's hold", stacklevel=1)
    else:
        others = [d for d in hug.decisions if d.mode != "proactive"]
        assert not others, f"answers to gestures nobody made: {others}"
    _hands_off_release(hug)


def test_rub_is_answered_then_ignored_for_two_and_a_half_seconds(run: Run) -> None:
    hug = run.visitor(2)
    _check(hug, rules.every_rule(hug))
    _answered(hug, "rub", ("discrete",))
    _hands_off_release(hug)


def test_pat_is_answered_then_ignored_for_two_and_a_half_seconds(run: Run) -> None:
    hug = run.visitor(3)
    _check(hug, rules.every_rule(hug))
    _answered(hug, "pat", ("discrete",))
    _hands_off_release(hug)


def test_squeeze_is_answered_modally_and_held_until_perception_says_hold(run: Run) -> None:
    hug = run.visitor(4)
    _check(hug, rules.every_rule(hug))
    _answered(hug, "squeeze", ("modal",))
    modal = [d for d in hug.decisions if d.mode == "modal"]
    if modal and modal[0].chosen == "squeeze":
        starts = [c for c in hug.commands if c.kind == "squeeze_start"]
        stops = [c for c in hug.commands if c.kind == "squeeze_stop"]
        assert starts and stops, f"modal squeeze drawn: start {starts}, stop {stops}"
        _, end = _bout(hug, "squeeze")
        assert stops[0].t >= end - rules.EPS_S, (
            f"the robot stopped squeezing {end - stops[0].t:.2f} s before the visitor did"
        )
    _hands_off_release(hug)


def test_regrip_does_not_release(run: Run) -> None:
    hug = run.visitor(5)
    _check(hug, rules.every_rule(hug))
    start, end = _bout(hug, "regrip")
    if end - start >= rules.REGRIP_GUARD_S:
        warnings.warn(
            f"visitor {hug.number}'s re-grip lasted {end - start:.2f} s, not shorter than the "
            f"{rules.REGRIP_GUARD_S} s guard: a release would be right",
            stacklevel=1,
        )
    offs = [c for c in hug.contacts if not c.on and start - 0.2 <= c.t <= end + 1.0]
    if not offs:
        warnings.warn(
            f"perception never said contact off during visitor {hug.number}'s re-grip: the guard "
            "was not put to the test",
            stacklevel=1,
        )
    _hands_off_release(hug)


def test_lean_back_is_released_by_torque(run: Run) -> None:
    hug = run.visitor(6)
    assert hug.leans_back, f"visitor {hug.number} was meant to lean back"
    _check(hug, rules.every_rule(hug))
    _check(
        hug,
        [
            *rules.held_until_wish(hug),
            *rules.freed_after_wish(hug, FREE_BOUND_S),
            *rules.released_by(hug, "torque"),
        ],
    )


# ---------------------------------------------------------------- the rules can fail at all


def test_the_rules_catch_a_robot_that_breaks_them(run: Run) -> None:
    """The checks above, on the real hugs with one thing changed: a robot that ignored
    nothing, one that stopped a squeeze on a squeeze, one proactive too early, one that let
    go during the re-grip. Each must be caught."""
    rub = run.visitor(2)
    first = next(d for d in rub.decisions if rules.opens_ignore_window(d))
    again = replace(first, t=first.t + 1.0, index=first.index + 100)
    eager = replace(rub, decisions=sorted([*rub.decisions, again], key=lambda d: d.t))
    assert rules.ignore_window(eager), "a decision 1 s after a discrete answer went unnoticed"

    hold = run.visitor(1)
    proactive = next(d for d in hold.decisions if d.mode == "proactive")
    hurried = replace(proactive, t=proactive.t - 0.8)
    early = replace(hold, decisions=[hurried if d is proactive else d for d in hold.decisions])
    assert rules.proactive_after_hold(early), "a proactive answer after 0.7 s went unnoticed"
    baseline = next(s for s in hold.states if s.state == "hugging")
    silent = replace(  # a robot that felt nothing but hold from the baseline on and never acted
        hold,
        decisions=[],
        states=[s for s in hold.states if s.t <= baseline.t],
        estimates=[replace(e, label="hold") for e in hold.estimates],
    )
    assert rules.proactive_comes(silent), "a hold never answered proactively went unnoticed"

    squeeze = run.visitor(4)
    stops = [c for c in squeeze.commands if c.kind == "squeeze_stop"]
    if stops:
        stop = stops[0]
        relabelled = [
            replace(e, label="squeeze") if abs(e.t - stop.t) < rules.SAME_EVENT_S else e
            for e in squeeze.estimates
        ]
        assert rules.modal_squeeze(replace(squeeze, estimates=relabelled)), (
            "a squeeze stopped without perception saying hold went unnoticed"
        )

    regrip = run.visitor(5)
    start, _ = _bout(regrip, "regrip")
    release = next(c for c in regrip.commands if c.kind == "release")
    hasty = replace(release, t=start + 0.2)
    let_go = replace(regrip, commands=[*regrip.commands, hasty])
    assert rules.no_release_before_hands_off(let_go), "a release during a re-grip went unnoticed"


# ------------------------------------------------------------- what the launcher told of it


def test_the_console_told_each_hug_and_the_summary_counts_them(run: Run) -> None:
    """After the six visitors: Ctrl-C, then the console's event lines and summary.json say
    what the bus said: each embrace, the true gestures next to what was felt, the answers, each
    release with its reason and its time, and the summary's counts of the same."""
    hugs = [run.visitor(n) for n in range(1, len(VISITORS) + 1)]
    out, summary = interrupt_and_read(run.sim, run.runs)
    for hug in hugs:
        assert re.search(rf"hug \d+: the arms closed around visitor {hug.number}\b", out), out
    for action in ("rub", "pat", "squeeze"):
        assert re.search(rf"hug \d+: truth {action}", out), out[-4000:]
    assert re.search(r"hug \d+: felt \w+ \(truth \w+", out), out[-4000:]
    assert re.search(r"hug \d+: robot answers \w+ with \w+ \(\w+, p \d\.\d\d\)", out), out[-4000:]
    releases = [m.groups() for m in RELEASE.finditer(out)]
    reasons = [r[1] for r in releases]
    assert reasons.count("contact_off") >= len(VISITORS) - 1, releases
    assert any("torque" in r[2] or r[1] == "torque" for r in releases), releases
    assert all(float(r[3]) <= FREE_BOUND_S for r in releases if r[4] == "after"), releases
    assert summary["hugs"] >= len(VISITORS) and summary["arms_closed"] >= len(VISITORS)
    assert summary["releases"]["contact_off"]["count"] == reasons.count("contact_off")
    for action in ("rub", "pat", "squeeze"):
        assert summary["detection"][action]["bouts"] >= 1, summary["detection"]
    assert summary["responses"]["chosen"], summary["responses"]
    assert re.search(r"== \d+ visitor\(s\), \d+ hug\(s\)", out)
