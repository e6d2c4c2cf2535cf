"""Every message on the bus, defined once.

A message is a frozen dataclass whose fields are declared with a check
(``Annotated[float, Real(0, 1)]``). Building one, in code or from the wire, validates every
field; an invalid value raises DecodeError. On the wire a message is the msgpack array
``[kind, version, seq, t, field...]``: the kind lets tools such as ``huggiebot bus echo``
decode any key, the version lets a service refuse data it does not understand.

``t`` is the source timestamp in seconds (Unix time on the publisher's clock; the sensor maps
the board's clock onto it) and ``seq`` the publisher's sequence number for that key. Logic
timers run on ``t``, so a replay at any speed gives the same decisions.

The file is long on purpose: it is the bus's schema, every message in one place, so that a
reader (or a tool author) sees the whole wire format at once and a change to one message is
reviewed next to the others; the checks themselves live in ``fields``, the encoding in
``codec``.
"""

from __future__ import annotations

import dataclasses
import enum
import typing
from typing import Annotated, Any, ClassVar, Literal, Self, dataclass_transform

import numpy as np

from common import codec
from common.codec import DecodeError
from common.fields import (
    Array,
    Bool,
    Check,
    Int,
    List,
    Mapping,
    Optional,
    Real,
    Scalar,
    Text,
    Tuple,
    check_all,
    one_of,
)

Seq = Annotated[int, Int(0, 2**63 - 1)]
Time = Annotated[float, Real(0.0, 1e11)]

Gesture = Literal["hold", "rub", "pat", "squeeze"]
GESTURES: tuple[Gesture, ...] = typing.get_args(Gesture)
ARMS = ("left", "right")
JOINTS_PER_ARM = 6

_REGISTRY: dict[str, type[Message]] = {}
_LARGEST = 0  # the largest MAX_BYTES of any registered kind: decode_any's default limit
M = typing.TypeVar("M", bound="Message")


class Message:
    """Base of every bus message; subclasses are frozen dataclasses."""

    KIND: ClassVar[str]
    VERSION: ClassVar[int] = 1
    MAX_BYTES: ClassVar[int] = 4096
    _checks: ClassVar[tuple[tuple[str, Check], ...]]
    _names: ClassVar[tuple[str, ...]]

    __slots__ = ()
    seq: int
    t: float

    def __post_init__(self) -> None:
        cls = type(self)
        for (name, check), value in zip(cls._checks, _values(self), strict=True):
            try:
                checked = check(value)
            except DecodeError as exc:
                raise DecodeError(f"{cls.__name__}.{name}: {exc}") from None
            except Exception as exc:  # checks raise only DecodeError; this keeps it so
                raise DecodeError(f"{cls.__name__}.{name}: {type(exc).__name__}: {exc}") from None
            if checked is not value:
                object.__setattr__(self, name, checked)

    def encode(self) -> bytes:
        return codec.pack([self.KIND, self.VERSION, *_values(self)])

    @classmethod
    def decode(cls, payload: bytes) -> Self:
        """Decode and validate one message of this kind; raises only DecodeError."""
        msg = decode_any(payload, max_bytes=cls.MAX_BYTES)
        if not isinstance(msg, cls):
            raise DecodeError(f"expected a {cls.KIND} message, got {msg.KIND}")
        return msg

    def to_dict(self) -> dict[str, Any]:
        return {name: getattr(self, name) for name in type(self)._names}


def _values(msg: Message) -> list[Any]:
    return [getattr(msg, name) for name in type(msg)._names]


def _bind_checks(cls: type[Message]) -> None:
    hints = typing.get_type_hints(cls, include_extras=True)
    checks = []
    for field in dataclasses.fields(cls):  # type: ignore[arg-type]
        meta = [m for m in getattr(hints[field.name], "__metadata__", ()) if isinstance(m, Check)]
        if len(meta) != 1:
            raise TypeError(f"{cls.__name__}.{field.name} needs exactly one check")
        checks.append((field.name, meta[0]))
    cls._checks = tuple(checks)
    cls._names = tuple(name for name, _ in checks)


def message_types() -> dict[str, type[Message]]:
    return dict(_REGISTRY)


def wire_encoding(cls: type[Message]) -> str:
    """The Zenoh encoding of ``cls``'s samples: msgpack, with the kind and version as schema
    (``application/msgpack;huggiebot.<kind>.v<version>``), so a subscriber can tell the kind
    from ``sample.encoding`` without decoding the payload."""
    return f"application/msgpack;huggiebot.{cls.KIND}.v{cls.VERSION}"


def decode_any(payload: bytes, max_bytes: int | None = None) -> Message:
    """Decode a payload of any known kind; raises only DecodeError."""
    try:
        return _decode(payload, max_bytes)
    except DecodeError:
        raise
    except Exception as exc:  # a bug in a check must not let garbage crash a service
        raise DecodeError(f"cannot decode: {type(exc).__name__}: {exc}") from exc


def _decode(payload: bytes, max_bytes: int | None) -> Message:
    limit = max_bytes if max_bytes is not None else _LARGEST
    raw = codec.unpack(payload, max_bytes=limit)
    if not isinstance(raw, list) or len(raw) < 2:
        raise DecodeError("a message is an array [kind, version, fields...]")
    kind, version = raw[0], raw[1]
    cls = _REGISTRY.get(kind) if isinstance(kind, str) else None
    if cls is None:
        raise DecodeError(f"unknown message kind {kind!r}")
    if len(payload) > cls.MAX_BYTES:
        raise DecodeError(f"{kind} payload of {len(payload)} bytes exceeds {cls.MAX_BYTES}")
    if version != cls.VERSION:
        raise DecodeError(f"{kind} schema version {version!r} is not the known {cls.VERSION}")
    if len(raw) - 2 != len(cls._names):
        raise DecodeError(f"{kind} has {len(cls._names)} fields, payload has {len(raw) - 2}")
    values = check_all(cls._checks, raw[2:])
    msg = object.__new__(cls)
    for name, value in zip(cls._names, values, strict=True):
        object.__setattr__(msg, name, value)
    return msg


@dataclass_transform(frozen_default=True)
def _message(cls: type[M]) -> type[M]:
    """Declare a message class: a frozen, slotted dataclass with eager check binding."""
    if "KIND" not in cls.__dict__:
        raise TypeError(f"{cls.__name__} must define KIND")
    if cls.KIND in _REGISTRY:
        raise TypeError(f"message kind {cls.KIND!r} defined twice")
    out = dataclasses.dataclass(frozen=True, slots=True)(cls)
    _bind_checks(out)
    global _LARGEST  # noqa: PLW0603 (kinds register once, at import)
    _REGISTRY[out.KIND] = out
    _LARGEST = max(_LARGEST, out.MAX_BYTES)
    return out


# Numeric arrays accept float32 or float64 on the wire; producers send float64.
_F = ("<f8", "<f4", "float64", "float32")
_JointVector = Array(_F, (JOINTS_PER_ARM,))
_BothArms = Array(_F, (len(ARMS), JOINTS_PER_ARM))
_Prob = Real(0.0, 1.0)


@_message
class ChestSample(Message):
    """One reading of the back chamber: BME680 pressure and MAX4466 peak-to-peak level."""

    KIND = "chest_sample"
    MAX_BYTES = 128
    seq: Seq
    t: Time
    pressure_pa: Annotated[float, Real(30_000.0, 110_000.0)]  # the BME680's rated range
    mic: Annotated[int, Int(0, 1023)]  # 10-bit ADC counts


@_message
class SensorStatus(Message):
    KIND = "sensor_status"
    VERSION = 2
    seq: Seq
    t: Time
    port: Annotated[str, Text(256)]
    connected: Annotated[bool, Bool()]
    rate_hz: Annotated[float, Real(0.0, 10_000.0)]
    rate_low: Annotated[bool, Bool()]
    rate_high: Annotated[bool, Bool()]  # above the band: a board that is not what it claims
    samples: Annotated[int, Int()]
    parse_errors: Annotated[dict[str, Scalar], Mapping()]


@_message
class UserObservation(Message):
    KIND = "user_observation"
    seq: Seq
    t: Time
    present: Annotated[bool, Bool()]
    track_id: Annotated[int, Int(-1, 2**31)]
    distance_m: Annotated[float | None, Optional(Real(0.0, 20.0))]
    height_m: Annotated[float | None, Optional(Real(0.0, 3.0))]
    speed_mps: Annotated[float, Real(-20.0, 20.0)]  # positive = coming closer
    approaching: Annotated[bool, Bool()]
    in_personal_space: Annotated[bool, Bool()]
    bbox: Annotated[tuple[int, ...], Tuple(Int(0, 10_000), 4)]  # x, y, w, h in pixels


@_message
class ContactEvent(Message):
    KIND = "contact_event"
    seq: Seq
    t: Time
    on: Annotated[bool, Bool()]
    baseline_pa: Annotated[float | None, Optional(Real(30_000.0, 110_000.0))]
    baseline_mic: Annotated[float | None, Optional(Real(0.0, 1023.0))]


@_message
class GestureEstimate(Message):
    KIND = "gesture_estimate"
    seq: Seq
    t: Time
    window_end_seq: Annotated[int, Int()]
    label: Annotated[str, one_of(*GESTURES)]
    probabilities: Annotated[tuple[float, ...], Tuple(_Prob, len(GESTURES))]
    latency_ms: Annotated[float, Real(0.0, 1e6)]
    gap: Annotated[bool, Bool()]  # samples were missing inside this window


@_message
class BehaviorState(Message):
    KIND = "behavior_state"
    seq: Seq
    t: Time
    state: Annotated[str, Text(32)]
    reason: Annotated[str, Text(256)]


DECISION_MODES = ("discrete", "modal", "layered", "proactive", "wizard")


@_message
class BehaviorDecision(Message):
    """One drawn response, with everything needed to analyse or replay it (Eq. 3)."""

    KIND = "behavior_decision"
    seq: Seq
    t: Time
    index: Annotated[int, Int()]  # the behavior instance's decision counter
    trigger: Annotated[str, one_of(*GESTURES)]  # the detected user action
    mode: Annotated[str, one_of(*DECISION_MODES)]
    probabilities: Annotated[tuple[float, ...], Tuple(_Prob, len(GESTURES))]  # GESTURES order
    draw: Annotated[float, Real(0.0, 1.0)]  # the uniform number that chose
    chosen: Annotated[str, one_of(*GESTURES)]
    excluded: Annotated[tuple[str, ...], List(one_of(*GESTURES), len(GESTURES))]


WIZARD_ACTIONS = ("rub", "pat", "squeeze", "squeeze_start", "squeeze_stop", "release")


@_message
class WizardRequest(Message):
    """An operator's trigger in Wizard-of-Oz mode (the elicitation study's setup)."""

    KIND = "wizard_request"
    seq: Seq
    t: Time
    action: Annotated[str, one_of(*WIZARD_ACTIONS)]
    operator: Annotated[str, Text(64)]


@_message
class WizardReply(Message):
    """The behavior's answer to one WizardRequest: carried out or refused, and why.

    Every request is answered, so an operator (``huggiebot wizard``, ``huggiebot console``)
    never has to guess; a release is always accepted."""

    KIND = "wizard_reply"
    seq: Seq
    t: Time
    request_seq: Annotated[int, Int()]
    operator: Annotated[str, Text(64)]
    action: Annotated[str, one_of(*WIZARD_ACTIONS)]
    accepted: Annotated[bool, Bool()]
    reason: Annotated[str, Text(256)]


@_message
class Speech(Message):
    KIND = "speech"
    seq: Seq
    t: Time
    text: Annotated[str, Text(500)]


class ArmCommandKind(enum.StrEnum):
    """What an ArmCommand asks for: the one list that behavior sends from and the arms carry
    out (services/arms dispatches on it; a kind without a handler fails its unit test)."""

    REST = "rest"
    INVITE = "invite"
    EMBRACE = "embrace"
    GESTURE = "gesture"
    SQUEEZE_START = "squeeze_start"
    SQUEEZE_STOP = "squeeze_stop"
    RELEASE = "release"
    ESTOP = "estop"
    RESET = "reset"
    """Ends an emergency stop: an operator's act, taken only on ``arms/operator`` (never from
    behavior, never on ``arms/command``)."""


ARM_COMMAND_KINDS: tuple[str, ...] = tuple(k.value for k in ArmCommandKind)
ArmEventKind = Literal[
    "accepted",
    "refused",
    "invite_reached",
    "closed",
    "gesture_started",
    "gesture_finished",
    "released",
    "at_rest",
    "fault",
    "stopped",
    "reset",
]
ARM_EVENT_KINDS: tuple[ArmEventKind, ...] = typing.get_args(ArmEventKind)


class ArmPhase(enum.StrEnum):
    """What the arms are doing (ArmState.phase); the transitions are in services/arms."""

    REST = "rest"
    MOVING = "moving"
    INVITING = "inviting"
    CLOSING = "closing"
    EMBRACED = "embraced"
    GESTURE = "gesture"
    SQUEEZING = "squeezing"
    RELEASING = "releasing"
    STOPPED = "stopped"
    FAULT = "fault"


ARM_PHASES: tuple[str, ...] = tuple(p.value for p in ArmPhase)


@_message
class ArmCommand(Message):
    """``sender`` names who sent it; ``seq`` grows per sender, across its restarts too
    (behavior starts it from its start time in microseconds), so a number is never reused and
    a replayed command is recognisable (services/arms/admission.py)."""

    KIND = "arm_command"
    VERSION = 2
    seq: Seq
    t: Time
    sender: Annotated[str, Text(32)]
    id: Annotated[str, Text(64)]
    kind: Annotated[str, one_of(*ARM_COMMAND_KINDS)]
    params: Annotated[dict[str, Scalar], Mapping()]


@_message
class ArmState(Message):
    KIND = "arm_state"
    MAX_BYTES = 1024
    seq: Seq
    t: Time
    phase: Annotated[str, one_of(*ARM_PHASES)]
    angles_deg: Annotated[np.ndarray[Any, Any], _BothArms]
    torques_nm: Annotated[np.ndarray[Any, Any], _BothArms]


@_message
class ArmEvent(Message):
    KIND = "arm_event"
    seq: Seq
    t: Time
    command_id: Annotated[str, Text(64)]
    kind: Annotated[str, one_of(*ARM_EVENT_KINDS)]
    detail: Annotated[dict[str, Scalar], Mapping()]


@_message
class JointFeedback(Message):
    """What the JACO driver reports for one arm: degrees, degrees/s and newton-metres."""

    KIND = "joint_feedback"
    MAX_BYTES = 512
    seq: Seq
    t: Time
    arm: Annotated[str, one_of(*ARMS)]
    angles_deg: Annotated[np.ndarray[Any, Any], _JointVector]
    velocities_dps: Annotated[np.ndarray[Any, Any], _JointVector]
    torques_nm: Annotated[np.ndarray[Any, Any], _JointVector]


@_message
class JointCommand(Message):
    """A joint velocity command for one arm, as the JACO driver takes it at 100 Hz."""

    KIND = "joint_command"
    MAX_BYTES = 256
    seq: Seq
    t: Time
    arm: Annotated[str, one_of(*ARMS)]
    velocities_dps: Annotated[np.ndarray[Any, Any], _JointVector]


MAX_DEPTH_PIXELS = 1920 * 1080


@_message
class DepthFrame(Message):
    """A depth image in millimetres (uint16, 0 = no reading) with its pinhole intrinsics."""

    KIND = "depth_frame"
    MAX_BYTES = MAX_DEPTH_PIXELS * 2 + 1024
    seq: Seq
    t: Time
    depth_mm: Annotated[
        np.ndarray[Any, Any], Array(("<u2", "uint16"), (None, None), MAX_DEPTH_PIXELS)
    ]
    fx: Annotated[float, Real(1.0, 10_000.0)]
    fy: Annotated[float, Real(1.0, 10_000.0)]
    cx: Annotated[float, Real(0.0, 10_000.0)]
    cy: Annotated[float, Real(0.0, 10_000.0)]


@_message
class SimTruth(Message):
    """What the simulated world really does, for tests and evaluation (never for control)."""

    KIND = "sim_truth"
    seq: Seq
    t: Time
    label: Annotated[str, Text(32)]
    fields: Annotated[dict[str, Scalar], Mapping()]


@_message
class ServiceStatus(Message):
    """A service's health, every status period. Version 2 added ``handler_errors``."""

    KIND = "service_status"
    VERSION = 2
    seq: Seq
    t: Time
    service: Annotated[str, Text(32)]
    state: Annotated[str, Text(32)]
    uptime_s: Annotated[float, Real(0.0, 1e10)]
    received: Annotated[int, Int()]
    published: Annotated[int, Int()]
    dropped_invalid: Annotated[int, Int()]
    dropped_overflow: Annotated[int, Int()]
    handler_errors: Annotated[int, Int()]  # handlers and timers that raised
    detail: Annotated[dict[str, Scalar], Mapping()]


@_message
class Heartbeat(Message):
    """Proof that a service's logic is working, not only that its process is alive.

    A service publishes it only after its logic has processed events; ``handled`` is how
    many so far, so a listener sees both silence and a logic that stopped counting.
    """

    KIND = "heartbeat"
    MAX_BYTES = 128
    seq: Seq
    t: Time
    service: Annotated[str, Text(32)]
    handled: Annotated[int, Int()]


@_message
class PreviewImage(Message):
    """A small annotated picture for viewers (vision: depth with the people boxed), ~2 Hz."""

    KIND = "preview_image"
    MAX_BYTES = 256 * 1024 + 256
    seq: Seq
    t: Time
    width: Annotated[int, Int(1, 4096)]
    height: Annotated[int, Int(1, 4096)]
    encoding: Annotated[str, one_of("jpeg", "png")]
    data: Annotated[np.ndarray[Any, Any], Array(("<u1", "uint8"), (None,), 256 * 1024)]


@_message
class SimPerson(Message):
    """The simulated person as the arm simulator needs them: torso size and place, leaning.

    gap_m is the space between the robot's chest and the front of the person's torso; lean_n
    the force with which they lean back against the arms (0 = standing).
    """

    KIND = "sim_person"
    MAX_BYTES = 256
    seq: Seq
    t: Time
    present: Annotated[bool, Bool()]
    girth_m: Annotated[float, Real(0.5, 1.6)]
    height_m: Annotated[float, Real(1.0, 2.3)]
    gap_m: Annotated[float, Real(0.0, 1.0)]
    lean_n: Annotated[float, Real(0.0, 2000.0)]
