"""The controller's mutable state, in small named parts: what it knows of the driver's readings
and of behavior, the move under way, the hug being held and the gestures running on it."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from common.fields import Scalar
from common.messages import ArmPhase
from services.arms.gestures import OffsetTrack
from services.arms.limits import SHAPE, Pose
from services.arms.motion import JerkLimitedReference


@dataclass
class FeedbackWatch:
    """The driver's latest readings, as far as the controller trusts them."""

    last_fresh_s: float
    """When a fresh reading last came."""
    last_bad_s: float = -math.inf
    """When feedback was last missing or implausible (recovery waits ``recover_s`` after)."""
    fresh: bool = False
    measured: Pose | None = None
    torques: Pose = field(default_factory=lambda: np.zeros(SHAPE))
    stamps: tuple[float, float] | None = None
    new_readings: tuple[bool, bool] = (True, True)
    """Per arm: this step's reading was not seen by an earlier step."""
    off_track_since: float | None = None
    """Since when a joint has been further than ``tracking_fault_deg`` from its reference."""


@dataclass
class BehaviorWatch:
    """Whether the behavior service is still there to be trusted with a person."""

    last_heartbeat_s: float
    gone: bool = False
    """Its liveliness token vanished."""

    def heartbeat(self, now: float) -> None:
        self.last_heartbeat_s = max(self.last_heartbeat_s, now)
        self.gone = False

    def untrusted(self, now: float, watchdog_s: float) -> str | None:
        """Why behavior can no longer be trusted with the person, or None."""
        silent = now - self.last_heartbeat_s
        if self.gone:
            return "token gone"
        return f"silent for {silent:.1f} s" if silent > watchdog_s else None


@dataclass
class Motion:
    """The move under way: the reference the joints follow and where it goes next."""

    ref: JerkLimitedReference | None = None
    """None until the first trusted reading (the controller starts in a fault)."""
    waypoints: list[Pose] = field(default_factory=list)
    command_id: str = ""
    """The command that asked for this move (arrival events name it)."""
    on_body: np.ndarray = field(default_factory=lambda: np.zeros(SHAPE, dtype=bool))
    """While closing: the joints that have met the body and stopped."""
    stop_detail: dict[str, Scalar] = field(default_factory=dict)
    """Where each stopped joint stopped, and its torque then (for the ``closed`` event)."""
    paused: np.ndarray = field(default_factory=lambda: np.zeros(SHAPE, dtype=bool))
    """While closing: the joints held short of the other arm (closing.py's clearance rule)."""

    def clear(self) -> None:
        """Forget the plan and the contacts (the reference stays where it is)."""
        self.waypoints = []
        self.on_body[:] = False
        self.stop_detail = {}
        self.paused[:] = False


@dataclass
class Hug:
    """The latest embrace."""

    embrace_id: str = ""
    """The embrace command that began it; events about how it ended name it (kept after)."""
    height_m: float | None = None
    closing_since_s: float = 0.0


@dataclass(frozen=True)
class Running:
    """A gesture under way and the command that started it."""

    track: OffsetTrack
    command_id: str


@dataclass
class Gestures:
    """The gestures layered on the hug: at most one fixed gesture (rub, pat or the fixed
    squeeze, ``gesture``) and one held squeeze (``squeeze_start`` to ``squeeze_stop``)."""

    fixed: Running | None = None
    squeeze: Running | None = None

    def running(self) -> list[Running]:
        return [g for g in (self.fixed, self.squeeze) if g is not None]

    def tracks(self) -> list[OffsetTrack]:
        return [g.track for g in self.running()]

    def clear(self) -> None:
        self.fixed = self.squeeze = None

    def phase(self) -> ArmPhase:
        """The hugging phase these gestures make."""
        if self.fixed is not None:
            return ArmPhase.GESTURE
        return ArmPhase.SQUEEZING if self.squeeze is not None else ArmPhase.EMBRACED
