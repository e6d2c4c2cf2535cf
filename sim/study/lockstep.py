"""The whole robot in one process, stepped on one simulated clock: no bus, no threads.

Every 10 ms (``step``) the services' pure cores run in the order their shells would:

- vision: the visitor's true place and a noisy single height estimate, as one depth
  detection a frame at ``CAMERA_HZ``, go through vision's own tracker (speed, approach,
  personal space, 5-sample height mean); or, given ``camera`` (a simulated depth camera's
  frame at a time), each frame goes through the whole vision core (segmentation, Eq. 1,
  tracks, attention) and on to behavior as the vision shell's message would;
- perception: the chest samples due by now go through perception's ``ChestStream`` and the
  model's classifier, as ``services/perception/shell.py`` does (contact events, a gesture
  estimate per window, its heartbeat every 0.1 s of sample time);
- behavior: the hug state machine (``services.behavior.core``) hears every event with the time
  it happened, Ticks at ``TICK_HZ`` and the services' 1 Hz statuses; its arm commands go to
  the arm controller at once, and the controller's events come back the same way;
- arms: the hug controller (``services.arms.core.ArmController``) reads the MuJoCo arms'
  joints, and its velocities drive them for the next 10 ms (``sim.arms.world.ArmsWorld``).

Everything the robot does is written to the ``Journal`` with its time; the studies compute
their figures from it. Message time is this clock: a message reaches its listener the moment
it is made, so latencies here are the robot's rules and the arms' motion, not the bus's.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from common.fields import Scalar
from common.messages import ARM_EVENT_KINDS, GESTURES, DepthFrame
from services.arms.core import ArmController, Command, Event, Feedback
from services.arms.limits import ARMS
from services.arms.settings import ArmsSettings
from services.behavior import core, eq3, mapping
from services.behavior import settings as behavior_settings
from services.perception.classify import Classifier
from services.perception.pipeline import pipeline_of
from services.perception.stream import ChestStream, Contact
from services.vision.core import FrameResult, VisionCore
from services.vision.segment import Detection
from services.vision.settings import VisionSettings
from services.vision.tracking import Tracker
from sim.arms.torso import Torso
from sim.arms.world import ArmsWorld

DT = 0.01
"""The arms' control period: the lockstep's step."""
TICK_HZ = 20.0
CAMERA_HZ = 15.0
HEARTBEAT_S = 0.1
STATUS_S = 1.0
STATUS_OF = ("sensor", "perception", "arms")
"""The services whose 1 Hz status the behavior watches while it holds someone."""
MAX_CHAIN = 200
"""Events one step may set off between behavior and arms (a loop would be a bug)."""


@dataclass(frozen=True)
class ArmRecord:
    t: float
    kind: str
    command_id: str
    detail: Mapping[str, Scalar]


@dataclass(frozen=True)
class WindowRecord:
    t: float
    label: str
    probabilities: tuple[float, ...]


@dataclass(frozen=True)
class SeenRecord:
    """Vision's attended person in one frame (track -1: nobody), where vision places them."""

    t: float
    track_id: int
    x_m: float | None
    z_m: float | None
    height_m: float | None
    approaching: bool


@dataclass
class Journal:
    """What the robot did, in time order per kind."""

    contacts: list[tuple[float, bool, bool]] = field(default_factory=list)
    """(t, on, baseline taken) of every perception contact event."""
    windows: list[WindowRecord] = field(default_factory=list)
    decisions: list[core.Decision] = field(default_factory=list)
    states: list[core.StateChanged] = field(default_factory=list)
    speech: list[core.Say] = field(default_factory=list)
    answers: list[core.Answer] = field(default_factory=list)
    commands: list[core.MoveArms] = field(default_factory=list)
    seen: list[SeenRecord] = field(default_factory=list)
    """With a camera: whom vision attended, frame by frame."""
    arms: list[ArmRecord] = field(default_factory=list)


@dataclass(frozen=True)
class Sight:
    """What the camera would see of the visitor now: where they stand and a single height
    estimate (Eq. 1's noise included), or nobody."""

    x_m: float
    z_m: float
    height_m: float | None


class LockstepRobot:
    """Perception, vision, behavior and the arms of one robot, driven by ``step``."""

    def __init__(
        self,
        classifier: Classifier | None,
        *,
        seed: int,
        wizard: bool = False,
        t0: float = 0.0,
        arms_settings: ArmsSettings | None = None,
        camera: Callable[[float], DepthFrame] | None = None,
        behavior: behavior_settings.BehaviorSettings | None = None,
        vision: VisionSettings | None = None,
    ) -> None:
        self.now = t0
        self.camera = camera
        self.vision = VisionCore(vision or VisionSettings())
        self.classifier = classifier
        self.pipeline = None if classifier is None else pipeline_of(classifier.model.meta)
        self.stream = None if self.pipeline is None else ChestStream(self.pipeline.stream())
        self.tracker = Tracker(vision or VisionSettings())
        prepared = behavior_settings.prepare(
            behavior or behavior_settings.BehaviorSettings(seed=seed, wizard=wizard)
        )
        self.behavior = core.Behavior(prepared.model, prepared.rules, prepared.seed, t0)
        self.model = prepared.model
        self.world = ArmsWorld(None, seed=seed)
        self.arms = ArmController(arms_settings or ArmsSettings(), t0)
        self._feedback = self.world.joint_state()
        """The joints as the driver last reported them: read after each physics step, as the
        arm simulator publishes them (a torso placed between steps shows in the next one)."""
        self.journal = Journal()
        self.ready = False
        self._events: deque[core.Event] = deque()
        self._commands = 0
        self._frames = 0
        self._seq = 0
        self._next_tick = t0
        self._next_frame = t0
        self._next_status = t0
        self._last_heartbeat = -np.inf
        self._last_behavior_beat = -np.inf

    # ----------------------------------------------------------------------------- inputs
    def person(self, torso: Torso | None, lean_n: float = 0.0) -> None:
        """The visitor's torso in the arms (None: nobody there) and how hard they lean back."""
        self.world.set_torso(torso)
        self.world.lean(lean_n if torso is not None else 0.0)

    def chest(self, t: float, pressure_pa: float, mic: int) -> None:
        """One chest sample, as the board sends it, through perception."""
        if self.stream is None or self.classifier is None:
            raise ValueError("this robot has no gesture model: it feels nothing")
        self._seq += 1
        for out in self.stream.feed(self._seq, t, pressure_pa, float(mic)):
            if isinstance(out, Contact):
                taken = out.baseline_pa is not None
                self.journal.contacts.append((out.t, out.on, taken))
                self._events.append(
                    core.ContactOn(out.t, has_baseline=taken) if out.on else core.ContactOff(out.t)
                )
                continue
            context = np.asarray([out.context], dtype=np.float64) if out.context else None
            (est,) = self.classifier.classify(out.samples[None], context)
            self.journal.windows.append(WindowRecord(out.t, est.label, est.probabilities))
            probs: dict[str, float] = dict(zip(GESTURES, est.probabilities, strict=True))
            label = est.label
            if not eq3.is_gesture(label):
                raise ValueError(f"the classifier named {label!r}, not one of {eq3.GESTURES}")
            self._events.append(core.GestureDetected(out.t, label, probs))
        if not 0.0 <= t - self._last_heartbeat < HEARTBEAT_S:
            self._last_heartbeat = t
            self._events.append(core.HeartbeatSeen(t, "perception"))

    def operator(self, action: core.WizardAction) -> None:
        """A Wizard-of-Oz operator's request, now."""
        self._events.append(core.WizardTrigger(self.now, action, "study"))

    # ------------------------------------------------------------------------------ steps
    def step(self, sight: Sight | None) -> None:
        """One 10 ms period: the camera if a frame is due, the timers, behavior, the arms."""
        now = self.now
        if now >= self._next_frame:
            self._next_frame += 1.0 / CAMERA_HZ
            if self.camera is not None:
                self._events.append(self._look(now, self.camera(now)))
            else:
                self._events.append(self._observe(now, sight))
        if now >= self._next_status:
            self._next_status += STATUS_S
            self._events.extend(core.StatusSeen(now, name) for name in STATUS_OF)
        if not self.ready and self.arms.phase == "rest":
            self.ready = True
            self._events.append(core.ServicesReady(now))
        if now >= self._next_tick:
            self._next_tick += 1.0 / TICK_HZ
            self._events.append(core.Tick(now))
        self._run_behavior()
        if now - self._last_behavior_beat >= HEARTBEAT_S - 1e-6:
            self._last_behavior_beat = now
            self.arms.heartbeat(now)
        state = self._feedback
        out = self.arms.step(now, Feedback(state.angles_deg, state.torques_nm, (0.0, 0.0)))
        velocities = out.velocities_dps if out.send else np.zeros_like(out.velocities_dps)
        for i, arm in enumerate(ARMS):
            self.world.command(arm, velocities[i])
        self.world.step(DT)
        self._feedback = self.world.joint_state()
        self._arm_events(now, out.events)
        self._run_behavior()
        self.now = now + DT

    def _observe(self, t: float, sight: Sight | None) -> core.Event:
        if sight is None:
            self.tracker.update(t, (), [])
        else:
            seen = Detection((0, 0, 0, 0), sight.z_m, sight.x_m, None, None, 0)
            self.tracker.update(t, (seen,), [sight.height_m])
        tracks = [tr for tr in self.tracker.tracks if tr.seen_now]
        if not tracks:
            return core.UserGone(t)
        tr = tracks[0]
        return core.UserSeen(
            t,
            present=True,
            distance_m=tr.z_m,
            height_m=tr.heights.value,
            approaching=tr.approaching,
            in_personal_space=tr.in_personal_space,
            track_id=tr.id,
        )

    def _look(self, t: float, frame: DepthFrame) -> core.Event:
        """One camera frame through the vision core, its message through behavior's mapping."""
        self._frames += 1
        result = self.vision.process(frame)
        if not isinstance(result, FrameResult):
            raise ValueError(f"the vision core refused a simulated frame: {result.detail}")
        obs = result.observation
        view = next((v for v in result.tracks if v.id == obs.track_id), None)
        self.journal.seen.append(
            SeenRecord(
                t,
                obs.track_id if obs.present else -1,
                view.x_m if view is not None else None,
                obs.distance_m,
                obs.height_m,
                obs.approaching,
            )
        )
        return mapping.user_event(obs.message(self._frames))

    def _run_behavior(self) -> None:
        for _ in range(MAX_CHAIN):
            if not self._events:
                return
            event = self._events.popleft()
            for command in self.behavior.handle(event):
                self._record(command)
        raise RuntimeError(f"more than {MAX_CHAIN} events in one step: a loop")

    def _record(self, c: core.Command) -> None:
        j = self.journal
        match c:
            case core.MoveArms():
                j.commands.append(c)
                self._commands += 1
                cmd = Command(f"b{self._commands}", str(c.kind), dict(c.params))
                self._arm_events(self.now, self.arms.command(cmd, self.now))
            case core.Say():
                j.speech.append(c)
            case core.StateChanged():
                j.states.append(c)
            case core.Decision():
                j.decisions.append(c)
            case core.Answer():
                j.answers.append(c)

    def _arm_events(self, t: float, events: list[Event]) -> None:
        for e in events:
            self.journal.arms.append(ArmRecord(t, e.kind, e.command_id, dict(e.detail)))
            kind = next((k for k in ARM_EVENT_KINDS if k == e.kind), None)
            if kind is None:
                raise ValueError(f"arm event kind {e.kind!r} is unknown to the behavior core")
            self._events.append(core.ArmsReport(t, kind, dict(e.detail)))

    @property
    def phase(self) -> core.Phase:
        return self.behavior.state.phase

    def touching(self) -> bool:
        """Whether an arm touches the visitor now."""
        return bool(self.world.touches())
