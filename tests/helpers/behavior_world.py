"""The behavior's neighbours, for tests and benchmarks of a real behavior shell: the messages
it hears (one builder each) and :class:`Neighbours`, which stands in on a real bus for
perception, vision and the arms (and, when asked, other services' statuses)."""

from __future__ import annotations

import itertools
import threading
import time
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any, Final

import zenoh

from common.bus import open_session
from common.config import BusSettings
from common.fields import Scalar
from common.keys import Keys
from common.messages import (
    GESTURES,
    ArmEvent,
    ContactEvent,
    GestureEstimate,
    Message,
    SensorStatus,
    ServiceStatus,
    UserObservation,
    WizardRequest,
)

NEEDED: Final = ("perception", "vision", "arms")
"""What a behavior waits for by default: the liveliness tokens Neighbours hold."""

# ------------------------------------------------------------------------ the messages, built


def user_observation(
    seq: int,
    t: float,
    present: bool = True,
    *,
    approaching: bool = False,
    height_m: float = 1.7,
    distance_m: float = 1.0,
    **fields: Any,
) -> UserObservation:
    """Vision's view of one user, standing in the personal space when present."""
    values: dict[str, Any] = dict(
        seq=seq,
        t=t,
        present=present,
        track_id=1 if present else -1,
        distance_m=distance_m if present else None,
        height_m=height_m if present else None,
        speed_mps=0.4 if approaching else 0.0,
        approaching=approaching,
        in_personal_space=present,
        bbox=(500, 100, 200, 600) if present else (0, 0, 0, 0),
    )
    return UserObservation(**{**values, **fields})


def gesture_estimate(seq: int, t: float, label: str) -> GestureEstimate:
    probs = tuple(0.7 if g == label else 0.1 for g in GESTURES)
    return GestureEstimate(
        seq=seq,
        t=t,
        window_end_seq=seq,
        label=label,
        probabilities=probs,
        latency_ms=2.0,
        gap=False,
    )


def contact_event(seq: int, t: float, on: bool) -> ContactEvent:
    """Contact on comes with perception's baseline taken."""
    return ContactEvent(
        seq=seq,
        t=t,
        on=on,
        baseline_pa=101_000.0 if on else None,
        baseline_mic=15.0 if on else None,
    )


def arm_event(seq: int, t: float, kind: str, **detail: Any) -> ArmEvent:
    return ArmEvent(seq=seq, t=t, command_id="", kind=kind, detail=detail)


def service_status(seq: int, t: float, service: str, **detail: Scalar) -> ServiceStatus:
    return ServiceStatus(
        seq=seq,
        t=t,
        service=service,
        state="running",
        uptime_s=1.0,
        received=0,
        published=0,
        dropped_invalid=0,
        dropped_overflow=0,
        handler_errors=0,
        detail=detail,
    )


def chest_status(
    seq: int, t: float, *, connected: bool = True, rate_low: bool = False, rate_high: bool = False
) -> SensorStatus:
    """The sensor's status; a low or high rate is 22.5 or 90 Hz (the board's is 45 Hz)."""
    return SensorStatus(
        seq=seq,
        t=t,
        port="/dev/ttyACM0",
        connected=connected,
        rate_hz=22.5 if rate_low else 90.0 if rate_high else 45.0,
        rate_low=rate_low,
        rate_high=rate_high,
        samples=900,
        parse_errors={},
    )


# -------------------------------------------------------------------------- on a real bus


@dataclass
class User:
    present: bool = False
    approaching: bool = False
    distance_m: float = 2.5
    """Where vision sees them: invited at 2.5 m; walked in, inside reach, at 1.0 m."""


class Neighbours:
    """Stands in for perception, vision and the arms, on a real bus.

    Holds the liveliness tokens of ``alive``. With ``stream`` it also sends, from threads:
    vision's UserObservation of ``user`` at 10 Hz (heights cycling through ``heights``),
    perception's GestureEstimate of ``label`` at 5 Hz while ``label`` is set, and a
    ServiceStatus every 0.5 s for each service in ``statuses`` (the arms' by default). Each
    ``send_*`` puts one message now, stamped ``t`` (default: this host's clock). Vision's
    messages go out in the order they are made, so a test that calls :meth:`see` knows what
    the behavior saw last.
    """

    def __init__(
        self,
        port: int,
        *,
        robot: str = "huggie",
        alive: Iterable[str] = NEEDED,
        stream: bool = True,
        heights: Iterable[float] = (1.7,),
    ) -> None:
        self.keys = Keys(robot)
        self.session = open_session(BusSettings(robot=robot, port=port))
        self.tokens = {
            n: self.session.liveliness().declare_token(self.keys.alive(n)) for n in alive
        }
        self.user = User()
        self.label: str | None = None
        # services whose ServiceStatus is being sent; the arms' says they can move, which
        # behavior waits for before it invites anyone
        self.statuses: set[str] = {"arms"} & set(alive)
        self.status_sent: dict[str, float] = {}  # service → time.monotonic() of its last status
        self._pubs: dict[str, zenoh.Publisher] = {}
        self._seq = itertools.count(1)
        self._heights = itertools.cycle(tuple(heights))
        self._lock = threading.Lock()  # publishers are made once
        self._vision = threading.Lock()  # a height drawn is the next one sent
        self._stop = threading.Event()
        periods = ((0.1, self.see), (0.2, self._perception), (0.5, self._status))
        self._threads = [
            threading.Thread(target=self._every, args=p, daemon=True) for p in periods if stream
        ]
        for thread in self._threads:
            thread.start()

    def next_seq(self) -> int:
        return next(self._seq)

    def put(self, key: str, message: Message) -> None:
        with self._lock:
            if key not in self._pubs:
                self._pubs[key] = self.session.declare_publisher(key)
            pub = self._pubs[key]
        pub.put(message.encode())

    def see(self, t: float | None = None) -> None:
        """One UserObservation of ``user``, now."""
        u = self.user
        with self._vision:
            m = user_observation(
                self.next_seq(),
                time.time() if t is None else t,
                u.present,
                approaching=u.approaching,
                height_m=next(self._heights),
                distance_m=u.distance_m,
            )
            self.put(self.keys.vision_user, m)

    def send_gesture(self, label: str, t: float | None = None) -> None:
        m = gesture_estimate(self.next_seq(), time.time() if t is None else t, label)
        self.put(self.keys.perception_gesture, m)

    def send_contact(self, on: bool, t: float | None = None) -> None:
        m = contact_event(self.next_seq(), time.time() if t is None else t, on)
        self.put(self.keys.perception_contact, m)

    def send_arm_event(self, kind: str, t: float | None = None, **detail: Any) -> None:
        m = arm_event(self.next_seq(), time.time() if t is None else t, kind, **detail)
        self.put(self.keys.arms_event, m)

    def send_chest_status(self, **fields: Any) -> None:
        self.put(self.keys.chest_status, chest_status(self.next_seq(), time.time(), **fields))

    def send_wizard(self, action: str) -> None:
        m = WizardRequest(seq=self.next_seq(), t=time.time(), action=action, operator="test")
        self.put(self.keys.behavior_wizard, m)

    def vanish(self, name: str) -> None:
        self.tokens.pop(name).undeclare()

    def _perception(self) -> None:
        label = self.label
        if label is not None:
            self.send_gesture(label)

    def _status(self) -> None:
        for name in sorted(self.statuses):
            self.put(self.keys.status(name), service_status(self.next_seq(), time.time(), name))
            self.status_sent[name] = time.monotonic()

    def _every(self, period: float, fn: Any) -> None:
        while not self._stop.wait(period):
            fn()

    def close(self) -> None:
        self._stop.set()
        for thread in self._threads:
            thread.join(timeout=2)
        for token in self.tokens.values():
            token.undeclare()
        for pub in self._pubs.values():
            pub.undeclare()
        self.session.close()
