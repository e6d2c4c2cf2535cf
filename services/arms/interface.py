"""What the pure controller takes and gives: commands and joint feedback in; velocity
commands, its phase and events out."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

from common.fields import Scalar
from common.messages import ArmPhase
from services.arms.limits import Pose


@dataclass(frozen=True)
class Command:
    id: str
    kind: str
    params: Mapping[str, Scalar] = field(default_factory=dict)
    sender: str = ""
    """Who sent it (the ArmCommand's ``sender``), for the e-stop's and the reset's events."""


@dataclass(frozen=True)
class Event:
    kind: str
    command_id: str
    detail: dict[str, Scalar] = field(default_factory=dict)


@dataclass(frozen=True)
class Feedback:
    """The latest reading of both arms and how old each arm's reading is."""

    angles_deg: Pose
    torques_nm: Pose
    age_s: tuple[float, float]
    stamps: tuple[float, float] | None = None
    """When each arm's reading arrived; a tick that finds the same stamp saw no new reading
    (None: every step brings new readings, as in lockstep simulations)."""
    implausible: str | None = None
    """Why a reading since the last step was refused as impossible, if one was."""


@dataclass(frozen=True)
class Output:
    velocities_dps: Pose
    phase: ArmPhase
    events: list[Event]
    reference_deg: Pose | None
    send: bool = True
    """False: send the driver nothing, so that it opens the arms on its own."""
