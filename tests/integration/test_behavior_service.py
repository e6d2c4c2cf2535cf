"""A real ``huggiebot behavior`` process, with the test standing in for the other services:
what only the process shows (liveliness, signals, the wizard command, a bad file at start, the
heartbeat and the failure exit, a restart).

The test process holds the liveliness tokens of perception, vision and arms and publishes their
messages (``tests/helpers/behavior_world.py``): a vision stream at 10 Hz, a perception stream at
5 Hz while the chest is touched, ServiceStatus every 0.5 s for the services it is told to, and
single contact and arm events — then watches what the behavior publishes. Every wait is on a
condition, bounded: vision's messages arrive in the order they are sent, so a test that sends
one knows what the behavior has seen last.
"""

from __future__ import annotations

import itertools
import random
import signal
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TypeVar

import pytest

from common.keys import Keys
from common.messages import (
    ArmCommand,
    BehaviorDecision,
    BehaviorState,
    Heartbeat,
    Message,
    ServiceStatus,
    Speech,
)
from services.behavior import eq3
from tests.helpers.behavior_world import Neighbours, User
from tests.helpers.bus_probe import Probe
from tests.helpers.procs import Proc, Procs, wait_until

pytestmark = pytest.mark.service
KEYS = Keys("huggie")
SEED = 4  # decision 0 for a rub draws pat (u = 0.319): checked against Eq. 3 below
HEIGHTS = (1.62, 1.68, 1.72, 1.78, 1.75)  # any 5 in a row average 1.71; none is 1.71
PAPER = eq3.load_model()
M = TypeVar("M", bound=Message)


def first(items: list[M]) -> M | None:
    return items[0] if items else None


@dataclass
class Watch:
    """What the behavior publishes; ``forget()`` starts looking afresh (for a second hug)."""

    arms: Probe[ArmCommand]
    say: Probe[Speech]
    states: Probe[BehaviorState]
    decisions: Probe[BehaviorDecision]
    _from_arms: int = 0
    _from_states: int = 0

    def forget(self) -> None:
        self._from_arms = len(self.arms.snapshot())
        self._from_states = len(self.states.snapshot())

    def arrival(self, command: ArmCommand) -> float:
        """When ``command`` arrived here (time.time())."""
        got = self.arms.snapshot()
        return self.arms.arrivals[got.index(command)]

    def commands(self, kind: str | None = None) -> list[ArmCommand]:
        got = self.arms.snapshot()[self._from_arms :]
        return [c for c in got if kind in (None, c.kind)]

    def wait_command(self, kind: str, timeout: float = 5.0) -> ArmCommand:
        found = wait_until(lambda: first(self.commands(kind)), timeout)
        assert isinstance(found, ArmCommand)
        return found

    def wait_state(
        self, state: str, timeout: float = 5.0, reason: str | None = None
    ) -> BehaviorState:
        def found() -> BehaviorState | None:
            got = self.states.snapshot()[self._from_states :]
            return next((s for s in got if s.state == state and reason in (None, s.reason)), None)

        state = wait_until(found, timeout)
        assert isinstance(state, BehaviorState)
        return state


@pytest.fixture
def world(bus_port: int) -> Iterator[Neighbours]:
    w = Neighbours(bus_port, heights=HEIGHTS)
    yield w
    w.close()


@pytest.fixture
def watch(bus_port: int) -> Iterator[Watch]:
    with (
        Probe(bus_port, KEYS.arms_command, ArmCommand) as arms,
        Probe(bus_port, KEYS.behavior_say, Speech) as say,
        Probe(bus_port, KEYS.behavior_state, BehaviorState) as states,
        Probe(bus_port, KEYS.behavior_decision, BehaviorDecision) as decisions,
    ):
        yield Watch(arms, say, states, decisions)


def start_behavior(
    procs: Procs, *args: str, name: str = "behavior", env: dict[str, str] | None = None
) -> Proc:
    proc = procs.huggiebot("behavior", "--seed", str(SEED), *args, name=name, env=env)
    proc.wait_for_output("every needed service is alive", timeout=15)
    return proc


def invite(world: Neighbours, watch: Watch) -> None:
    """A (re)started behavior invites only once it has seen its space empty: the user is seen
    away, then close. Each sighting is one put, and one put can be lost on a busy machine:
    the pair is sent again until the invitation comes, for at most 8 s."""
    deadline = time.monotonic() + 8.0
    while True:
        world.user = User(present=False)
        world.see()
        world.user = User(present=True)
        world.see()
        try:
            watch.wait_command("invite", timeout=1.5)
            return
        except AssertionError:
            if time.monotonic() > deadline:
                raise


def approach(world: Neighbours, watch: Watch) -> ArmCommand:
    """A few height estimates while the robot waits, then the user walks in; the embrace."""
    for _ in HEIGHTS:
        world.see()
    world.user = User(present=True, approaching=True, distance_m=1.0)
    world.see()
    return watch.wait_command("embrace")


def hug(world: Neighbours, watch: Watch) -> ArmCommand:
    """Walk a user through invitation, approach and embrace up to the hug; the embrace."""
    invite(world, watch)
    embrace = approach(world, watch)
    world.send_arm_event("closed")
    watch.wait_state("embraced")
    world.label = "hold"
    world.send_contact(True)
    watch.wait_state("hugging")
    return embrace


def test_a_full_hug_from_invitation_to_release(
    procs: Procs, world: Neighbours, watch: Watch
) -> None:
    behavior = start_behavior(procs)
    embrace = hug(world, watch)
    [speech] = wait_until(watch.say.snapshot, 2)
    assert speech.text == "Can I have a hug, please?"
    behavior.wait_for_output(r"speech: Can I have a hug, please\?", 2)
    assert embrace.params["height_m"] == pytest.approx(sum(HEIGHTS) / len(HEIGHTS))

    world.label = "rub"
    decision = wait_until(lambda: first(watch.decisions.snapshot()), 5)
    expected = eq3.draw(PAPER, "rub", random.Random(f"{SEED}:0"))
    assert (decision.trigger, decision.mode, decision.index) == ("rub", "discrete", 0)
    assert decision.probabilities == pytest.approx(
        [expected.probabilities[g] for g in eq3.GESTURES]
    )
    assert decision.probabilities == pytest.approx((0.01, 0.30, 0.14, 0.55), abs=0.005)
    assert (decision.draw, decision.chosen) == (expected.u, expected.gesture)
    assert decision.chosen != "hold"
    gesture = watch.wait_command("gesture")
    assert gesture.params == {"gesture": decision.chosen}
    watch.wait_state("robot_gesture")

    world.label = None
    world.send_contact(False)
    release = watch.wait_command("release", timeout=3)
    assert release.params == {"reason": "contact_off"}
    world.send_arm_event("released", reason="command")
    watch.wait_state("idle")
    ids = [c.id for c in watch.commands()]
    assert len(ids) == len(set(ids))
    assert [c.kind for c in watch.commands()][:3] == ["invite", "embrace", "gesture"]

    behavior.signal(signal.SIGTERM)
    assert behavior.wait(timeout=5) == 0
    assert "Traceback" not in behavior.stderr()


def test_a_vanished_service_releases_into_a_fault(
    procs: Procs, world: Neighbours, watch: Watch
) -> None:
    behavior = start_behavior(procs)
    hug(world, watch)
    world.vanish("perception")
    release = watch.wait_command("release", timeout=3)
    assert release.params == {"reason": "service_lost:perception"}
    fault = watch.wait_state("fault", timeout=2)
    assert fault.reason == "service_lost:perception"
    behavior.wait_for_output("needed service perception is gone", 2)


def test_sigterm_during_a_hug_lets_go_then_exits_0(
    procs: Procs, world: Neighbours, watch: Watch
) -> None:
    behavior = start_behavior(procs)
    hug(world, watch)
    behavior.signal(signal.SIGTERM)
    assert watch.wait_command("release", timeout=2).params == {"reason": "behavior_stopping"}
    assert behavior.wait(timeout=5) == 0


def test_wizard_mode_answers_the_operator_not_the_draw(
    procs: Procs, world: Neighbours, watch: Watch
) -> None:
    behavior = start_behavior(procs, "--wizard")
    world.send_wizard("pat")  # nobody to hug yet
    behavior.wait_for_output("wizard request pat refused: not in a hug", 5)
    refused = procs.huggiebot("wizard", "--send", "squeeze", name="wizard-refused")
    assert refused.wait(timeout=15) == 1  # the answer comes back to the operator
    assert "squeeze refused: not in a hug (state" in refused.stderr()
    hug(world, watch)
    world.label = "rub"
    behavior.wait_for_output("gesture detected: rub", 3)

    # The rubs keep coming while the operator's request is on its way (the console takes a
    # while to start); had any been answered by a draw, its decision and gesture would have
    # been published before the operator's, on the same keys.
    wizard = procs.huggiebot("wizard", "--send", "rub", "--operator", "ana", name="wizard")
    assert wizard.wait(timeout=10) == 0, wizard.stderr()
    [decision] = wait_until(watch.decisions.snapshot, 2)
    assert (decision.mode, decision.chosen, decision.trigger) == ("wizard", "rub", "rub")
    [gesture] = wait_until(lambda: watch.commands("gesture"), 2)
    assert gesture.params == {"gesture": "rub"}
    assert decision.probabilities == (0.0, 1.0, 0.0, 0.0) and decision.draw == 0.0
    behavior.wait_for_output("wizard request rub from ana", 1)

    world.send_contact(False)  # the user lets go: the hug ends whatever the operator does
    assert watch.wait_command("release", timeout=3).params == {"reason": "contact_off"}


def test_a_bad_ratings_file_stops_the_service_at_start(procs: Procs, tmp_path: Path) -> None:
    bad = tmp_path / "ratings.json"
    bad.write_text('{"eta": 5, "ratings": {}}')
    behavior = procs.huggiebot("behavior", "--ratings", str(bad), name="behavior")
    assert behavior.wait(timeout=10) == 2
    assert f"{bad}: ratings: missing row for user action 'hold'" in behavior.stderr()


# ------------------------------------------------------------------------- the safe state
# The core's timers as the shell's Ticks run them (stale perception, a release nobody answers,
# an arm fault, a silent status, a closing that never ends) are tested on the shell in-process
# with a stepped clock: tests/unit/test_behavior_shell_mapping.py. Here, what needs the process.


def test_the_heartbeat_follows_the_core_and_stops_when_it_fails(
    procs: Procs, world: Neighbours, watch: Watch, bus_port: int
) -> None:
    """Heartbeats at most 10 Hz, counting the events handled. Then every handler raises
    (the runtime's fault injection): a critical one fails the service, whose safe action
    releases without the core; it exits 70 and the heartbeat stops."""
    with Probe(bus_port, KEYS.heartbeat("behavior"), Heartbeat) as beats:
        behavior = start_behavior(procs, env={"HUGGIEBOT_FAULT_INJECTION": "1"})
        hug(world, watch)
        wait_until(lambda: len(beats.snapshot()) >= 10, 5)
        got = beats.snapshot()
        assert {b.service for b in got} == {"behavior"}
        assert all(b.seq < c.seq and b.handled < c.handled for b, c in itertools.pairwise(got))
        gaps = [b.t - a.t for a, b in itertools.pairwise(got)]
        assert min(gaps) >= 0.09  # at most every 0.1 s (stamped by the wall clock)
        assert sum(gaps) / len(gaps) <= 0.2  # and following the 20 Hz Ticks

        behavior.signal(signal.SIGUSR1)
        release = watch.wait_command("release", timeout=3)
        assert release.params == {"reason": "behavior_failure"}
        assert behavior.wait(timeout=10) == 70
        behavior.wait_for_output(r"behavior failed .*sending release to the arms", 1)
        # Stamped by the same clock as the arrivals here: none was made after the failure.
        released = watch.arrival(release)
        assert all(b.t < released for b in beats.snapshot())


def test_a_restarted_behavior_does_not_invite_the_person_it_just_released(
    procs: Procs, world: Neighbours, watch: Watch, bus_port: int
) -> None:
    """The reproduced case: behavior killed mid-hug, restarted at once, the person still in
    its personal space (the arms still opening): no invitation until the space was empty."""
    first_behavior = start_behavior(procs)
    hug(world, watch)
    first_behavior.signal(signal.SIGKILL)
    first_behavior.wait(timeout=5)
    watch.forget()
    with Probe(bus_port, KEYS.status("behavior"), ServiceStatus) as statuses:
        start_behavior(procs, name="behavior2")
        # The new behavior's own count: it has heard the same person, close, many times.
        wait_until(lambda: any(s.received >= 20 for s in statuses.snapshot()), 5)
    assert not watch.commands("invite")
    invite(world, watch)
