"""What a scenario file says, as plain frozen data (``parse.py`` reads it, checked)."""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

OFF_STAGE_X = 4.5  # sim/camera/visitor.py: beyond the camera's view
INVITE_STOP_M = 2.5  # where the paper's visitors stood to be invited


class Acceptance(enum.StrEnum):
    """What a visitor does about the robot's invitation."""

    ACCEPT = "accept"
    """Walks up ``reaction_s`` after hearing it (the paper's visitor)."""
    HESITATE = "hesitate"
    """Walks up only ``hesitate_s`` after hearing it."""
    WALK_AWAY = "walk_away"
    """Turns and leaves ``reaction_s`` after hearing it: nobody is there to hug."""
    STEP = "step"
    """Takes one step of ``step_m`` toward the robot and stops there: not a yes."""
    IGNORE = "ignore"
    """Stays where they are until they give up (``give_up_s``)."""
    WALK_UP = "walk_up"
    """Does not wait to be asked: walks on to the robot at the end of their path."""


class Ending(enum.StrEnum):
    """How a visitor ends their hug."""

    HANDS_OFF = "hands_off"
    """Takes the hands off the robot's back when their script ends."""
    LEAN_BACK = "lean_back"
    """Leans back against the arms (a force ramp) ``lean_after_s`` into the hug."""
    AFTER = "after"
    """Hands off after exactly ``after_s`` (the script held or cut to that length)."""


@dataclass(frozen=True)
class Waypoint:
    """Walk to (x, z) at ``speed_mps``, then stand there ``pause_s``."""

    x: float
    z: float
    speed_mps: float = 1.0
    pause_s: float = 0.0


@dataclass(frozen=True)
class Walk:
    """A path on the floor (x to the camera's right, z away from it), from ``enter_s`` on."""

    start: tuple[float, float] = (-OFF_STAGE_X, INVITE_STOP_M)
    waypoints: tuple[Waypoint, ...] = (Waypoint(0.0, INVITE_STOP_M),)
    enter_s: float = 0.0

    def timed(self, t0: float) -> tuple[tuple[float, float, float], ...]:
        """The path as timed waypoints ``(t, x, z)`` for a walk entering at ``t0 + enter_s``."""
        t = t0 + self.enter_s
        x, z = self.start
        out = [(t, x, z)]
        for wp in self.waypoints:
            t += max(math.hypot(wp.x - x, wp.z - z) / wp.speed_mps, 1e-3)
            x, z = wp.x, wp.z
            out.append((t, x, z))
            if wp.pause_s > 0:
                t += wp.pause_s
                out.append((t, x, z))
        return tuple(out)

    @property
    def end(self) -> tuple[float, float]:
        last = self.waypoints[-1] if self.waypoints else None
        return (last.x, last.z) if last else self.start


@dataclass(frozen=True)
class LeanBack:
    after_s: float | None = None
    """Into the hug (None: at 60 % of the hug's script, as the default story does)."""
    ramp_n_per_s: float = 200.0
    max_n: float = 400.0


@dataclass(frozen=True)
class VisitorSpec:
    """The person the robot should hug."""

    height_m: float = 1.70
    build: float = 1.0
    girth_m: float = 0.95
    walk: Walk = field(default_factory=Walk)
    accept: Acceptance = Acceptance.ACCEPT
    reaction_s: float = 1.0
    hesitate_s: float = 0.0
    step_m: float = 0.2
    approach_speed_mps: float = 1.0
    give_up_s: float = 40.0
    """Waiting for an invitation (or after a step that was no yes) this long, they leave."""
    touch_style: str | None = None
    """The touch model's style (sim/touch/person.py ``Style``); None: drawn."""
    touch: tuple[tuple[str, float], ...] = ()
    """Knobs of the touch model's Person set to a value (the rest drawn)."""
    hug: str | tuple[tuple[str, float], ...] = "natural"
    """``natural``, a name of ``one_gesture_script``, or a timeline of (action, seconds)."""
    end: Ending = Ending.HANDS_OFF
    after_s: float = 0.0
    lean: LeanBack = field(default_factory=LeanBack)
    leave_speed_mps: float = 1.0


@dataclass(frozen=True)
class Other:
    """Someone else in view: crossing, standing; their path's time 0 is when visitor
    ``with_visitor`` (from 1) walks in."""

    height_m: float = 1.70
    build: float = 1.0
    walk: Walk = field(default_factory=Walk)
    with_visitor: int = 1


@dataclass(frozen=True)
class Expect:
    """What the robot should do; None: not checked."""

    hugged: bool | None = None
    """Every visitor of the file hugged (true), or none of them (false)."""
    height_m: float | None = None
    """Every embrace of a visitor sent at this height (default: the visitor's own height)."""
    height_tol_m: float = 0.05
    embraced: bool | None = None
    """Whether the robot sent any embrace at all while the scenario ran."""
    released_by: str | None = None
    """How every hug ended: ``hands_off`` (the behavior's contact_off) or ``lean_back``
    (the arms' torque release)."""
    release_within_s: float | None = None
    """From the visitor's wish to free, at most."""
    max_embraces_of_nobody: int | None = 0
    max_embraces_of_wrong_person: int | None = 0


@dataclass(frozen=True)
class ScenarioSpec:
    name: str
    source: str
    """The file it came from (for messages)."""
    about: str = ""
    limit_s: float = 120.0
    """The scenario's whole time: a visitor still there then is sent away."""
    seed: int = 0
    visitors: tuple[VisitorSpec, ...] = ()
    others: tuple[Other, ...] = ()
    expect: Expect = field(default_factory=Expect)
