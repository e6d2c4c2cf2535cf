"""Scenario files played in lockstep: the live run's story and verdicts, faster than real time.

``huggiebot sim --scenario`` plays scenario files (docs/scenarios.md) through every real
process in real time. ``play`` plays the same files against ``LockstepRobot``
(``sim/study/lockstep.py``): one process, one simulated clock, the services' own cores.

- The world is the live run's own story (``sim/world.py``'s ``Story``, as
  ``sim/world_shell.py`` drives it): it hears the robot's speech, the arms' events, the MuJoCo
  arms' contacts with the visitor and the robot being ready; it gives the chest the visitor's
  touch samples (on the chamber's resting pressure with the sensor's noise), the arms the
  visitor's torso and lean-back force, and the camera everyone in view, rendered as depth
  frames (``CameraSim``, its noise included) for vision's whole core.
- The verdicts are the live run's: what the robot did goes to ``sim/narration.py``'s
  ``Narrator`` as the messages the launcher would have heard on the bus (the world's truth,
  the arm commands and events, the behavior's states, perception's estimates and the
  decisions), and each scenario's facts go through ``sim/scenario/outcome.py``'s ``check``.

All scenarios play in one story on one robot, one after another, as the live run plays a
folder in one robot start. Seeded: the story's draws come from each file's seed, the robot's
(responses, camera noise, chest noise) from ``seed``. What differs from the live run: no bus
(a message reaches its listener the moment it is made), no process start-up, and the
behavior's response draws seeded rather than fresh.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from common.fields import Scalar
from common.messages import ArmEvent, DepthFrame, GestureEstimate, Message, SimTruth
from services.behavior import mapping
from services.behavior.settings import BehaviorSettings
from services.perception.classify import Classifier
from services.vision.settings import VisionSettings
from sim.arms.torso import Torso
from sim.camera.camera import CameraSim
from sim.camera.noise import NoiseModel
from sim.camera.scenario import Scenario
from sim.narration import Narrator
from sim.scenario.model import ScenarioSpec
from sim.scenario.outcome import Facts, Verdict, check
from sim.study.lockstep import CAMERA_HZ, LockstepRobot
from sim.study.session import CHEST_HZ, RESTING_PA, SENSOR_NOISE_PA
from sim.world import Story

OVERTIME_S = 60.0
"""Beyond a scenario's ``limit_s`` (a hug, its release, the way out, the gap to the next
one) before the run gives up on it: it then fails ``ran to its end``."""


@dataclass(frozen=True)
class ScenariosRun:
    verdicts: tuple[Verdict, ...]
    summary: dict[str, Any]
    """The narrator's end summary (``sim/narration.py``), as the live run's summary.json."""
    simulated_s: float
    lines: tuple[str, ...]
    """The narrator's event lines, stamped with simulated seconds."""
    story_log: tuple[str, ...]

    @property
    def passed(self) -> bool:
        return all(v.passed for v in self.verdicts)


@dataclass
class _Camera:
    """The story's people in a depth frame at any time."""

    story: Story
    sim: CameraSim

    def __call__(self, t: float) -> DepthFrame:
        guest = self.story.guest
        people = (guest.visitor.person(),) if guest else ()
        self.sim.scenario = Scenario("room", (*people, *self.story.others), math.inf)
        return self.sim.frame(t)


@dataclass
class _Bus:
    """Hands the lockstep's journal and the story's truth to the narrator as messages, in the
    order they were made, each once."""

    narrator: Narrator = field(default_factory=lambda: Narrator(start_t=0.0))
    lines: list[str] = field(default_factory=list)
    seen: dict[str, int] = field(default_factory=dict)
    seq: int = 0
    visitor: dict[str, Scalar] = field(default_factory=dict)

    def hear(self, m: Message) -> None:
        self.lines.extend(self.narrator.hear(m))

    def next_seq(self) -> int:
        self.seq += 1
        return self.seq

    def new(self, name: str, items: Sequence[Any]) -> Sequence[Any]:
        start = self.seen.get(name, 0)
        self.seen[name] = len(items)
        return items[start:]

    def robot(self, robot: LockstepRobot) -> None:
        j = robot.journal
        for s in self.new("states", j.states):
            self.hear(mapping.state_message(s, self.next_seq()))
        for c in self.new("commands", j.commands):
            self.hear(mapping.arm_command_message(c, self.next_seq(), "lockstep"))
        for e in self.new("arms", j.arms):
            self.hear(ArmEvent(self.next_seq(), e.t, e.command_id, e.kind, dict(e.detail)))
        for w in self.new("windows", j.windows):
            self.hear(
                GestureEstimate(self.next_seq(), w.t, 0, w.label, w.probabilities, 0.0, False)
            )
        for d in self.new("decisions", j.decisions):
            self.hear(mapping.decision_message(d, self.next_seq()))

    def world(self, t: float, story: Story, touching: int) -> None:
        for change in story.touch_changes(t):
            fields: dict[str, Scalar] = {
                "action": change.action,
                "contact": change.contact,
                "visitor": change.visitor,
                "hug": change.hug,
                "since": change.at,
            }
            self.hear(SimTruth(self.next_seq(), change.at, "touch", fields))
        visitor = visitor_truth(story)
        if visitor != self.visitor:
            self.visitor = visitor
            self.hear(SimTruth(self.next_seq(), t, "visitor", visitor))
        self.hear(SimTruth(self.next_seq(), t, "arms", {"touches": touching}))


def visitor_truth(story: Story) -> dict[str, Scalar]:
    """The story's ``visitor`` truth, the fields the narrator reads (``sim/world_shell.py``
    publishes them live), its times in story time."""
    guest = story.guest
    spec = story.scenarios[story.scene] if story.scene >= 0 else None
    wish = guest.wish_at if guest is not None else math.inf
    return {
        "visitor": guest.number if guest else 0,
        "stage": story.stage.value,
        "hugs": story.hugs,
        "leans_back": bool(guest and guest.leans_back),
        "wish_t": wish if math.isfinite(wish) else None,
        "scenario": spec.name if spec else "",
        "scene": story.scene + 1,
        "scene_visitor": guest.in_scene if guest else 0,
        "height_m": guest.body.height_m if guest else None,
        "scenes_done": story.scenes_done,
    }


def play(
    specs: Sequence[ScenarioSpec],
    classifier: Classifier,
    *,
    seed: int = 0,
    paper_mode: bool = False,
    on_verdict: Callable[[Verdict], None] | None = None,
) -> ScenariosRun:
    """Play ``specs`` one after another on one lockstep robot and check each (``paper_mode``:
    v3.0's rules in vision and behavior); ``on_verdict`` hears each verdict once it is final
    (its scenario over and the next one begun, or the run over)."""
    specs = tuple(specs)
    story = Story(seed=seed, scenarios=specs, wait_for_robot=True)
    camera = _Camera(
        story, CameraSim(Scenario("room", (), math.inf), CAMERA_HZ, NoiseModel(), seed)
    )
    robot = LockstepRobot(
        classifier,
        seed=seed,
        camera=camera,
        behavior=BehaviorSettings(seed=seed, paper_mode=paper_mode),
        vision=replace(VisionSettings(), paper_mode=paper_mode),
    )
    bus = _Bus()
    rng = np.random.default_rng([seed, 23])
    limit = sum(s.limit_s + OVERTIME_S for s in specs)
    verdicts: list[Verdict] = []

    def judge(upto: int) -> None:
        facts = bus.narrator.scenario_facts()
        while len(verdicts) < upto:
            verdict = check(specs[len(verdicts)], facts.get(len(verdicts) + 1, Facts()))
            verdicts.append(verdict)
            if on_verdict is not None:
                on_verdict(verdict)

    next_sample = 0.0
    heard = arm_seen = 0
    while not story.done and robot.now < limit:
        now = robot.now
        story.advance(now)
        while next_sample <= now + 1e-9:
            t = round(next_sample, 6)
            felt = story.touch_sample(t)
            noise = float(rng.normal(0.0, SENSOR_NOISE_PA))
            if felt is None:
                robot.chest(t, RESTING_PA + noise, int(rng.integers(3, 9)))
            else:
                robot.chest(t, RESTING_PA + felt[0] + noise, felt[1])
            next_sample += 1.0 / CHEST_HZ
        guest = story.guest
        if story.torso_present and guest is not None:
            height = float(np.clip(guest.body.height_m, 1.0, 2.3))
            robot.person(Torso(guest.girth_m, height), story.lean_n(now))
        else:
            robot.person(None)
        robot.step(None)
        j = robot.journal
        for said in j.speech[heard:]:
            story.heard(said.t, said.text)
        heard = len(j.speech)
        for e in j.arms[arm_seen:]:
            reason = e.detail.get("reason")
            story.arm_event(e.t, e.kind, reason if isinstance(reason, str) else "")
        arm_seen = len(j.arms)
        touching = len(robot.world.touches())
        story.touch(robot.now, touching > 0)
        if robot.ready:
            story.robot_up(robot.now)
        bus.robot(robot)
        bus.world(robot.now, story, touching)
        judge(story.scene)  # a scenario's facts are final once the narrator heard the next
    judge(len(specs))
    return ScenariosRun(
        tuple(verdicts),
        bus.narrator.summary(),
        robot.now,
        tuple(bus.lines),
        tuple(story.log),
    )
