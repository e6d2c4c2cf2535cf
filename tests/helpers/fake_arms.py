"""A kinematic stand-in for two JACO arms, for the controller's unit tests.

Joints follow their velocity commands exactly. The person is a spring: each involved joint
(shoulder and elbow flexion) meets the body at a scripted inward angle and then reads
``stiffness`` Nm per degree pressed in. Extra torque (a lean-back, a spike) is scripted.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from common.fields import Scalar
from services.arms.core import ArmController, Command, Event, Feedback, Output
from services.arms.limits import INVOLVED, SHAPE, VELOCITY_LIMITS, Pose
from services.arms.poses import HUG_REQUEST, INWARD, REST
from services.arms.settings import ArmsSettings

DT = 0.01


@dataclass
class FakeArms:
    angles: Pose = field(default_factory=REST.copy)
    contact_inward_deg: dict[tuple[int, int], float] = field(default_factory=dict)
    """(arm, joint) → how far inward of the hug request pose the body is met."""
    stiffness: float = 1.5
    extra: Callable[[float], Pose] | None = None
    t: float = 0.0

    def torques(self) -> Pose:
        out = np.zeros(SHAPE)
        for (arm, joint), at in self.contact_inward_deg.items():
            inward = (self.angles[arm, joint] - HUG_REQUEST[arm, joint]) * INWARD[arm, joint]
            out[arm, joint] = self.stiffness * max(0.0, inward - at) * INWARD[arm, joint]
        if self.extra is not None:
            out = out + self.extra(self.t)
        return out

    def feedback(self) -> Feedback:
        return Feedback(self.angles.copy(), self.torques(), (0.0, 0.0))

    def move(self, velocities: Pose) -> None:
        self.angles = self.angles + np.clip(velocities, -VELOCITY_LIMITS, VELOCITY_LIMITS) * DT
        self.t += DT


class Plant(Protocol):
    def feedback(self) -> Feedback: ...

    def move(self, velocities: Pose) -> None: ...


@dataclass
class Rig:
    """Controller + fake arms + a fake clock, stepped together at 100 Hz."""

    settings: ArmsSettings = field(default_factory=ArmsSettings)
    arms: Plant = field(default_factory=FakeArms)
    now: float = 1000.0
    events: list[Event] = field(default_factory=list)
    outputs: list[Output] = field(default_factory=list)
    log: list[tuple[float, Pose, Pose, str, Pose]] = field(default_factory=list)
    """Per step: time, the angles and torques the controller read, its velocities, its phase."""
    feedback_ok: bool = True
    behavior_alive: bool = True
    """Send the controller a behavior heartbeat every step."""
    core: ArmController = field(init=False)

    def __post_init__(self) -> None:
        self.core = ArmController(self.settings, self.now)
        self.step()

    def step(self) -> Output:
        if self.behavior_alive:
            self.core.heartbeat(self.now)
        fb = self.arms.feedback() if self.feedback_ok else None
        out = self.core.step(self.now, fb)
        self.arms.move(out.velocities_dps)
        self.events += out.events
        angles = fb.angles_deg if fb is not None else np.full(SHAPE, np.nan)
        torques = fb.torques_nm if fb is not None else np.full(SHAPE, np.nan)
        self.log.append((self.now, angles, out.velocities_dps, out.phase, torques))
        self.now += DT
        return out

    def send(self, kind: str, cmd_id: str = "", **params: Scalar) -> list[Event]:
        got = self.core.command(Command(cmd_id or kind, kind, params), self.now)
        self.events += got
        return got

    def run(self, seconds: float) -> None:
        for _ in range(round(seconds / DT)):
            self.step()

    def run_until(self, kind: str, timeout_s: float, after: int | None = None) -> Event:
        start = len(self.events) if after is None else after
        for _ in range(round(timeout_s / DT)):
            found = [e for e in self.events[start:] if e.kind == kind]
            if found:
                return found[0]
            self.step()
        raise AssertionError(f"no {kind} event within {timeout_s} s; got {self.kinds()}")

    def kinds(self) -> list[str]:
        return [e.kind for e in self.events]

    def phase(self) -> str:
        return self.core.phase

    def embrace(self, contact: float | None = 20.0, height_m: float | None = 1.66) -> Event:
        """Invite, then embrace (on fake arms: a body met ``contact`` degrees inward on all
        four joints)."""
        if isinstance(self.arms, FakeArms) and contact is not None:
            self.arms.contact_inward_deg = {joint: contact for joint in INVOLVED}
        self.send("invite", "inv")
        self.run_until("invite_reached", 20)
        self.send("embrace", "emb", height_m=height_m)
        return self.run_until("closed", 30)
