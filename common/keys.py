"""Every key expression of the bus, built in one place for a robot id.

Keys start with the robot id so one bus can carry a fleet: ``huggiebot/<robot>/...``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from common.messages import ARMS

ROOT = "huggiebot"
ROBOT_ID = re.compile(r"^[a-z0-9][a-z0-9_-]{0,31}$")
SERVICE_NAME = re.compile(r"^[a-z][a-z0-9_-]{0,31}$")


class InvalidKeyError(ValueError):
    """A robot id, service or arm name that cannot form a key."""


def check_robot_id(robot: str) -> str:
    if not ROBOT_ID.match(robot):
        raise InvalidKeyError(
            f"robot id {robot!r} is invalid: use 1-32 characters of a-z, 0-9, '_' or '-', "
            "starting with a letter or digit"
        )
    return robot


def check_service_name(name: str) -> str:
    if not SERVICE_NAME.match(name):
        raise InvalidKeyError(f"service name {name!r} is invalid: use a-z, 0-9, '_' or '-'")
    return name


@dataclass(frozen=True)
class Keys:
    """The key expressions of one robot (or of every robot, with ``Keys.fleet()``)."""

    robot: str

    def __post_init__(self) -> None:
        if self.robot != "*":
            check_robot_id(self.robot)

    @classmethod
    def fleet(cls) -> Keys:
        """Keys that match every robot on the bus (for subscribers only)."""
        return cls("*")

    def _k(self, suffix: str) -> str:
        return f"{ROOT}/{self.robot}/{suffix}"

    @property
    def all(self) -> str:
        return self._k("**")

    @property
    def chest_sample(self) -> str:
        return self._k("chest/sample")

    @property
    def chest_status(self) -> str:
        return self._k("chest/status")

    @property
    def vision_user(self) -> str:
        return self._k("vision/user")

    @property
    def vision_preview(self) -> str:
        return self._k("vision/preview")

    @property
    def perception_contact(self) -> str:
        return self._k("perception/contact")

    @property
    def perception_gesture(self) -> str:
        return self._k("perception/gesture")

    @property
    def behavior_state(self) -> str:
        return self._k("behavior/state")

    @property
    def behavior_decision(self) -> str:
        return self._k("behavior/decision")

    @property
    def behavior_wizard(self) -> str:
        return self._k("behavior/wizard")

    @property
    def behavior_wizard_reply(self) -> str:
        return self._k("behavior/wizard/reply")

    @property
    def behavior_say(self) -> str:
        return self._k("behavior/say")

    @property
    def arms_command(self) -> str:
        return self._k("arms/command")

    @property
    def arms_operator(self) -> str:
        """The operator's emergency stop and reset (``huggiebot operator``, the console)."""
        return self._k("arms/operator")

    @property
    def arms_state(self) -> str:
        return self._k("arms/state")

    @property
    def arms_event(self) -> str:
        return self._k("arms/event")

    @property
    def camera_depth(self) -> str:
        return self._k("camera/depth")

    @property
    def sim_truth(self) -> str:
        return self._k("sim/truth")

    def driver_feedback(self, arm: str) -> str:
        return self._k(f"driver/arms/{_arm(arm)}/feedback")

    def driver_command(self, arm: str) -> str:
        return self._k(f"driver/arms/{_arm(arm)}/command")

    def alive(self, service: str = "*") -> str:
        return self._k(f"alive/{service if service == '*' else check_service_name(service)}")

    def status(self, service: str = "*") -> str:
        return self._k(f"status/{service if service == '*' else check_service_name(service)}")

    def heartbeat(self, service: str = "*") -> str:
        """Heartbeats of a service whose logic is really processing events (not only alive)."""
        return self._k(f"heartbeat/{service if service == '*' else check_service_name(service)}")

    @property
    def sim_person(self) -> str:
        """The simulated person's torso and lean-back, for the arm simulator."""
        return self._k("sim/person")


def _arm(arm: str) -> str:
    if arm not in ARMS:
        raise InvalidKeyError(f"arm {arm!r} is not one of {ARMS}")
    return arm


def robot_of(key: str) -> str:
    """The robot id a concrete key belongs to (``huggiebot/<robot>/...``)."""
    parts = key.split("/", 2)
    if len(parts) < 3 or parts[0] != ROOT:
        raise InvalidKeyError(f"{key!r} is not a huggiebot key")
    return parts[1]


def service_of_alive(key: str) -> str:
    """The service name of a liveliness token key ``huggiebot/<robot>/alive/<service>``."""
    return key.rsplit("/", 1)[-1]
