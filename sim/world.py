"""The simulated world's story: people come, are invited, hug the robot and leave.

``Story`` is pure: it takes time and what the robot does (its speech, its arm events) and
says what the world does (where the visitor walks, whether their torso stands in the arms,
which touch the chest feels). It is the world's core; ``sim/world_shell.py`` is its shell,
which plays it live and turns its decisions into a camera scenario, SimPerson messages for
the arm simulator, the truth on sim/truth and the chest board's signal.

One visitor at a time: they walk in from the side and stop about 2.5 m away (as in the
paper's studies); when the robot asks for a hug they walk up after a human reaction time;
standing at the robot, they wait for the arms to close, then hug (a natural hug from the
touch model: a baseline hold, a few gestures, hands off), and leave once the arms open.
A visitor nobody invites, or whose hug never closes, gives up and leaves. About one visitor
in three ends the hug by leaning back against the arms instead of letting go first, the
paper's second way out, which the arms must answer with a torque release.

With ``alone`` (``huggiebot sim --only-chest``: no vision, behavior or arms) nobody invites
and no arm closes, so the visitor walks up on their own once stopped, hugs the chest as soon
as they stand at it (the same script: baseline hold, gestures, hands off) and leaves when
their hands are off; nobody leans back, there are no arms to lean against.

``Pace.quick()`` keeps the story but shortens its waits (faster walking, short gaps, hugs
without gestures of the visitor's own: the robot still answers their holds) for tests and
demos; the robot's side is unchanged.

What the visitor's hands really do is told as ``TouchTruth`` changes (``touch_changes``):
planned when the arms close, from the hug's script, on the 45 Hz grid on which
``touch_sample`` plays it, so a change's time is the moment the chest feels its first sample.

With ``scenarios`` (``huggiebot sim --scenario``: files read by ``sim/scenario``) the visitors
are the files' own, in order, one scenario after another: each visitor walks their file's path,
answers the invitation as the file says (accepts, hesitates, walks away, takes one step, or
walks up without waiting), hugs as it says and ends the hug as it says; the file's other
people (passers-by, bystanders) walk their paths in view of the camera, each from the moment
their visitor walks in. A scenario ends when its last visitor is gone (its ``limit_s`` sends a
visitor still waiting or walking away); ``done`` says every scenario has been played.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from sim.camera.body import Body
from sim.camera.scenario import Path
from sim.camera.scenario import Person as Walker
from sim.camera.visitor import Visitor
from sim.scenario.model import Acceptance, Ending, ScenarioSpec, VisitorSpec
from sim.touch.labels import Action
from sim.touch.model import HugTrace, simulate_hug
from sim.touch.person import Person, Style, sample_person
from sim.touch.script import (
    ONE_GESTURE_CHOICES,
    HugScript,
    Segment,
    natural_hug_script,
    one_gesture_script,
)

INVITE_STOP_M = 2.5
AT_ROBOT_M = 0.45  # the camera-to-torso distance when the torso touches the chest
GIVE_UP_INVITE_S = 40.0
GIVE_UP_CLOSE_S = 20.0
BETWEEN_VISITORS_S = (4.0, 10.0)
LEAN_BACK_SHARE = 0.35
LEAN_BACK_CHOICES = ("sometimes", "always", "never")
LEAN_RAMP_N_PER_S = 200.0
LEAN_MAX_N = 400.0
TOUCH_HZ = 45.0  # the rate at which touch_sample plays a hug's samples
FIRST_VISIT_S = 2.0  # from the robot being ready to the first visitor walking in
BETWEEN_SCENARIOS_S = 6.0
"""From one scenario's last visitor gone to the next one's first walking in: the behavior
waits for the space in front of it to be clear before it invites anyone again."""
BETWEEN_SCENE_VISITORS_S = 3.0  # from one visitor of a scenario gone to the next walking in
HANDS_IDLE_S = 0.4  # a timeline hug's moment before the hands land and after they leave


@dataclass(frozen=True)
class TouchTruth:
    """From ``at`` (story time) on, the visitor's hands do ``action`` (a script action: idle,
    hold, rub, pat, squeeze, squeeze-rub, squeeze-pat, shift, regrip), in hug ``hug`` of
    visitor ``visitor`` (0 before the first hug)."""

    at: float
    action: str
    contact: bool
    visitor: int
    hug: int

    def same_as(self, other: TouchTruth) -> bool:
        """The same state, whenever it began."""
        return (self.action, self.contact, self.visitor, self.hug) == (
            other.action,
            other.contact,
            other.visitor,
            other.hug,
        )


@dataclass(frozen=True)
class Pace:
    """How fast the world moves between the robot's actions."""

    between_visitors_s: tuple[float, float] = BETWEEN_VISITORS_S
    walk_mps: float = 1.0
    reaction_s: tuple[float, float] = (0.5, 1.5)
    bouts: int | None = None
    """Gestures per hug (None: the touch model's natural number)."""
    hug: tuple[str, ...] = ("natural",)
    """What the visitors' hands do, taken in turn (visitor 1 the first, and round again):
    ``natural`` (a few gestures, ``bouts`` of them), or one bout of a named gesture between
    holds (``sim/touch/script.py`` ``one_gesture_script``)."""
    lean_back: tuple[str, ...] = ("sometimes",)
    """How the visitors end the hug, taken in turn: ``sometimes`` (LEAN_BACK_SHARE of them lean
    back against the arms), ``always``, or ``never`` (hands off the back)."""

    def __post_init__(self) -> None:
        hugs = ("natural", *ONE_GESTURE_CHOICES)
        for name, given, choices in (
            ("hug", self.hug, hugs),
            ("lean_back", self.lean_back, LEAN_BACK_CHOICES),
        ):
            wrong = [g for g in given if g not in choices]
            if not given or wrong:
                raise ValueError(
                    f"{name}: expected one or more of {', '.join(choices)}, not {wrong or given!r}"
                )

    @classmethod
    def quick(
        cls, hug: tuple[str, ...] = ("natural",), lean_back: tuple[str, ...] = ("sometimes",)
    ) -> Pace:
        return cls(
            between_visitors_s=(0.3, 0.8),
            walk_mps=2.2,
            reaction_s=(0.3, 0.6),
            bouts=0,
            hug=hug,
            lean_back=lean_back,
        )

    def script(self, visitor: int, toucher: Person, rng: np.random.Generator) -> HugScript:
        """Visitor number ``visitor``'s (from 1) hug."""
        what = self.hug[(visitor - 1) % len(self.hug)]
        if what == "natural":
            return natural_hug_script(toucher, rng, self.bouts)
        return one_gesture_script(toucher, what, rng)

    def leans_back(self, visitor: int, rng: np.random.Generator) -> bool:
        """Whether visitor ``visitor`` ends their hug by leaning back (one draw either way, so
        a seed's visitors are the same people whatever is chosen here)."""
        draw = bool(rng.random() < LEAN_BACK_SHARE)
        way = self.lean_back[(visitor - 1) % len(self.lean_back)]
        return {"always": True, "never": False}.get(way, draw)


class Stage(enum.StrEnum):
    AWAY = "away"
    ARRIVING = "arriving"
    WAITING = "waiting for an invitation"
    APPROACHING = "walking up"
    AT_ROBOT = "waiting for the arms"
    HUGGING = "hugging"
    LEAVING = "leaving"


@dataclass
class Guest:
    """One visitor: how they look to the camera, feel to the arms and touch the chest."""

    number: int
    body: Body
    girth_m: float
    toucher: Person
    visitor: Visitor
    leans_back: bool = False
    hug: HugTrace | None = None
    hug_started: float = 0.0
    lean_at: float = float("inf")
    hands_off_at: float = float("inf")
    spec: VisitorSpec | None = None
    """The scenario file's visitor (None: the default story's drawn visitor)."""
    in_scene: int = 0
    """Their number in their scenario (from 1)."""
    arrived_at: float = 0.0
    """When the scenario visitor's path ends."""
    responded: bool = False
    """They answered the invitation by not walking up (a step, ignoring it)."""

    @property
    def wish_at(self) -> float:
        """When the visitor wants out: hands off the back, or leaning back, whichever first."""
        return min(self.lean_at, self.hands_off_at)


@dataclass
class Story:
    seed: int = 0
    pace: Pace = field(default_factory=Pace)
    stage: Stage = Stage.AWAY
    since: float = 0.0
    next_visit: float = 2.0
    guest: Guest | None = None
    visitors: int = 0
    hugs: int = 0
    invited: bool = False
    log: list[str] = field(default_factory=list)
    arms_touching: bool | None = None
    """Whether an arm touches the visitor (from the arm simulator), None if nobody says: a
    visitor held by arms that say they let go but still press on them cannot walk away."""
    let_go: str | None = None
    """The arms said they opened; the visitor leaves as soon as they no longer touch them."""
    touch_now: TouchTruth = field(default_factory=lambda: TouchTruth(0.0, "idle", False, 0, 0))
    """The last touch change handed out by ``touch_changes``."""
    touch_plan: list[TouchTruth] = field(default_factory=list)
    """Touch changes still to come, in time order."""
    alone: bool = False
    """No robot to invite or hold them: the visitor hugs the chest on their own."""
    scenarios: tuple[ScenarioSpec, ...] = ()
    """The files' visitors instead of drawn ones (the module's docstring)."""
    scene: int = -1
    """The scenario being played (index into ``scenarios``), -1 before the first."""
    scene_entered: int = 0
    """How many of the current scenario's visitors have walked in."""
    scene_started: float = 0.0
    scenes_done: int = 0
    others: tuple[Walker, ...] = ()
    """The current scenario's other people, on their paths in story time."""
    done: bool = False
    wait_for_robot: bool = False
    """The first visitor comes only ``FIRST_VISIT_S`` after ``robot_up``: a behavior that
    starts with someone already standing in front of it rightly waits for them to leave
    before it invites anyone (it may have just let go of them), so a slow start (a loaded
    machine, the secure bus) would otherwise cost the first visitor their hug."""

    def __post_init__(self) -> None:
        self.rng = np.random.default_rng([self.seed, 7])

    # inputs ------------------------------------------------------------------------------
    def heard(self, t: float, text: str) -> None:
        """The robot spoke; an invitation heard while still walking in counts once stopped."""
        if self.stage in (Stage.ARRIVING, Stage.WAITING) and "hug" in text.lower():
            self.invited = True
            self.log.append(f"{t:7.1f} s  heard {text!r}")
            if self.stage is Stage.WAITING:
                self._respond(t)

    def _respond(self, t: float) -> None:
        """The visitor answers the invitation (a scenario's visitor as their file says)."""
        g = self.guest
        assert g is not None
        spec = g.spec
        if spec is None or spec.accept is Acceptance.ACCEPT:
            self._approach(t)
        elif spec.accept is Acceptance.HESITATE:
            self._approach(t, reaction=spec.hesitate_s)
        elif spec.accept is Acceptance.WALK_AWAY:
            g.visitor.leave(t + spec.reaction_s, speed_mps=spec.leave_speed_mps)
            self._to(t, Stage.LEAVING, "walks away from the invitation")
        elif spec.accept is Acceptance.STEP and not g.responded:
            g.responded = True
            _, z = g.visitor.position(t)
            stop = max(z - spec.step_m, AT_ROBOT_M + 0.2)
            g.visitor.walk_in(t + spec.reaction_s, stop_z=stop, speed_mps=spec.approach_speed_mps)
            self.log.append(f"{t:7.1f} s  takes one {spec.step_m:.2f} m step and stops")
        elif spec.accept is Acceptance.IGNORE and not g.responded:
            g.responded = True
            self.log.append(f"{t:7.1f} s  does not answer the invitation")

    def _approach(self, t: float, reaction: float | None = None) -> None:
        g = self.guest
        assert g is not None
        if g.spec is not None:
            reaction = g.spec.reaction_s if reaction is None else reaction
            speed = g.spec.approach_speed_mps
        else:
            reaction = float(self.rng.uniform(*self.pace.reaction_s))
            speed = float(self.rng.uniform(0.8, 1.1)) * self.pace.walk_mps
        if g.spec is not None:  # straight to the robot, from wherever they stand
            g.visitor.move_to(t + reaction, 0.0, AT_ROBOT_M, speed_mps=speed)
        else:
            g.visitor.walk_in(t + reaction, stop_z=AT_ROBOT_M, speed_mps=speed)
        self._to(t, Stage.APPROACHING, f"accepts the invitation after {reaction:.1f} s")

    def arm_event(self, t: float, kind: str, reason: str = "") -> None:
        if kind == "closed" and self.stage is Stage.AT_ROBOT and self.guest is not None:
            self._begin_hug(t, self.guest, "the arms closed")
        elif kind in ("released", "at_rest") and self.stage is Stage.HUGGING:
            self.let_go = (
                self.let_go or f"the arms opened ({kind}{': ' + reason if reason else ''})"
            )
            if not self.arms_touching:
                self._leave(t, self.let_go)

    def touch(self, t: float, touching: bool) -> None:
        """What the arm simulator says about its contacts with the visitor."""
        self.arms_touching = touching
        if self.let_go is not None and not touching and self.stage is Stage.HUGGING:
            self._leave(t, self.let_go)

    def robot_up(self, t: float) -> None:
        """The robot says it is ready (the behavior's status): the first visitor may come."""
        if self.wait_for_robot:
            self.wait_for_robot = False
            self.next_visit = max(self.next_visit, t + FIRST_VISIT_S)
            self.log.append(f"{t:7.1f} s  the robot is ready")

    # time --------------------------------------------------------------------------------
    def advance(self, t: float) -> None:
        if self.scenarios and self._advance_scene(t):
            return
        g = self.guest
        if self.stage is Stage.AWAY and t >= self.next_visit and not self.wait_for_robot:
            self._new_guest(t)
        elif self.stage is Stage.ARRIVING and g and g.visitor.position(t)[0] >= -0.01:
            self._to(t, Stage.WAITING, "stopped in front of the robot")
            if self.invited or self.alone:
                self._approach(t)
        elif self.stage is Stage.WAITING and t - self.since > GIVE_UP_INVITE_S:
            self._leave(t, "nobody invited them")
        elif (
            self.stage is Stage.APPROACHING and g and g.visitor.position(t)[1] <= AT_ROBOT_M + 0.01
        ):
            self._to(t, Stage.AT_ROBOT, "standing at the robot")
        elif self.stage is Stage.AT_ROBOT and self.alone and g:
            self._begin_hug(t, g, "hands on the chest, no arms to wait for")
        elif self.stage is Stage.AT_ROBOT and t - self.since > GIVE_UP_CLOSE_S:
            self._leave(t, "the arms never closed")
        elif self.stage is Stage.HUGGING and g and g.hug is not None:
            if self.alone and t >= g.hug_started + len(g.hug.t) / TOUCH_HZ:
                self._leave(t, "the hug is over: hands off the chest")
            elif t - g.hug_started > float(g.hug.t[-1]) + GIVE_UP_CLOSE_S:
                self._leave(t, "the arms did not open after the hands left")
        elif self.stage is Stage.LEAVING and g and abs(g.visitor.position(t)[0]) >= 4.4:
            self.guest = None
            if self.scenarios:
                self.next_visit = t + BETWEEN_SCENE_VISITORS_S
            else:
                self.next_visit = t + float(self.rng.uniform(*self.pace.between_visitors_s))
            self._to(t, Stage.AWAY, "gone")

    def _advance_scene(self, t: float) -> bool:
        """The scenario's own steps (True: this tick is done); the rest is the story's."""
        if self.done:
            return True
        g = self.guest
        spec = self.scenarios[self.scene] if self.scene >= 0 else None
        waiting = (Stage.ARRIVING, Stage.WAITING, Stage.APPROACHING, Stage.AT_ROBOT)
        if spec and self.stage in waiting and t - self.scene_started > spec.limit_s:
            self._leave(t, "the scenario's time is up")
            return True
        if self.stage is Stage.AWAY:
            if self.wait_for_robot or t < self.next_visit:
                return True
            if spec is not None and self.scene_entered < len(spec.visitors):
                self._new_scene_guest(t, spec)
                return True
            if spec is not None:
                self.scenes_done += 1
                self.others = ()
                self.log.append(f"{t:7.1f} s  scenario {spec.name!r} is over")
            if self.scene + 1 >= len(self.scenarios):
                self.done = True
                self.log.append(f"{t:7.1f} s  every scenario has been played")
                return True
            self.scene += 1
            self.scene_entered = 0
            self.scene_started = t
            next_spec = self.scenarios[self.scene]
            self.rng = np.random.default_rng([next_spec.seed, 7])
            self.log.append(f"{t:7.1f} s  scenario {next_spec.name!r} begins")
            self._new_scene_guest(t, next_spec)
            return True
        if self.stage is Stage.ARRIVING and g is not None and g.spec is not None:
            if t >= g.arrived_at:
                self._to(t, Stage.WAITING, "stopped where their path ends")
                if g.spec.accept is Acceptance.WALK_UP:
                    self._approach(t, reaction=0.0)
                elif self.invited:
                    self._respond(t)
            return True
        if self.stage is Stage.WAITING and g is not None and g.spec is not None:
            if t - self.since > g.spec.give_up_s:
                self._leave(t, "gave up waiting (nobody invited them, or they did not want to)")
            return True
        return False

    def _new_scene_guest(self, t: float, spec: ScenarioSpec) -> None:
        v = spec.visitors[self.scene_entered]
        self.scene_entered += 1
        self.visitors += 1
        self.invited = False
        body = Body(v.height_m, build=v.build)
        style = Style(v.touch_style) if v.touch_style else None
        toucher = sample_person(self.rng, style=style, person_id=f"V{self.visitors:02d}")
        knobs: dict[str, Any] = {
            k: (bool(x) if isinstance(getattr(toucher, k), bool) else x) for k, x in v.touch
        }
        toucher = replace(toucher, **knobs)
        timed = v.walk.timed(t)
        visitor = Visitor(body, start=(timed[0][1], timed[0][2]))
        visitor.waypoints = [w for w in visitor.waypoints if w[0] < timed[0][0]] + list(timed)
        leans = v.end is Ending.LEAN_BACK
        guest = Guest(self.visitors, body, v.girth_m, toucher, visitor, leans, spec=v)
        guest.in_scene = self.scene_entered
        guest.arrived_at = timed[-1][0]
        self.guest = guest
        walkers = [
            Walker(Body(o.height_m, o.build), Path(o.walk.timed(t)), gait_offset=1.3 * (i + 1))
            for i, o in enumerate(spec.others)
            if o.with_visitor == self.scene_entered
        ]
        self.others = (*self.others, *walkers)
        self._to(
            t,
            Stage.ARRIVING,
            f"visitor {self.visitors} ({spec.name} {guest.in_scene}), {v.height_m:.2f} m tall, "
            f"walks in; will {v.accept.value.replace('_', ' ')}, end the hug by "
            f"{v.end.value.replace('_', ' ')}",
        )

    # outputs -----------------------------------------------------------------------------
    @property
    def torso_present(self) -> bool:
        return self.stage in (Stage.AT_ROBOT, Stage.HUGGING)

    def lean_n(self, t: float) -> float:
        """How hard the visitor leans back against the arms now (0 = standing in the hug)."""
        g = self.guest
        if self.stage is not Stage.HUGGING or g is None or t < g.lean_at:
            return 0.0
        if self.let_go is not None and not self.arms_touching:
            return 0.0  # free: they stop pushing and step back
        # Whatever the arms report, a person who wants out keeps pushing until no arm touches
        # them (a real person does not stop when the arms say "released").
        if g.spec is not None:
            lean = g.spec.lean
            return min(lean.max_n, lean.ramp_n_per_s * (t - g.lean_at))
        return min(LEAN_MAX_N, LEAN_RAMP_N_PER_S * (t - g.lean_at))

    def touch_changes(self, t: float) -> list[TouchTruth]:
        """The changes of what the hands do up to ``t`` not handed out yet, in order."""
        out: list[TouchTruth] = []
        while self.touch_plan and self.touch_plan[0].at <= t:
            change = self.touch_plan.pop(0)
            if not change.same_as(self.touch_now):
                self.touch_now = change
                out.append(change)
        return out

    def touch_sample(self, t: float) -> tuple[float, int] | None:
        """The hug's (pressure rise over the untouched chamber's true pressure, mic) at ``t``;
        None for an untouched chamber. Not the rise over the first sample, whose sensor noise
        would shift every sample and could keep a hug's end from reading as contact off."""
        g = self.guest
        if self.stage is not Stage.HUGGING or g is None or g.hug is None:
            return None
        i = int((t - g.hug_started) * TOUCH_HZ)
        if i >= len(g.hug.t):
            return None
        rise = float(g.hug.pressure_pa[i] - g.hug.rest_pa)
        return rise, int(g.hug.mic[i])

    # helpers -----------------------------------------------------------------------------
    def _new_guest(self, t: float) -> None:
        self.visitors += 1
        self.invited = False
        height = float(np.clip(self.rng.normal(1.69, 0.10), 1.45, 1.95))
        body = Body(height, build=float(self.rng.uniform(0.85, 1.2)))
        toucher = sample_person(self.rng, person_id=f"V{self.visitors:02d}")
        visitor = Visitor(body)
        leans_back = self.pace.leans_back(self.visitors, self.rng) and not self.alone
        visitor.arrive(t, z=INVITE_STOP_M, speed_mps=self.pace.walk_mps)
        girth = float(np.clip(0.95 * body.build, 0.75, 1.25))
        self.guest = Guest(self.visitors, body, girth, toucher, visitor, leans_back)
        style = ", will lean back to end the hug" if leans_back else ""
        self._to(
            t, Stage.ARRIVING, f"visitor {self.visitors}, {height:.2f} m tall, walks in{style}"
        )

    def _begin_hug(self, t: float, g: Guest, why: str) -> None:
        script = self._script(g)
        g.hug = simulate_hug(g.toucher, script, self.rng)
        g.hug_started = t
        on = np.flatnonzero(g.hug.contact)
        if len(on):
            g.hands_off_at = t + (int(on[-1]) + 1) / TOUCH_HZ  # as touch_sample plays it
        if g.leans_back:
            after = g.spec.lean.after_s if g.spec is not None else None
            g.lean_at = t + (0.6 * float(g.hug.t[-1]) if after is None else after)
        self.hugs += 1
        self._plan_touch(t, g)
        self._to(t, Stage.HUGGING, why)

    def _script(self, g: Guest) -> HugScript:
        spec = g.spec
        if spec is None:
            return self.pace.script(g.number, g.toucher, self.rng)
        if spec.hug == "natural":
            script = natural_hug_script(g.toucher, self.rng)
        elif isinstance(spec.hug, str):
            script = one_gesture_script(g.toucher, spec.hug, self.rng)
        else:
            script = timeline_script(spec.hug)
        return fit_script(script, spec.after_s) if spec.end is Ending.AFTER else script

    def _plan_touch(self, t: float, g: Guest) -> None:
        """The hug's segments as changes, each at the first sample that plays it (the touch
        model's own grid, so the sample-to-segment rule is exactly the model's)."""
        assert g.hug is not None
        grid = np.arange(len(g.hug.t)) * (1.0 / TOUCH_HZ)
        for seg in g.hug.segments:
            first = int(np.searchsorted(grid, seg.start_s, side="left"))
            action = seg.action
            self._plan(
                TouchTruth(
                    t + first / TOUCH_HZ, action.value, action.has_contact, g.number, self.hugs
                )
            )
        end = t + len(g.hug.t) / TOUCH_HZ  # touch_sample plays nothing from here
        self._plan(TouchTruth(end, "idle", False, g.number, self.hugs))

    def _plan(self, change: TouchTruth) -> None:
        while self.touch_plan and self.touch_plan[-1].at >= change.at:
            self.touch_plan.pop()  # shorter than a sample: never played
        self.touch_plan.append(change)

    def _cut_touch(self, t: float) -> None:
        """The hug ends at ``t`` (the visitor leaves): the hands are off from then on."""
        self.touch_plan = [c for c in self.touch_plan if c.at < t]
        last = self.touch_plan[-1] if self.touch_plan else self.touch_now
        if last.action != "idle":
            self.touch_plan.append(TouchTruth(t, "idle", False, last.visitor, last.hug))

    def _leave(self, t: float, why: str) -> None:
        if self.stage is Stage.HUGGING:
            self._cut_touch(t)
        self.let_go = None
        if self.guest is not None:
            self.guest.visitor.leave(t + 0.5, speed_mps=self.pace.walk_mps)
        self._to(t, Stage.LEAVING, why)

    def _to(self, t: float, stage: Stage, why: str) -> None:
        self.stage = stage
        self.since = t
        self.log.append(f"{t:7.1f} s  {stage.value}: {why}")


def timeline_script(timeline: tuple[tuple[str, float], ...]) -> HugScript:
    """A scenario's timeline of (action, seconds), between a moment of no touch either side."""
    steps = [Segment(Action(action), seconds) for action, seconds in timeline]
    idle = Segment(Action.IDLE, HANDS_IDLE_S)
    return HugScript((idle, *steps, idle))


def fit_script(script: HugScript, hands_off_s: float) -> HugScript:
    """The script cut, or held longer, so that the hands leave ``hands_off_s`` into it."""
    kept: list[Segment] = []
    now = 0.0
    for seg in script.segments:
        if now >= hands_off_s:
            break
        if seg.action is Action.IDLE and kept:
            continue  # the script's own end: held on below
        kept.append(replace(seg, duration_s=min(seg.duration_s, hands_off_s - now)))
        now += kept[-1].duration_s
    if now < hands_off_s:
        kept.append(Segment(Action.HOLD, hands_off_s - now))
    return HugScript((*kept, Segment(Action.IDLE, HANDS_IDLE_S)))
