"""One participant's session with the lockstep robot: their hugs, one after the other.

For each hug plan the participant stands just outside the robot's personal space, steps to
2.5 m in front of it (the paper's start), waits for the invitation, walks up after a human
reaction time, stands in the arms (the arm simulator gets their torso), waits for the arms to
close, then hugs by the plan's script (the touch model's samples on the chamber's resting
pressure with the sensor's noise, as ``huggiebot sim`` plays them), lets go when the script's
hands leave or leans back against the arms, steps out once the arms let go of them, and
walks back out. A scripted operator (Wizard-of-Oz hugs) sends the plan's response at the
plan's times.

The session keeps the chest stream with its per-sample truth, the touch truth as changes, and
one ``HugOutcome`` per hug: when it closed, when the person wanted out (``wish_at``: hands
off or leaning back, whichever first) and when no arm touched them any more (``free_at``).
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from common.corpus_export import Touch
from services.behavior import core
from sim.arms.torso import Torso
from sim.study.lockstep import LockstepRobot, Sight
from sim.study.people import LEAN_AT, HugPlan, Participant
from sim.touch.labels import Label
from sim.touch.model import HugTrace, simulate_hug

RESTING_PA = 100_800.0
"""The untouched chamber: room pressure plus its inflation (as sim/world_shell.py). A hug's
samples are played as their rise over the trace's own untouched chamber (``rest_pa``, before
sensor noise), so a hug cut short (the participant steps out) falls back to this value."""
SENSOR_NOISE_PA = 3.2
CHEST_HZ = 45.0
OUTSIDE_M = 3.2
"""Where a participant waits between hugs: outside the personal space (2.6 m + 0.15 m)."""
START_M = 2.5
AT_ROBOT_M = 0.45
WALK_MPS = 1.0
STEP_IN_M = 0.05
REACTION_S = (0.5, 1.5)
BETWEEN_HUGS_S = (1.0, 3.0)
GIVE_UP_INVITE_S = 40.0
GIVE_UP_CLOSE_S = 20.0
GIVE_UP_RELEASE_S = 20.0
"""After the script's end, how long a participant waits for the arms to open."""
LEAN_RAMP_N_PER_S = 200.0
LEAN_MAX_N = 400.0
HEIGHT_NOISE_M = 0.03
"""One camera height estimate's error (Eq. 1 on one frame; the behavior averages five)."""
NAMES = tuple(lab.text for lab in Label)


class Stage(enum.Enum):
    OUTSIDE = "outside"
    TO_START = "walking to the start"
    WAITING = "waiting for the invitation"
    WALKING_UP = "walking up"
    AT_ROBOT = "waiting for the arms"
    HUGGING = "hugging"
    LEAVING = "leaving"
    DONE = "done"


@dataclass
class HugOutcome:
    number: int
    plan: HugPlan
    started_at: float = 0.0
    invited_at: float | None = None
    closed_at: float | None = None
    trace: HugTrace | None = None
    hands_off_at: float | None = None
    lean_at: float | None = None
    released_at: float | None = None
    """The arms said they let go (``released``)."""
    free_at: float | None = None
    left_at: float | None = None
    outcome: str = "not started"

    @property
    def wish_at(self) -> float | None:
        wishes = [t for t in (self.hands_off_at, self.lean_at) if t is not None]
        return min(wishes) if wishes else None


@dataclass
class ChestLog:
    t: list[float] = field(default_factory=list)
    pressure_pa: list[float] = field(default_factory=list)
    mic: list[int] = field(default_factory=list)
    truth: list[str] = field(default_factory=list)
    hug: list[int] = field(default_factory=list)


@dataclass
class Session:
    participant: Participant
    robot: LockstepRobot
    outcomes: list[HugOutcome]
    chest: ChestLog
    touches: list[Touch]
    """The touch truth as changes (``common.corpus_export.Touch``, visitor = 1)."""


@dataclass
class _Walker:
    """Where the participant is: a straight walk from (t0, z0) to (t1, z1)."""

    t0: float = 0.0
    z0: float = OUTSIDE_M
    t1: float = 0.0
    z1: float = OUTSIDE_M

    def z(self, t: float) -> float:
        if t <= self.t0:
            return self.z0
        if t >= self.t1:
            return self.z1
        return self.z0 + (self.z1 - self.z0) * (t - self.t0) / (self.t1 - self.t0)

    def go(self, start: float, z: float, speed: float) -> float:
        """Stand still until ``start``, then walk to ``z``; returns the arrival time."""
        here = self.z(start)
        self.t0, self.z0, self.z1 = start, here, z
        self.t1 = start + max(abs(z - here) / speed, 1e-3)
        return self.t1


class SessionRun:
    """Plays one participant's plans against ``robot``; ``run`` returns the Session."""

    def __init__(
        self,
        participant: Participant,
        plans: list[HugPlan],
        robot: LockstepRobot,
        seed: int,
        index: int,
        on_hug: Callable[[HugOutcome], None] | None = None,
    ) -> None:
        self.p = participant
        self.plans = plans
        self.robot = robot
        self.rng = np.random.default_rng([seed, 31, index])
        self.on_hug = on_hug
        self.walker = _Walker(robot.now, OUTSIDE_M, robot.now, OUTSIDE_M)
        self.speed = WALK_MPS * float(self.rng.uniform(0.8, 1.1))
        self.stage = Stage.OUTSIDE
        self.since = robot.now
        self.pause_until = robot.now + 2.0
        self.outcomes: list[HugOutcome] = []
        self.chest = ChestLog()
        self.touches: list[Touch] = [Touch(robot.now, "idle", False, 1, 0)]
        self.next_sample = robot.now
        self.heard = 0
        self.arm_seen = 0
        self.let_go = False
        self.lean_n = 0.0
        self.operator: list[float] = []
        self.cut_at: float | None = None
        self.torso = Torso(participant.girth_m, participant.height_m)
        self.planned_touch: list[Touch] = []

    @property
    def current(self) -> HugOutcome:
        return self.outcomes[-1]

    def run(self) -> Session:
        limit = self.robot.now + 400.0 * max(len(self.plans), 1)
        while self.stage is not Stage.DONE and self.robot.now < limit:
            self._chest_until(self.robot.now)
            self._operate()
            self.robot.step(self._sight())
            self._react()
        return Session(self.p, self.robot, self.outcomes, self.chest, self.touches)

    # ------------------------------------------------------------------------------ world
    def _sight(self) -> Sight:
        now = self.robot.now
        noise = float(self.rng.normal(0.0, HEIGHT_NOISE_M))
        return Sight(0.0, self.walker.z(now), self.p.height_m + noise)

    def _chest_until(self, now: float) -> None:
        while self.next_sample <= now + 1e-9:
            t = round(self.next_sample, 6)
            pressure, mic, truth = self._felt(t)
            self.robot.chest(t, pressure, mic)
            log = self.chest
            log.t.append(t)
            log.pressure_pa.append(pressure)
            log.mic.append(mic)
            log.truth.append(truth)
            log.hug.append(len(self.outcomes) if truth != "none" else 0)
            self.next_sample += 1.0 / CHEST_HZ
            while self.planned_touch and self.planned_touch[0].since <= t:
                self._touch(self.planned_touch.pop(0))

    def _felt(self, t: float) -> tuple[float, int, str]:
        noise = float(self.rng.normal(0.0, SENSOR_NOISE_PA))
        hug = self.current if self.outcomes else None
        trace = hug.trace if hug is not None else None
        if self.stage is Stage.HUGGING and hug is not None and trace is not None:
            i = math.floor((t - (hug.closed_at or 0.0)) * CHEST_HZ + 1e-6)
            cut = self.cut_at is not None and t >= self.cut_at
            if 0 <= i < len(trace) and not cut:
                rise = float(trace.pressure_pa[i] - trace.rest_pa)
                return RESTING_PA + rise + noise, int(trace.mic[i]), NAMES[int(trace.label[i])]
        return RESTING_PA + noise, int(self.rng.integers(3, 9)), "none"

    def _touch(self, touch: Touch) -> None:
        if self.touches[-1].state != touch.state:
            self.touches.append(touch)

    def _operate(self) -> None:
        now = self.robot.now
        while self.operator and self.operator[0] <= now:
            self.operator.pop(0)
            self.robot.operator(_wizard_action(self.current.plan.response))

    # ---------------------------------------------------------------------------- stages
    def _to(self, stage: Stage) -> None:
        self.stage = stage
        self.since = self.robot.now

    def _react(self) -> None:
        now = self.robot.now
        j = self.robot.journal
        said = j.speech[self.heard :]
        self.heard = len(j.speech)
        invited = any("hug" in s.text.lower() for s in said)
        events = j.arms[self.arm_seen :]
        self.arm_seen = len(j.arms)
        kinds = {e.kind for e in events}
        if self.stage is Stage.OUTSIDE:
            self._outside(now)
        elif self.stage is Stage.TO_START:
            if invited:
                self.current.invited_at = now
            if now >= self.walker.t1:
                self._to(Stage.WAITING)
        elif self.stage is Stage.WAITING:
            self._waiting(now, invited)
        elif self.stage is Stage.WALKING_UP:
            self._step_in(now)
        elif self.stage is Stage.AT_ROBOT:
            if "closed" in kinds:
                self._hug(now)
            elif now - self.since > GIVE_UP_CLOSE_S:
                self._leave(now, "the arms never closed")
        elif self.stage is Stage.HUGGING:
            self._hugging(now, kinds)
        elif self.stage is Stage.LEAVING and now >= self.walker.t1:
            self.current.left_at = now
            if self.on_hug is not None:
                self.on_hug(self.current)
            self.pause_until = now + float(self.rng.uniform(*BETWEEN_HUGS_S))
            self._to(Stage.OUTSIDE)

    def _outside(self, now: float) -> None:
        if now < self.pause_until:
            return
        if len(self.outcomes) == len(self.plans):
            self._to(Stage.DONE)
            return
        plan = self.plans[len(self.outcomes)]
        self.outcomes.append(HugOutcome(len(self.outcomes) + 1, plan, started_at=now))
        self.walker.go(now, START_M, self.speed)
        self._to(Stage.TO_START)

    def _waiting(self, now: float, invited: bool) -> None:
        hug = self.current
        if invited and hug.invited_at is None:
            hug.invited_at = now
        if hug.invited_at is not None:
            reaction = float(self.rng.uniform(*REACTION_S))
            self.walker.go(now + reaction, AT_ROBOT_M, self.speed)
            self._to(Stage.WALKING_UP)
        elif now - self.since > GIVE_UP_INVITE_S:
            hug.outcome = "never invited"
            self._walk_out(now)

    def _step_in(self, now: float) -> None:
        """The torso comes into the arms' reach as the participant walks up (its gap to the
        chest in STEP_IN_M steps, the last metre), and stands in them on arrival."""
        gap = self.walker.z(now) - AT_ROBOT_M
        if gap <= 0.01:
            self.robot.person(self.torso)
            self._to(Stage.AT_ROBOT)
        elif gap <= 1.0:
            gap_m = round(round(gap / STEP_IN_M) * STEP_IN_M, 3)
            self.robot.person(replace(self.torso, gap_m=min(gap_m, 1.0)))

    def _hug(self, now: float) -> None:
        hug = self.current
        rng = np.random.default_rng([int(self.rng.integers(2**32)), hug.number])
        trace = simulate_hug(self.p.person, hug.plan.script, rng)
        hug.closed_at, hug.trace = now, trace
        on = np.flatnonzero(trace.contact)
        if len(on):
            hug.hands_off_at = now + (int(on[-1]) + 1) / CHEST_HZ
        if hug.plan.leans_back:
            hug.lean_at = now + LEAN_AT * float(trace.t[-1])
        self.let_go = False
        self.cut_at = None
        self.operator = [now + s for s in hug.plan.operator_at]
        self._plan_touch(now, trace, hug.number)
        self._to(Stage.HUGGING)

    def _plan_touch(self, now: float, trace: HugTrace, number: int) -> None:
        """The script's segments as touch changes, each at the first sample that plays it."""
        grid = np.arange(len(trace)) / CHEST_HZ
        planned: list[Touch] = []
        for seg in trace.segments:
            first = int(np.searchsorted(grid, seg.start_s - 1e-9, side="left"))
            at = now + first / CHEST_HZ
            while planned and planned[-1].since >= at:
                planned.pop()
            planned.append(Touch(at, seg.action.value, seg.action.has_contact, 1, number))
        planned.append(Touch(now + len(trace) / CHEST_HZ, "idle", False, 1, number))
        self.planned_touch = planned

    def _hugging(self, now: float, kinds: set[str]) -> None:
        hug = self.current
        assert hug.trace is not None and hug.closed_at is not None
        if kinds & {"released", "at_rest"} and not self.let_go:
            self.let_go = True
            hug.released_at = now
        self.lean_n = 0.0
        touching = self.robot.touching()
        if hug.lean_at is not None and now >= hug.lean_at and (touching or not self.let_go):
            # they keep pushing until no arm touches them, whatever the arms report
            self.lean_n = min(LEAN_MAX_N, LEAN_RAMP_N_PER_S * (now - hug.lean_at))
        self.robot.person(self.torso, self.lean_n)
        wish = hug.wish_at
        if wish is not None and now >= wish and hug.free_at is None and not touching:
            hug.free_at = now
        if self.let_go and not touching:
            self._leave(now, "done")
        elif now - hug.closed_at > float(hug.trace.t[-1]) + GIVE_UP_RELEASE_S:
            self._leave(now, "the arms did not open")

    def _leave(self, now: float, outcome: str) -> None:
        self.current.outcome = outcome
        if self.stage is Stage.HUGGING:
            self.cut_at = now
            self.planned_touch = [c for c in self.planned_touch if c.since < now]
            last = self.planned_touch[-1] if self.planned_touch else self.touches[-1]
            if last.action != "idle":
                self.planned_touch.append(Touch(now, "idle", False, 1, self.current.number))
        self.robot.person(None)
        self.operator = []
        self._walk_out(now)

    def _walk_out(self, now: float) -> None:
        self.walker.go(now + 0.5, OUTSIDE_M, self.speed)
        self._to(Stage.LEAVING)


def _wizard_action(response: str) -> core.WizardAction:
    actions: dict[str, core.WizardAction] = {"rub": "rub", "pat": "pat", "squeeze": "squeeze"}
    return actions[response]
