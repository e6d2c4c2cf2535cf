"""One visitor's approach, from walking into view to the arms closed, with the whole vision core.

The lockstep robot (``sim/study/lockstep.py``) sees rendered depth frames of everyone in the
room (the simulated camera, its noise included), so segmentation, Eq. 1, the tracks and the
attention rule all run as on the robot; behavior decides; the arms close in MuJoCo on the
visitor's torso. No chest: the trial ends a moment after the arms close, the part of the hug
that consent and height are about.

A visitor walks in to ``START_M`` at an angle off the camera's axis and waits. When the robot
asks for a hug they answer as their case says: walk up to the robot at their speed; take one
step (0.2 m) and stop; or walk away. Passers-by cross sideways: the first just in front of
the invited visitor as they are asked, the second across the visitor's way in, later.

What a trial measures (``ApproachResult``): whether and when the robot embraced, at which
height and whom vision attended then (the visitor, a passer-by, nobody near), whether the
arms closed on the visitor, and when the visitor started walking up.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np

from common.messages import ArmCommandKind, DepthFrame
from services.behavior.settings import BehaviorSettings
from services.vision.settings import VisionSettings
from sim.arms.torso import Torso
from sim.camera.body import Body
from sim.camera.camera import CameraSim
from sim.camera.noise import NoiseModel
from sim.camera.scenario import Path, Scenario
from sim.camera.visitor import OFF_STAGE_X, Visitor
from sim.study.lockstep import LockstepRobot

START_M = 2.5
AT_ROBOT_M = 0.45
STEP_M = 0.2
REACTION_S = (0.5, 1.0)
PASSER_MPS = 1.2
PASSER_AHEAD_M = 0.9
"""The first passer-by crosses this far in front of the waiting visitor."""
SECOND_PASSER_Z_M = 1.6
SECOND_PASSER_AFTER_S = 1.5
WAIT_AFTER_S = 20.0
"""How long a visitor who declined stays in view (a step and stop) before the trial ends."""
GIVE_UP_S = 90.0
SAME_PERSON_M = 0.5
"""Vision's attended track within this of someone's true place is that person."""

Answer = Literal["walks_in", "step_and_stop", "walks_away"]
Whom = Literal["visitor", "passer", "nobody", "none"]


@dataclass(frozen=True)
class ApproachCase:
    height_m: float
    angle_deg: float
    speed_mps: float
    passers: int
    answer: Answer = "walks_in"
    build: float = 1.0
    girth_m: float = 0.95
    seed: int = 0

    @property
    def consents(self) -> bool:
        return self.answer == "walks_in"


@dataclass(frozen=True)
class ApproachResult:
    case: ApproachCase
    invited_at: float | None
    walk_start: float | None
    """When the visitor really started walking up (truth): their acceptance."""
    embrace_at: float | None
    embrace_height_m: float | None
    embraced_whom: Whom
    closed_at: float | None
    closed_on_visitor: bool
    embraces: int

    @property
    def height_error_m(self) -> float | None:
        if self.embrace_height_m is None:
            return None
        return self.embrace_height_m - self.case.height_m

    @property
    def accept_to_closed_s(self) -> float | None:
        if self.walk_start is None or self.closed_at is None:
            return None
        return self.closed_at - self.walk_start


class _Room:
    """Everyone's paths; the camera renders them at any time."""

    def __init__(self, case: ApproachCase, seed: int) -> None:
        self.visitor = Visitor(Body(case.height_m, case.build))
        self.passers: list[Visitor] = []
        self.camera = CameraSim(self.scenario(), rate_hz=15.0, noise=NoiseModel(), seed=seed)

    def scenario(self) -> Scenario:
        people = [self.visitor.person()]
        people += [
            replace(p.person(), gait_offset=1.3 * (i + 1)) for i, p in enumerate(self.passers)
        ]
        return Scenario("approach", tuple(people), math.inf)

    def frame(self, t: float) -> DepthFrame:
        self.camera.scenario = self.scenario()
        return self.camera.frame(t)

    def cross(self, t: float, z: float, height_m: float, leftward: bool) -> None:
        side = OFF_STAGE_X if leftward else -OFF_STAGE_X
        passer = Visitor(Body(height_m, 1.05), start=(side, z))
        passer.move_to(t, -side, z, PASSER_MPS)
        self.passers.append(passer)

    def positions(self, t: float) -> list[tuple[str, float, float]]:
        out = [("visitor", *Path(tuple(self.visitor.waypoints)).position(t))]
        out += [("passer", *Path(tuple(p.waypoints)).position(t)) for p in self.passers]
        return out


def run_approach(
    case: ApproachCase, *, paper_mode: bool = False, seed: int | None = None
) -> ApproachResult:
    """Play one case on a fresh lockstep robot (``paper_mode``: v3.0's rules in vision and
    behavior)."""
    seed = case.seed if seed is None else seed
    rng = np.random.default_rng([seed, 11])
    room = _Room(case, seed)
    robot = LockstepRobot(
        None,
        seed=seed,
        camera=room.frame,
        behavior=BehaviorSettings(seed=seed, paper_mode=paper_mode),
        vision=_vision(paper_mode),
    )
    rad = math.radians(case.angle_deg)
    stop = (START_M * math.sin(rad), START_M * math.cos(rad))
    room.visitor.waypoints = [(0.0, -OFF_STAGE_X if stop[0] <= 0 else OFF_STAGE_X, stop[1])]
    room.visitor.move_to(1.0, *stop, 1.0)
    torso = Torso(case.girth_m, min(max(case.height_m, 1.0), 2.3))
    invited_at = walk_start = embrace_at = closed_at = None
    done_at = math.inf
    height = None
    whom: Whom = "none"
    closed_on = False
    heard = seen_cmds = seen_arms = 0
    while robot.now < GIVE_UP_S and robot.now < done_at:
        robot.step(None)
        now = robot.now
        j = robot.journal
        said = j.speech[heard:]
        heard = len(j.speech)
        if invited_at is None and any("hug" in s.text.lower() for s in said):
            invited_at = now
            walk_start = _answer(room, case, now, rng, stop)
            if case.passers >= 1:
                z = max(stop[1] - PASSER_AHEAD_M, 0.8)
                room.cross(now, z, float(rng.uniform(1.6, 1.9)), leftward=bool(rng.random() < 0.5))
            if case.passers >= 2:
                room.cross(now + SECOND_PASSER_AFTER_S, SECOND_PASSER_Z_M, 1.85, leftward=True)
            if not case.consents:
                done_at = now + WAIT_AFTER_S
        for c in j.commands[seen_cmds:]:
            if c.kind is ArmCommandKind.EMBRACE and embrace_at is None:
                embrace_at = c.t
                h = c.params.get("height_m")
                height = float(h) if isinstance(h, int | float) else None
                whom = _whom(robot, room, c.t)
        seen_cmds = len(j.commands)
        for e in j.arms[seen_arms:]:
            if e.kind == "closed" and closed_at is None and embrace_at is not None:
                closed_at = e.t
                closed_on = robot.touching()
                done_at = min(done_at, now + 1.0)
        seen_arms = len(j.arms)
        vz = Path(tuple(room.visitor.waypoints)).position(now)[1] - AT_ROBOT_M
        if vz <= 1.0:
            robot.person(replace(torso, gap_m=round(max(vz, 0.0) / 0.05) * 0.05))
        else:
            robot.person(None)
    embraces = sum(1 for c in robot.journal.commands if c.kind is ArmCommandKind.EMBRACE)
    return ApproachResult(
        case, invited_at, walk_start, embrace_at, height, whom, closed_at, closed_on, embraces
    )


def _vision(paper_mode: bool) -> VisionSettings:
    return replace(VisionSettings(), paper_mode=paper_mode)


def _answer(
    room: _Room, case: ApproachCase, now: float, rng: np.random.Generator, stop: tuple[float, float]
) -> float | None:
    """The visitor's answer to the invitation; returns when they start walking up."""
    start = now + float(rng.uniform(*REACTION_S))
    v = room.visitor
    if case.answer == "walks_in":
        v.move_to(start, 0.0, AT_ROBOT_M, case.speed_mps)
        return start
    if case.answer == "step_and_stop":
        d = math.hypot(*stop)
        v.move_to(start, stop[0] * (1 - STEP_M / d), stop[1] * (1 - STEP_M / d), 1.0)
        return None
    v.leave(start, 1.0)
    return None


def _whom(robot: LockstepRobot, room: _Room, t: float) -> Whom:
    """Whom vision attended in the last frame before ``t``."""
    seen = [s for s in robot.journal.seen if s.t <= t + 1e-9]
    last = seen[-1] if seen else None
    if last is None or last.track_id < 0 or last.x_m is None or last.z_m is None:
        return "nobody"
    near = min(
        ((math.dist((x, z), (last.x_m, last.z_m)), who) for who, x, z in room.positions(last.t)),
        default=(math.inf, "nobody"),
    )
    if near[0] > SAME_PERSON_M:
        return "nobody"
    return "visitor" if near[1] == "visitor" else "passer"
