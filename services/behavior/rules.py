"""The rules the hug state machine runs by: the paper's timings, the conveniences beyond the
paper and the safety rules (:class:`HugRules`).

Every duration is in seconds of message time. ``0`` turns a convenience off (release at once,
wait forever, never check); no field here is ever ``None``. The safety rules cannot be turned
off: ``0`` is refused. The ``[behavior]`` section (``settings.py``) is declared from these
fields and fills them in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final

INVITE_TEXT: Final = "Can I have a hug, please?"

CONVENIENCES: Final = ("regrip_guard_s", "invite_timeout_s", "stale_after_s", "contact_timeout_s")
"""The durations beyond the paper that ``0`` turns off (paper mode turns them all off)."""
SAFETY_RULES: Final = (
    "closing_timeout_s",
    "release_retry_s",
    "release_ack_timeout_s",
    "fault_retry_s",
    "status_stale_s",
    "heartbeat_stale_s",
)
"""Safety rules that 0 would turn off, so 0 is refused (they are the same in paper mode, as
``fault_hold_s`` is, which may be 0: it only delays leaving FAULT)."""

DISTANCES: Final = ("reach_m", "approach_m", "progress_m", "retreat_m", "arrived_m")
"""The consent rules' distances, metres of vision's distance (camera to torso)."""


@dataclass(frozen=True)
class HugRules:
    """Timings, the beyond-the-paper conveniences and the safety rules.

    ``HugRules.paper()`` is v3.0 as published for the conveniences (re-grip guard, invitation
    and contact timeouts, perception staleness); the safety rules below (release retries, the
    way out of FAULT, the closing timeout, status staleness) are not conveniences and stay on
    in paper mode too: v3.0 had no answer to these failures at all.

    regrip_guard_s: a contact-off shorter than this does not release (paper §10 future work:
        "if the pressure decreases and increases again quickly, the robot should not release").
        Default 0.5 s: lifting the hands and putting them back to re-grip takes a few hundred
        milliseconds, while half a second is the most extra hold we accept for someone who
        really let go; it is small next to the seconds the speed-limited JACO arms take to
        open, and a lean-back (arm torque release) is never delayed. 0 = release at once.
    invite_timeout_s: nobody approaches within this → arms to rest, back to idle (0 = wait
        forever, as v3.0 did).
    end_invite_on_user_gone: the invited user disappears → arms to rest (False = v3.0).
    stale_after_s: during a hug, no perception message for longer than this → release (perception
        runs at about 4.5 Hz, so 1 s is four missed outputs). 0 = never (v3.0).
    contact_timeout_s: arms closed but no contact with a baseline within this → release (nobody
        is there to hug). 0 = wait forever.
    wizard: Wizard-of-Oz mode: no automatic responses (no draws, no proactive gestures); an
        operator's WizardTrigger chooses them.

    Consent and identity (``approach.py``; the paper, §06 and §10, only says "wait until the
    user starts walking in" and that a user may change their mind; distances are vision's,
    camera to torso, where 0.45 m is the torso touching the chest):
    consent_rules: on (ours), acceptance is a sustained walk into reach by the attended track,
        a user who stops, turns away or is replaced before contact sends the arms back to the
        invitation, and heights come from the attended track alone. Off (v3.0): the embrace
        follows the first rising edge of vision's ``approaching`` after the question, heights
        are the last few of anyone.
    reach_m: the embrace starts only once the user is this close while still coming in. 1.1 m
        is 0.65 m in front of the chest, about where the raised forearms' tips are in the
        invitation pose: a walker then arrives in 0.5-2.6 s (1.3-0.25 m/s), well inside the
        5-8 s the arms take to close.
    approach_m: the distance must have fallen this much since the farthest point seen since
        the invitation (a step is not an answer; a 0.2 m step and stop is the case to refuse).
    progress_m: a distance this much below the nearest seen so far counts as coming closer
        (above the depth estimate's jitter of a few centimetres; a 0.25 m/s walker makes it
        every 0.2 s).
    stall_s: while closing, no progress for this long is a stop (a changed mind): arms back
        to the invitation. 1.5 s is six frames of a slow walker's progress missed.
    retreat_m: the distance rising this far above the nearest seen is turning away.
    arrived_m: a user this close (or last seen this close and then lost from view) has
        arrived: standing still there is waiting for the arms, not a change of mind.

    Safety rules (message time, checked on Ticks where noted):
    closing_timeout_s: no ``closed`` from the arms this long after the embrace began → release
        (closing takes about 5-8 s in simulation; 20 s leaves room for slow, careful arms).
    release_retry_s: in RELEASING, re-send the release this often (Ticks) until answered.
    release_ack_timeout_s: no ``released``/``at_rest`` this long after the release → FAULT
        (``release_unacknowledged``).
    fault_retry_s: in FAULT, re-send the release this often (Ticks) until ``at_rest``.
    fault_hold_s: FAULT lasts at least this long, so a flapping cause cannot bounce the robot
        between FAULT and IDLE at Tick rate.
    status_stale_s: while holding, a service of ``hold_needs`` whose status (1 Hz) was seen and
        then stays silent longer than this releases (``stale:<service>``): its worker may be
        frozen even though its liveliness token lives on. Also: no invitation while one is silent.
    heartbeat_stale_s: the same for a ``hold_needs`` service's Heartbeat, for those that send
        one: perception does (10 Hz while it classifies chest samples), so a frozen perception
        or a silent chest board is let go of within half a second, baseline taken or not.
    hold_needs: the services whose statuses (and heartbeats) are watched that way.
    """

    ignore_s: float = 2.5
    proactive_hold_s: float = 1.5
    height_samples: int = 5
    invite_text: str = INVITE_TEXT
    regrip_guard_s: float = 0.5
    invite_timeout_s: float = 30.0
    end_invite_on_user_gone: bool = True
    stale_after_s: float = 1.0
    contact_timeout_s: float = 10.0
    wizard: bool = False
    closing_timeout_s: float = 20.0
    release_retry_s: float = 0.5
    release_ack_timeout_s: float = 3.0
    fault_retry_s: float = 1.0
    fault_hold_s: float = 1.0
    status_stale_s: float = 2.5
    heartbeat_stale_s: float = 0.5
    hold_needs: tuple[str, ...] = ("sensor", "perception", "arms")
    consent_rules: bool = True
    reach_m: float = 1.1
    approach_m: float = 0.5
    progress_m: float = 0.05
    stall_s: float = 1.5
    retreat_m: float = 0.2
    arrived_m: float = 0.7

    def __post_init__(self) -> None:
        for name in ("ignore_s", "proactive_hold_s", "fault_hold_s", *CONVENIENCES):
            _check_duration(name, getattr(self, name))
        for name in SAFETY_RULES:
            value = getattr(self, name)
            _check_duration(name, value)
            if value == 0:
                raise ValueError(f"{name}: a safety rule cannot be turned off (0)")
        for name in DISTANCES:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name}: {value!r} must be a finite distance > 0 m")
        _check_duration("stall_s", self.stall_s)
        if self.arrived_m >= self.reach_m:
            raise ValueError(f"arrived_m: {self.arrived_m} must be below reach_m {self.reach_m}")
        if self.height_samples < 1:
            raise ValueError(f"height_samples: {self.height_samples} must be at least 1")

    @classmethod
    def paper(cls) -> HugRules:
        """HuggieBot 3.0 as published: no guard, no timeouts, no perception staleness check,
        and the rising edge of ``approaching`` as consent (no reach zone, anyone's heights).

        The safety rules (release retries, leaving FAULT, closing timeout, status staleness)
        keep their defaults: they are safety, not conveniences."""
        return cls(
            regrip_guard_s=0.0,
            invite_timeout_s=0.0,
            end_invite_on_user_gone=False,
            stale_after_s=0.0,
            contact_timeout_s=0.0,
            consent_rules=False,
        )


def _check_duration(name: str, value: float) -> None:
    if not (math.isfinite(value) and value >= 0):
        raise ValueError(f"{name}: {value!r} must be a finite number of seconds >= 0")
