"""A real ``huggiebot behavior`` process, with the test standing in for the other services.

The test process holds the liveliness tokens of perception, vision and arms and publishes their
messages: a vision stream at 10 Hz, a perception stream at 5 Hz while the chest is touched, and
single contact and arm events — then watches what the behavior publishes.
"""

from __future__ import annotations

import itertools
import random
import signal
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

import pytest
import zenoh

from common.bus import open_session
from common.config import BusSettings
from common.keys import Keys
from common.messages import (
    GESTURES,
    ArmCommand,
    ArmEvent,
    BehaviorDecision,
    BehaviorState,
    ContactEvent,
    GestureEstimate,
    Message,
    SensorStatus,
    Speech,
    UserObservation,
    WizardRequest,
)
from services.behavior import eq3
from tests.helpers.bus_probe import Probe
from tests.helpers.procs import Proc, Procs, wait_until

pytestmark = pytest.mark.integration
KEYS = Keys("huggie")
NEEDED = ("perception", "vision", "arms")
SEED = 4  # decision 0 for a rub draws pat (u = 0.319): checked against Eq. 3 below
HEIGHTS = (1.62, 1.68, 1.72, 1.78, 1.75)  # any 5 in a row average 1.71; none is 1.71
PAPER = eq3.load_model()
M = TypeVar("M", bound=Message)


@dataclass
class User:
    present: bool = False
    approaching: bool = False


class World:
    """Stands in for perception, vision and the arms on the bus."""

    def __init__(self, port: int) -> None:
        self.session = open_session(BusSettings(port=port))
        self.tokens = {n: self.session.liveliness().declare_token(KEYS.alive(n)) for n in NEEDED}
        self.pubs: dict[str, zenoh.Publisher] = {}
        self.seq = itertools.count(1)
        self.user = User()
        self.label: str | None = None
        self._heights = itertools.cycle(HEIGHTS)
        self._stop = threading.Event()
        self._threads = [
            threading.Thread(target=self._stream, args=(0.1, self._vision), daemon=True),
            threading.Thread(target=self._stream, args=(0.2, self._perception), daemon=True),
        ]
        for thread in self._threads:
            thread.start()

    def put(self, key: str, cls: Callable[..., Message], **fields: Any) -> None:
        if key not in self.pubs:
            self.pubs[key] = self.session.declare_publisher(key)
        msg = cls(seq=next(self.seq), t=time.time(), **fields)
        self.pubs[key].put(msg.encode())

    def contact(self, on: bool) -> None:
        baseline = 101_000.0 if on else None
        self.put(
            KEYS.perception_contact,
            ContactEvent,
            on=on,
            baseline_pa=baseline,
            baseline_mic=15.0 if on else None,
        )

    def arm_event(self, kind: str, **detail: Any) -> None:
        self.put(KEYS.arms_event, ArmEvent, command_id="", kind=kind, detail=detail)

    def wizard(self, action: str) -> None:
        self.put(KEYS.behavior_wizard, WizardRequest, action=action, operator="test")

    def vanish(self, name: str) -> None:
        self.tokens.pop(name).undeclare()

    def _vision(self) -> None:
        u = self.user
        self.put(
            KEYS.vision_user,
            UserObservation,
            present=u.present,
            track_id=1 if u.present else -1,
            distance_m=1.0 if u.present else None,
            height_m=next(self._heights) if u.present else None,
            speed_mps=0.4 if u.approaching else 0.0,
            approaching=u.approaching,
            in_personal_space=u.present,
            bbox=(500, 100, 200, 600) if u.present else (0, 0, 0, 0),
        )

    def _perception(self) -> None:
        label = self.label
        if label is None:
            return
        probs = tuple(0.7 if g == label else 0.1 for g in GESTURES)
        self.put(
            KEYS.perception_gesture,
            GestureEstimate,
            window_end_seq=next(self.seq),
            label=label,
            probabilities=probs,
            latency_ms=2.0,
            gap=False,
        )

    def _stream(self, period: float, fn: Any) -> None:
        while not self._stop.wait(period):
            fn()

    def close(self) -> None:
        self._stop.set()
        for thread in self._threads:
            thread.join(timeout=2)
        for token in self.tokens.values():
            token.undeclare()
        self.session.close()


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

    def commands(self, kind: str | None = None) -> list[ArmCommand]:
        got = self.arms.snapshot()[self._from_arms :]
        return [c for c in got if kind in (None, c.kind)]

    def wait_command(self, kind: str, timeout: float = 5.0) -> ArmCommand:
        found = wait_until(lambda: first(self.commands(kind)), timeout)
        assert isinstance(found, ArmCommand)
        return found

    def wait_state(self, state: str, timeout: float = 5.0) -> BehaviorState:
        def found() -> BehaviorState | None:
            got = self.states.snapshot()[self._from_states :]
            return next((s for s in got if s.state == state), None)

        state = wait_until(found, timeout)
        assert isinstance(state, BehaviorState)
        return state


@pytest.fixture
def world(bus_port: int) -> Iterator[World]:
    w = World(bus_port)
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


def start_behavior(procs: Procs, *args: str) -> Proc:
    proc = procs.huggiebot(
        "behavior", "--seed", str(SEED), "--speak", "log", *args, name="behavior"
    )
    proc.wait_for_output("every needed service is alive", timeout=15)
    return proc


def hug(world: World, watch: Watch) -> ArmCommand:
    """Walk a user through invitation, approach and embrace up to the hug; the embrace."""
    world.user = User(present=True)
    watch.wait_command("invite")
    time.sleep(0.6)  # a few height estimates while the robot waits
    world.user = User(present=True, approaching=True)
    embrace = watch.wait_command("embrace")
    world.arm_event("closed")
    watch.wait_state("embraced")
    world.label = "hold"
    world.contact(True)
    watch.wait_state("hugging")
    return embrace


def test_a_full_hug_from_invitation_to_release(procs: Procs, world: World, watch: Watch) -> None:
    behavior = start_behavior(procs)
    embrace = hug(world, watch)
    [speech] = wait_until(watch.say.snapshot, 2)
    assert speech.text == "Can I have a hug, please?"
    behavior.wait_for_output(r"speech \(speak=log\): Can I have a hug, please\?", 2)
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
    world.contact(False)
    release = watch.wait_command("release", timeout=3)
    assert release.params == {"reason": "contact_off"}
    world.arm_event("released", reason="command")
    watch.wait_state("idle")
    ids = [c.id for c in watch.commands()]
    assert len(ids) == len(set(ids))
    assert [c.kind for c in watch.commands()][:3] == ["invite", "embrace", "gesture"]

    behavior.signal(signal.SIGTERM)
    assert behavior.wait(timeout=5) == 0
    assert "Traceback" not in behavior.stderr()


def test_a_vanished_service_releases_into_a_fault(procs: Procs, world: World, watch: Watch) -> None:
    behavior = start_behavior(procs)
    hug(world, watch)
    world.vanish("perception")
    release = watch.wait_command("release", timeout=3)
    assert release.params == {"reason": "service_lost:perception"}
    fault = watch.wait_state("fault", timeout=2)
    assert fault.reason == "service_lost:perception"
    behavior.wait_for_output("needed service perception is gone", 2)


def test_sigterm_during_a_hug_lets_go_then_exits_0(
    procs: Procs, world: World, watch: Watch
) -> None:
    behavior = start_behavior(procs)
    hug(world, watch)
    behavior.signal(signal.SIGTERM)
    assert watch.wait_command("release", timeout=2).params == {"reason": "behavior_stopping"}
    assert behavior.wait(timeout=5) == 0


def test_silent_perception_and_a_bad_chest_each_release(
    procs: Procs, world: World, watch: Watch
) -> None:
    """Perception goes quiet mid-hug: the Ticks (message time advanced by the wall clock)
    release after stale_after_s. Then a second hug, ended by a low chest sample rate."""
    start_behavior(procs)
    hug(world, watch)
    world.label = None  # no more gesture estimates, and no contact-off either
    quiet = time.monotonic()
    assert watch.wait_command("release", timeout=3).params == {"reason": "stale:perception"}
    assert 0.7 <= time.monotonic() - quiet <= 2.0  # 1 s after the last estimate (5 Hz)
    world.arm_event("released", reason="command")
    watch.wait_state("idle")
    world.user = User(present=False)  # the user steps away, and comes back
    time.sleep(0.3)
    watch.forget()
    hug(world, watch)
    world.put(
        KEYS.chest_status,
        SensorStatus,
        port="/dev/ttyACM0",
        connected=True,
        rate_hz=22.0,
        rate_low=True,
        samples=900,
        parse_errors={},
    )
    assert watch.wait_command("release", timeout=3).params == {"reason": "stale:chest"}


def test_wizard_mode_answers_the_operator_not_the_draw(
    procs: Procs, world: World, watch: Watch
) -> None:
    behavior = start_behavior(procs, "--wizard")
    world.wizard("pat")  # nobody to hug yet
    behavior.wait_for_output("wizard request pat refused: not in a hug", 5)
    hug(world, watch)
    world.label = "rub"
    behavior.wait_for_output("gesture detected: rub", 3)
    time.sleep(0.5)
    assert not watch.decisions.snapshot() and not watch.commands("gesture")

    wizard = procs.huggiebot("wizard", "--send", "rub", "--operator", "ana", name="wizard")
    assert wizard.wait(timeout=10) == 0, wizard.stderr()
    gesture = watch.wait_command("gesture")
    assert gesture.params == {"gesture": "rub"}
    [decision] = wait_until(watch.decisions.snapshot, 2)
    assert (decision.mode, decision.chosen, decision.trigger) == ("wizard", "rub", "rub")
    assert decision.probabilities == (0.0, 1.0, 0.0, 0.0) and decision.draw == 0.0
    behavior.wait_for_output("wizard request rub from ana", 1)

    world.contact(False)  # the user lets go: the hug ends whatever the operator does
    assert watch.wait_command("release", timeout=3).params == {"reason": "contact_off"}


def test_a_bad_ratings_file_stops_the_service_at_start(procs: Procs, tmp_path: Path) -> None:
    bad = tmp_path / "ratings.json"
    bad.write_text('{"eta": 5, "ratings": {}}')
    behavior = procs.huggiebot("behavior", "--ratings", str(bad), name="behavior")
    assert behavior.wait(timeout=10) == 2
    assert f"{bad}: ratings: missing row for user action 'hold'" in behavior.stderr()
