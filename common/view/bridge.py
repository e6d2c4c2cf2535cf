"""What each bus message becomes in Rerun: a list of (entity path, archetype) entries.

No viewer, no bus and no clock here: the caller sets the timelines (the message's ``t``, the
receive time) and logs the entries. A ``Bridge`` keeps what spans and warnings need between
messages: the state each lane shows now, the changes of the true touch (so a chest sample is
coloured by the class that was true at its own ``t``), the services' last counters.

Spans are drawn two ways. On the pressure and mic plots, as in the paper's figures of P8 and
P13, one thick line per class carries the signal while that class is the true touch and NaN
otherwise (a NaN breaks a Rerun line). In the lanes view each lane is a ``StateChange`` entity:
a new state starts a coloured span, the empty state ends it.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Final

import numpy as np
import rerun as rr

from common import jaco
from common.messages import (
    ARMS,
    GESTURES,
    ArmCommand,
    ArmEvent,
    ArmState,
    BehaviorDecision,
    BehaviorState,
    ChestSample,
    ContactEvent,
    DepthFrame,
    GestureEstimate,
    Message,
    PreviewImage,
    SensorStatus,
    ServiceStatus,
    SimTruth,
    Speech,
    UserObservation,
    WizardRequest,
)
from common.view import paths, text

Entry = tuple[str, Any]
"""An entity path and the Rerun archetype to log there."""

TRUTH_HISTORY: Final = 256
"""True-touch changes kept for looking up the class at a chest sample's own time."""
_ENDS_ROBOT_GESTURE: Final = frozenset({"gesture_finished", "released", "at_rest", "fault"})
_QUIET_STATES: Final = frozenset({"starting", "running"})
_COUNTERS: Final = ("handler_errors", "dropped_invalid", "dropped_overflow")


@dataclass(frozen=True)
class Options:
    depth_period_s: float = 0.5
    """At most one depth frame per this many seconds of message time (0: every frame)."""
    depth_step: int = 2
    """Keep every n-th depth pixel in each direction (a full frame is 1.8 MB)."""
    limit_period_s: float = 1.0
    """How often the torque reference lines get a point (they are constant)."""
    arms_3d_period_s: float = 0.05
    """At most one 3D pose of the arms per this many seconds (the arms report at ~50 Hz)."""


def _log(path: str, line: text.Line) -> Entry:
    level, message = line
    return (path, rr.TextLog(message, level=level))


_ARM_COLORS: Final = np.array([paths.ARM_COLORS[arm] for arm in ARMS], dtype=np.uint8)


def arms_3d(angles_deg: np.ndarray[Any, Any]) -> list[Entry]:
    """Both arms by forward kinematics: links as line strips, joints as points (robot frame)."""
    strips = [jaco.arm_points(arm, angles_deg[i]) for i, arm in enumerate(ARMS)]
    joints = np.concatenate([s[::2] for s in strips])
    joint_colors = np.repeat(_ARM_COLORS, len(strips[0][::2]), axis=0)
    return [
        (paths.ARMS_3D, rr.LineStrips3D(strips, radii=0.03, colors=_ARM_COLORS, labels=ARMS)),
        (paths.JOINTS_3D, rr.Points3D(joints, radii=0.04, colors=joint_colors)),
    ]


def _person_3d(distance_m: float, height_m: float | None) -> Any:
    """The attended person as a wireframe box standing ``distance_m`` in front (approximate:
    the camera's distance, seen from above the robot's face)."""
    tall = height_m if height_m is not None else 1.7
    return rr.Boxes3D(
        centers=[distance_m + 0.12, 0.0, tall / 2],
        half_sizes=[0.12, 0.22, tall / 2],
        colors=(120, 200, 255),
        labels=f"{tall:.2f} m" if height_m is not None else None,
        fill_mode="MajorWireframe",
    )


class Bridge:
    """Turns messages into entries; one per view, fed in arrival order."""

    def __init__(self, options: Options | None = None) -> None:
        self.options = options or Options()
        self._lanes: dict[str, str] = {}
        self._truth_t: list[float] = []
        self._truth: list[str] = []
        self._depth_t = -math.inf
        self._limits_t = -math.inf
        self._arms_3d_t = -math.inf
        self._user_present: bool | None = None
        self._sensor: SensorStatus | None = None
        self._services: dict[str, ServiceStatus] = {}
        self._handlers: dict[type[Message], Callable[[Any], list[Entry]]] = {
            ChestSample: self._chest,
            GestureEstimate: self._gesture,
            ContactEvent: self._contact,
            BehaviorState: self._behavior_state,
            BehaviorDecision: lambda m: [_log(paths.LOG_BEHAVIOR, text.decision(m))],
            Speech: lambda m: [_log(paths.LOG_SPEECH, text.speech(m))],
            WizardRequest: lambda m: [_log(paths.LOG_BEHAVIOR, text.wizard(m))],
            ArmCommand: lambda m: [_log(paths.LOG_COMMANDS, text.arm_command(m))],
            ArmEvent: self._arm_event,
            ArmState: self._arm_state,
            DepthFrame: self._depth,
            UserObservation: self._user,
            PreviewImage: self._preview,
            SensorStatus: self._sensor_status,
            ServiceStatus: self._service_status,
            SimTruth: self._sim_truth,
        }

    # ---------------------------------------------------------------------------- public
    def static(self) -> list[Entry]:
        """Styles and configuration, logged once as static data."""
        classes = [paths.GESTURE_COLORS[g] for g in GESTURES]
        out: list[Entry] = [
            (paths.PRESSURE, rr.SeriesLines(colors=paths.SIGNAL_COLOR, names="pressure (Pa)")),
            (paths.MIC, rr.SeriesLines(colors=paths.SIGNAL_COLOR, names="mic (ADC counts)")),
            (paths.PROBABILITIES, rr.SeriesLines(colors=classes, names=GESTURES, widths=2.0)),
            (paths.WORLD, rr.ViewCoordinates.RIGHT_HAND_Z_UP),
        ]
        true = list(paths.TRUE_COLORS)
        for path in (paths.PRESSURE_TRUE, paths.MIC_TRUE):
            names = [f"true {c}" for c in true]
            colors = list(paths.TRUE_COLORS.values())
            out.append((path, rr.SeriesLines(colors=colors, names=names, widths=6.0)))
        actions = rr.StateConfiguration(
            values=list(paths.ACTION_COLORS), colors=list(paths.ACTION_COLORS.values())
        )
        out.append((paths.LANE_TRUE, actions))
        for lane in paths.GESTURE_LANES:
            out.append((lane, rr.StateConfiguration(values=GESTURES, colors=classes)))
        for arm in ARMS:
            joints = [f"{arm} j{i + 1}" for i in range(jaco.JOINTS)]
            for path in (paths.angles(arm), paths.torques(arm)):
                out.append((path, rr.SeriesLines(colors=paths.JOINT_COLORS, names=joints)))
        limits = sorted(paths.LIMIT_COLORS)
        out.append(
            (
                paths.TORQUE_LIMITS,
                rr.SeriesLines(
                    colors=[paths.LIMIT_COLORS[v] for v in limits * 2],
                    names=[f"{s}{v:.0f} Nm" for s in "+-" for v in limits],
                    widths=1.0,
                ),
            )
        )
        return out

    def entries(self, msg: Message) -> list[Entry]:
        """What ``msg`` adds to the view (nothing for kinds the view does not show)."""
        handler = self._handlers.get(type(msg))
        return handler(msg) if handler is not None else []

    def liveliness(self, service: str, alive: bool) -> list[Entry]:
        return [_log(paths.LOG_SERVICES, text.alive(service, alive))]

    def true_label_at(self, t: float) -> str | None:
        """The true label at time ``t`` (None before the first truth, and with hands off)."""
        i = bisect.bisect_right(self._truth_t, t) - 1
        return self._truth[i] or None if i >= 0 else None

    # --------------------------------------------------------------------------- helpers
    def _lane(self, path: str, state: str) -> list[Entry]:
        """A span starts when the state changes; the empty state ends it."""
        if self._lanes.get(path, "") == state:
            return []
        self._lanes[path] = state
        return [(path, rr.StateChange(state=state))]

    def _on_classes(self, t: float, value: float) -> list[float]:
        true = self.true_label_at(t)
        return [value if c == true else math.nan for c in paths.TRUE_COLORS]

    # -------------------------------------------------------------------------- handlers
    def _chest(self, m: ChestSample) -> list[Entry]:
        out: list[Entry] = [
            (paths.PRESSURE, rr.Scalars([m.pressure_pa])),
            (paths.MIC, rr.Scalars([float(m.mic)])),
        ]
        if self._truth_t:
            out.append((paths.PRESSURE_TRUE, rr.Scalars(self._on_classes(m.t, m.pressure_pa))))
            out.append((paths.MIC_TRUE, rr.Scalars(self._on_classes(m.t, float(m.mic)))))
        return out

    def _gesture(self, m: GestureEstimate) -> list[Entry]:
        return [
            (paths.PROBABILITIES, rr.Scalars(list(m.probabilities))),
            *self._lane(paths.LANE_DETECTED, m.label),
        ]

    def _contact(self, m: ContactEvent) -> list[Entry]:
        out = [_log(paths.LOG_CONTACT, text.contact(m))]
        out += self._lane(paths.LANE_CONTACT, "contact" if m.on else "")
        if not m.on:  # perception stops classifying: the last class is not held forever
            out += self._lane(paths.LANE_DETECTED, "")
            out.append((paths.PROBABILITIES, rr.Scalars([math.nan] * len(GESTURES))))
        return out

    def _behavior_state(self, m: BehaviorState) -> list[Entry]:
        lane = self._lane(paths.LANE_BEHAVIOR, m.state)
        return [_log(paths.LOG_BEHAVIOR, text.state(m)), *lane] if lane else []

    def _arm_event(self, m: ArmEvent) -> list[Entry]:
        out = [_log(paths.LOG_ARMS, text.arm_event(m))]
        if m.kind == "gesture_started":
            out += self._lane(paths.LANE_ROBOT, str(m.detail.get("gesture", "")))
        elif m.kind in _ENDS_ROBOT_GESTURE:
            out += self._lane(paths.LANE_ROBOT, "")
        return out

    def _arm_state(self, m: ArmState) -> list[Entry]:
        out: list[Entry] = []
        for i, arm in enumerate(ARMS):
            out.append((paths.angles(arm), rr.Scalars(m.angles_deg[i])))
            out.append((paths.torques(arm), rr.Scalars(m.torques_nm[i])))
        if not 0.0 <= m.t - self._limits_t < self.options.limit_period_s:
            self._limits_t = m.t
            limits = sorted(paths.LIMIT_COLORS)
            out.append((paths.TORQUE_LIMITS, rr.Scalars([*limits, *(-v for v in limits)])))
        if not 0.0 <= m.t - self._arms_3d_t < self.options.arms_3d_period_s:
            self._arms_3d_t = m.t
            out += arms_3d(m.angles_deg)
        return out + self._lane(paths.LANE_ARMS, m.phase)

    def _depth(self, m: DepthFrame) -> list[Entry]:
        if 0.0 <= m.t - self._depth_t < self.options.depth_period_s:
            return []
        self._depth_t = m.t
        step = self.options.depth_step
        image = np.ascontiguousarray(m.depth_mm[::step, ::step])
        return [(paths.DEPTH, rr.DepthImage(image, meter=1000.0, colormap="Turbo"))]

    def _user(self, m: UserObservation) -> list[Entry]:
        changed = m.present != self._user_present
        self._user_present = m.present
        if not m.present:
            clear = [
                (paths.USER_BOX, rr.Clear(recursive=False)),
                (paths.USER_3D, rr.Clear(recursive=False)),
            ]
            return [*clear, *self._lane(paths.LANE_USER, "")] if changed else []
        step = self.options.depth_step
        x, y, w, h = (v / step for v in m.bbox)
        label = "\n".join(
            part
            for part in (
                f"{m.height_m:.2f} m tall" if m.height_m is not None else "",
                f"{m.distance_m:.1f} m away" if m.distance_m is not None else "",
            )
            if part
        )
        box = rr.Boxes2D(mins=[x, y], sizes=[w, h], labels=label or None, colors=(255, 255, 255))
        out: list[Entry] = [(paths.USER_BOX, box)]
        if m.distance_m is not None:
            out.append((paths.USER_3D, _person_3d(m.distance_m, m.height_m)))
        where = (
            "personal space" if m.in_personal_space else "approaching" if m.approaching else "seen"
        )
        return out + self._lane(paths.LANE_USER, where)

    def _preview(self, m: PreviewImage) -> list[Entry]:
        media = "image/jpeg" if m.encoding == "jpeg" else "image/png"
        return [(paths.PREVIEW, rr.EncodedImage(contents=m.data.tobytes(), media_type=media))]

    def _sensor_status(self, m: SensorStatus) -> list[Entry]:
        prev, self._sensor = self._sensor, m
        now = (m.connected, m.rate_low, m.rate_high)
        if prev is not None and (prev.connected, prev.rate_low, prev.rate_high) == now:
            return []
        problems = [
            name
            for name, bad in (
                ("not connected", not m.connected),
                ("rate low", m.rate_low),
                ("rate high", m.rate_high),
            )
            if bad
        ]
        if problems:
            line: text.Line = ("WARN", f"chest board: {', '.join(problems)} ({m.rate_hz:.1f} Hz)")
        else:
            line = ("INFO", f"chest board: {m.rate_hz:.1f} Hz on {m.port}")
        return [_log(paths.LOG_SERVICES, line)]

    def _service_status(self, m: ServiceStatus) -> list[Entry]:
        prev = self._services.get(m.service)
        self._services[m.service] = m
        out: list[Entry] = []
        if prev is None or prev.state != m.state:
            level: text.Level = "INFO" if m.state in _QUIET_STATES else "WARN"
            out.append(_log(paths.LOG_SERVICES, (level, f"{m.service}: {m.state}")))
        for name in _COUNTERS:
            new = getattr(m, name) - (getattr(prev, name) if prev is not None else 0)
            if new > 0:
                what = name.replace("_", " ")
                out.append(_log(paths.LOG_SERVICES, ("WARN", f"{m.service}: {new} {what}")))
        return out

    def _sim_truth(self, m: SimTruth) -> list[Entry]:
        if m.label == "touch":
            return self._touch(m)
        if m.label == "visitor":
            stage = m.fields.get("stage")
            lane = self._lane(paths.LANE_VISITOR, str(stage) if stage is not None else "")
            line: text.Line = ("DEBUG", f"visitor {m.fields.get('visitor')}: {stage}")
            return [_log(paths.LOG_SIM, line), *lane] if lane else []
        return []

    def _touch(self, m: SimTruth) -> list[Entry]:
        """The simulator's true touch: ``action`` from ``since`` (its change) on."""
        action = m.fields.get("action")
        action = action if isinstance(action, str) and action in paths.ACTION_COLORS else ""
        since = m.fields.get("since")
        at = m.t
        if isinstance(since, int | float) and not isinstance(since, bool) and since <= m.t:
            at = float(since)
        self._note_truth(at, paths.ACTION_LABELS.get(action, action))
        return self._lane(paths.LANE_TRUE, action)

    def _note_truth(self, t: float, true: str) -> None:
        i = bisect.bisect_right(self._truth_t, t)
        if i > 0 and self._truth[i - 1] == true:
            return
        self._truth_t.insert(i, t)
        self._truth.insert(i, true)
        if len(self._truth_t) > TRUTH_HISTORY:
            del self._truth_t[0], self._truth[0]
