"""The arm driver interface: joint angles (deg) and torques (Nm) in, joint velocity commands
(deg/s) out, at 100 Hz per arm, as Kinova's JACO Gen2 driver works.

The one backend here is the bus driver: whoever stands where the arms stand (the MuJoCo
simulator, ``huggiebot arms-sim``, or a bridge to Kinova's driver) serves
``driver/arms/<arm>/feedback`` and takes ``driver/arms/<arm>/command``. docs/arms.md maps
these onto Kinova's JACO2 SDK and the kinova-ros driver; no hardware backend ships untested.

Every reading is checked (``plausibility``) before the controller may use it: an impossible
one is refused, counted, and reported with the next ``readings()`` so the controller faults.
The driver side of the contract: a driver that hears no command for 50 ms stops the arm, and
one that hears none for 0.3 s opens it by itself (docs/arms.md, "The driver contract").
"""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from common.messages import JointCommand, JointFeedback
from common.runtime import Service
from services.arms.interface import Feedback
from services.arms.limits import ARMS, VELOCITY_LIMIT_DPS
from services.arms.loop import Clock
from services.arms.plausibility import PlausibilityCheck

log = logging.getLogger("huggiebot.arms")


@dataclass(frozen=True)
class JointReading:
    angles_deg: np.ndarray[Any, Any]
    velocities_dps: np.ndarray[Any, Any]
    torques_nm: np.ndarray[Any, Any]
    received_s: float
    """When it arrived, on the control loop's clock."""


class ArmDriver(Protocol):
    def readings(self) -> dict[str, JointReading]:
        """The latest plausible reading of each arm that has reported at all."""
        ...

    def refused(self) -> str | None:
        """Why a reading was refused since the last call, if one was."""
        ...

    def send(self, arm: str, velocities_dps: np.ndarray[Any, Any]) -> None:
        """Command one arm's six joint velocities (deg/s), clamped to the JACO's limits."""
        ...


def combined(
    readings: dict[str, JointReading], now: float, refused: str | None = None
) -> Feedback | None:
    """Both arms' latest readings as the controller takes them (None until both reported)."""
    if any(arm not in readings for arm in ARMS):
        return None
    left, right = readings["left"], readings["right"]
    return Feedback(
        angles_deg=np.stack([left.angles_deg, right.angles_deg]).astype(np.float64),
        torques_nm=np.stack([left.torques_nm, right.torques_nm]).astype(np.float64),
        age_s=(now - left.received_s, now - right.received_s),
        stamps=(left.received_s, right.received_s),
        implausible=refused,
    )


class BusDriver:
    """Joint feedback and commands over the bus (the simulator or a hardware bridge)."""

    def __init__(self, service: Service, clock: Clock) -> None:
        self.clock = clock
        self._lock = threading.Lock()
        self._latest: dict[str, JointReading] = {}
        self._checks = {arm: PlausibilityCheck() for arm in ARMS}
        self._refused: str | None = None
        self.feedback_count = 0
        self.refused_count = 0
        self._publishers = {
            arm: service.publisher(service.keys.driver_command(arm), JointCommand) for arm in ARMS
        }
        for arm in ARMS:
            service.subscribe(service.keys.driver_feedback(arm), JointFeedback, self._on_feedback)

    def _on_feedback(self, msg: JointFeedback, _key: str) -> None:
        now = self.clock.now()
        reading = JointReading(msg.angles_deg, msg.velocities_dps, msg.torques_nm, now)
        with self._lock:
            self.feedback_count += 1
            why = self._checks[msg.arm].check(
                msg.angles_deg, msg.velocities_dps, msg.torques_nm, now
            )
            if why is None:
                self._latest[msg.arm] = reading
                return
            self.refused_count += 1
            self._refused = f"{msg.arm} arm: {why}"
        if self.refused_count in (1, 10, 100) or self.refused_count % 1000 == 0:
            log.warning("refused joint feedback (%d so far): %s", self.refused_count, why)

    def readings(self) -> dict[str, JointReading]:
        with self._lock:
            return dict(self._latest)

    def refused(self) -> str | None:
        with self._lock:
            why, self._refused = self._refused, None
            return why

    def send(self, arm: str, velocities_dps: np.ndarray[Any, Any]) -> None:
        pub = self._publishers[arm]
        velocity = np.clip(
            np.asarray(velocities_dps, dtype=np.float64), -VELOCITY_LIMIT_DPS, VELOCITY_LIMIT_DPS
        )
        pub.put(JointCommand(seq=pub.next_seq(), t=time.time(), arm=arm, velocities_dps=velocity))
