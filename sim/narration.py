"""What happened in a ``huggiebot sim`` run: one line per event that matters, and a summary.

``Narrator`` is the pure core (no bus, no clock): fed the messages the launcher hears on the
bus, each with its own ``t``, and the supervisor's word on children that exited, it returns
the console lines of the events that matter and keeps a running tally, which ``summary``
sums up (``summary.json``) and ``summary_lines`` prints. The launcher's shell subscribes and
prints (``sim/launch.py``). The lines, stamped with seconds since the start::

     12.0 s  visitor 1 walks in (will lean back)
     20.1 s  hug 1: the arms closed around visitor 1
     24.0 s  hug 1: truth rub
     24.6 s  hug 1: felt rub (truth rub)
     24.7 s  hug 1: robot answers rub with squeeze (layered, p 0.55)
     24.8 s  hug 1: arms squeeze started
     31.2 s  hug 1: released: contact_off (behavior); free 1.3 s after the visitor's wish
     40.0 s  FAULT arms: left_lift is 12.5° from where it is driven for 0.33 s
     41.0 s  perception exited with code 1; restarting (log: .../perception.log)
     45.0 s  perception dropped 3 invalid message(s) (5 in all)
     51.8 s  visitor 2 leaves: the arms never closed

Where each comes from: the truth is the world's own story on sim/truth (label ``touch``: what
the hands do, stamped on the chest samples' clock; label ``visitor``: who is there and when
they want out, ``wish_t``; label ``arms``: the arm simulator's contacts with the torso);
the launcher adds why a visitor left (``VisitorLeft``, from the story's own log);
"felt" is perception's GestureEstimate, told when its label changes; the robot's answers are
BehaviorDecision and the arms' gesture events (in Wizard-of-Oz mode, with the behavior's
answer to each operator request, WizardReply); a release is the arms' ``released`` event of a
hug, its reason the behavior's when the arms only carried out its command, and its time runs
from the visitor's wish to the first moment no arm touches them for ``FREE_HOLD_S``.

With scenario files (``huggiebot sim --scenario``) the truth also names the scenario being
played; each embrace the behavior sends (ArmCommand ``embrace``) is told with its height next
to who was there and how tall they truly are, and kept with the scenario's hugs and releases
as its ``Facts`` (``scenario_facts``), which ``sim/scenario/outcome.py`` holds to the file's
expectation::

     18.4 s  embrace sent at 1.79 m (passer in front 1, walking up, truly 1.65 m)

Detection, per true gesture, against the touch truth: a bout was *felt* (lenient) when a
window ending within it, or up to ``LATE_S`` after, named it; *strict* also counts, against
the gesture, every window that named it during a true hold (once the window lies wholly in
the hold: ``SETTLE_S`` after the hold began). Windows are scored too: of those lying wholly
in a gesture's span, how many named it.
"""

from __future__ import annotations

import bisect
import re
import statistics
from collections import Counter
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

from common.messages import (
    GESTURES,
    ArmCommand,
    ArmEvent,
    BehaviorDecision,
    BehaviorState,
    GestureEstimate,
    Message,
    ServiceStatus,
    SimTruth,
    WizardReply,
)
from services.perception.scoring import truth_class
from sim.scenario.outcome import Embrace, Facts, Released
from sim.touch.labels import Action

FREE_HOLD_S = 0.3
"""No arm touching for this long counts as free (one contact-free reading may be a bounce)."""
LATE_S = 1.0
"""A window ending this long after a bout still speaks of it (perception's latency)."""
SETTLE_S = 1.1
"""The longest window (the paper's 50 samples): a window ending sooner after a change still
holds samples from before it."""
STATUS_FAULT_S = 5.0
"""A fault a service's status names (detail ``fault``) is told once it has lasted this long
and no event of that service said it: the arms waiting for their driver at start-up is
normal for a few seconds, and a reason for never inviting when it lasts."""
NUMBER = re.compile(r"\d+(\.\d+)?")
ARM_REASONS = {"torque": "the user leaned back", "watchdog": "the arms' watchdog"}


@dataclass(frozen=True)
class ChildExit:
    """A child of the launcher exited (the supervisor saw it)."""

    t: float
    name: str
    code: int
    log_path: str
    restarting: bool


@dataclass(frozen=True)
class VisitorLeft:
    """A fact of the story: the visitor turned to leave, and why (the arms opened, nobody
    invited them, the arms never closed, the hug is over)."""

    t: float
    why: str


@dataclass
class Segment:
    """What the hands did from ``start`` to ``end`` (None: still doing it)."""

    action: str
    start: float
    hug: int
    end: float | None = None

    @cached_property
    def gesture(self) -> str | None:
        """The classifier's class of this segment, None with no hands on the back."""
        try:
            act = Action(self.action)
        except ValueError:
            return None
        if not act.has_contact:
            return None
        return truth_class(act.label.text)

    def covers(self, t: float, now: float, after_start: float = 0.0, late: float = 0.0) -> bool:
        end = self.end if self.end is not None else now
        return self.start + after_start <= t <= end + late


@dataclass
class Release:
    hug: int
    reason: str
    by: str  # "behavior" (the arms carried out its release) or "arms" (their own)
    t: float
    wish_t: float | None
    free_t: float | None = None
    scene: int = 0
    """The scenario file being played (from 1; 0: the default story)."""

    @property
    def wish_to_free_s(self) -> float | None:
        if self.free_t is None or self.wish_t is None:
            return None
        return self.free_t - self.wish_t


@dataclass
class Fault:
    t: float
    source: str
    cause: str


@dataclass
class Narrator:
    """The run's story as the bus tells it; ``start_t`` (Unix time) is second 0 of the lines."""

    start_t: float
    now: float = 0.0
    visitor: int = 0
    stage: str = ""
    story_hugs: int = 0
    hug: int = 0
    closed_for: int = 0
    arms_closed: int = 0
    wish_t: float | None = None
    leans_back: bool = False
    segments: list[Segment] = field(default_factory=list)
    windows: list[tuple[float, str]] = field(default_factory=list)
    felt: str = ""
    responses: Counter[tuple[str, str]] = field(default_factory=Counter)
    modes: Counter[str] = field(default_factory=Counter)
    arm_gestures: Counter[str] = field(default_factory=Counter)
    behavior_reason: str = ""
    behavior_state: str = ""
    holding: bool = False
    pending: Release | None = None
    clear_since: float | None = None
    releases: list[Release] = field(default_factory=list)
    faults: list[Fault] = field(default_factory=list)
    dropped: dict[str, int] = field(default_factory=dict)
    dropped_last: dict[str, int] = field(default_factory=dict)
    failed: set[str] = field(default_factory=set)
    status_fault: dict[str, tuple[str, float, bool]] = field(default_factory=dict)
    """Per service: the fault its status names, since when, and whether it was told."""
    scene: int = 0
    scene_name: str = ""
    scene_visitor: int = 0
    true_height_m: float | None = None
    scenes_done: int = 0
    scenes: dict[int, Facts] = field(default_factory=dict)
    """Per scenario file played (from 1): what happened, for its expected outcome."""

    # ----------------------------------------------------------------------------- input
    def hear(self, event: Message | ChildExit | VisitorLeft) -> list[str]:
        """The console lines this message or exit makes (often none)."""
        self.now = max(self.now, event.t)
        match event:
            case SimTruth(label="touch"):
                return self._touch(event)
            case SimTruth(label="visitor"):
                return self._visitor(event)
            case SimTruth(label="arms"):
                return self._arms_truth(event)
            case GestureEstimate():
                return self._gesture(event)
            case BehaviorDecision():
                return self._decision(event)
            case BehaviorState():
                return self._behavior(event)
            case ArmEvent():
                return self._arm_event(event)
            case ArmCommand():
                return self._arm_command(event)
            case ServiceStatus():
                return self._status(event)
            case WizardReply():
                return self._wizard(event)
            case ChildExit():
                return self._exit(event)
            case VisitorLeft():
                return [self._line(event.t, f"visitor {self.visitor} leaves: {event.why}")]
        return []

    def _line(self, t: float, text: str, hug: bool = False) -> str:
        """``hug``: name the hug, if one is on (the story says hugging, or the arms hold)."""
        on = self.hug and (self.stage == "hugging" or self.holding)
        prefix = f"hug {self.hug}: " if hug and on else ""
        return f"{t - self.start_t:7.1f} s  {prefix}{text}"

    def _truth_at(self, t: float) -> str:
        for seg in reversed(self.segments):
            if seg.covers(t, self.now):
                return seg.gesture or "hands off"
        return "hands off"

    def _touch(self, m: SimTruth) -> list[str]:
        f = m.fields
        action, since = str(f.get("action", "")), f.get("since")
        start = float(since) if isinstance(since, int | float) else m.t
        last = self.segments[-1] if self.segments else None
        if last is not None and last.action == action and abs(last.start - start) < 1e-6:
            return []  # the same state again, for a late listener
        if last is None and action == "idle":
            return []
        if last is not None and last.end is None:
            last.end = start
        hug = int(f.get("hug") or 0)
        self.segments.append(Segment(action, start, hug))
        self.hug = max(self.hug, hug)
        if action == "idle" and (last is None or last.hug != hug or last.action == "idle"):
            return []  # a hug's first moment, before the hands land: nothing happened yet
        said = {"idle": "hands off", "regrip": "re-grip (hands off the back a moment)"}
        return [f"{start - self.start_t:7.1f} s  hug {hug}: truth {said.get(action, action)}"]

    def _visitor(self, m: SimTruth) -> list[str]:
        f = m.fields
        number, stage = int(f.get("visitor") or 0), str(f.get("stage", ""))
        self.story_hugs = max(self.story_hugs, int(f.get("hugs") or 0))
        self.hug = max(self.hug, self.story_hugs)
        wish = f.get("wish_t")
        self.wish_t = float(wish) if isinstance(wish, int | float) else None
        out: list[str] = []
        if number and number != self.visitor:
            self.visitor = number
            self.leans_back = bool(f.get("leans_back"))
            style = " (will lean back)" if self.leans_back else ""
            out.append(self._line(m.t, f"visitor {number} walks in{style}"))
        self.stage = stage
        self._scene_truth(f)
        return out

    def _scene_truth(self, f: Mapping[str, object]) -> None:
        scene = f.get("scene")
        if not isinstance(scene, int) or scene <= 0:
            return
        self.scene, self.scene_name = scene, str(f.get("scenario", ""))
        in_scene = f.get("scene_visitor")
        self.scene_visitor = in_scene if isinstance(in_scene, int) else 0
        height = f.get("height_m")
        self.true_height_m = float(height) if isinstance(height, int | float) else None
        done = f.get("scenes_done")
        self.scenes_done = max(self.scenes_done, done if isinstance(done, int) else 0)
        facts = self.scenes.setdefault(scene, Facts())
        facts.visitors = max(facts.visitors, self.scene_visitor)
        if self.stage == "hugging" and self.scene_visitor:
            facts.hugged.add(self.scene_visitor)

    def _arm_command(self, m: ArmCommand) -> list[str]:
        height = m.params.get("height_m")
        if m.kind != "embrace" or not isinstance(height, int | float):
            return []
        truly = f", truly {self.true_height_m:.2f} m" if self.true_height_m else ""
        if self.scene:
            who = f"{self.scene_name} {self.scene_visitor}" if self.scene_visitor else "nobody"
            embrace = Embrace(
                m.t - self.start_t,
                float(height),
                self.scene_visitor,
                self.stage,
                self.true_height_m,
            )
            self.scenes.setdefault(self.scene, Facts()).embraces.append(embrace)
        else:
            who = f"visitor {self.visitor}"
        return [self._line(m.t, f"embrace sent at {height:.2f} m ({who}, {self.stage}{truly})")]

    def scenario_facts(self) -> dict[int, Facts]:
        """Per scenario played (from 1): its facts, releases included."""
        out: dict[int, Facts] = {}
        for scene, facts in self.scenes.items():
            releases = [
                Released(r.reason, r.by, r.wish_to_free_s if r.free_t is not None else None)
                for r in self.releases
                if r.scene == scene
            ]
            out[scene] = Facts(
                facts.visitors,
                set(facts.hugged),
                list(facts.embraces),
                releases,
                finished=scene <= self.scenes_done,
                behavior_releases=list(facts.behavior_releases),
            )
        return out

    def _arms_truth(self, m: SimTruth) -> list[str]:
        touching = int(m.fields.get("touches") or 0) > 0
        if touching:
            self.clear_since = None
            return []
        if self.clear_since is None:
            self.clear_since = m.t
        rel = self.pending
        if rel is None or m.t - self.clear_since < FREE_HOLD_S:
            return []
        rel.free_t = self.clear_since
        self.pending = None
        self.holding = False
        return [self._release_line(rel)]

    def _release_line(self, rel: Release) -> str:
        by = f" ({ARM_REASONS.get(rel.reason, rel.by)})"
        took = rel.wish_to_free_s
        if took is None:
            when = "; the visitor had not asked to leave" if rel.wish_t is None else ""
        elif took >= 0:
            when = f"; free {took:.1f} s after the visitor's wish"
        else:
            when = f"; free {-took:.1f} s before the visitor's wish"
        at = (rel.free_t if rel.free_t is not None else rel.t) - self.start_t
        return f"{at:7.1f} s  hug {rel.hug}: released: {rel.reason}{by}{when}"

    def _gesture(self, m: GestureEstimate) -> list[str]:
        self.windows.append((m.t, m.label))
        if m.label == self.felt:
            return []
        self.felt = m.label
        return [self._line(m.t, f"felt {m.label} (truth {self._truth_at(m.t)})", hug=True)]

    def _decision(self, m: BehaviorDecision) -> list[str]:
        self.responses[(m.trigger, m.chosen)] += 1
        self.modes[m.mode] += 1
        if m.mode == "wizard":
            return [self._line(m.t, f"the operator chose {m.chosen}", hug=True)]
        p = m.probabilities[GESTURES.index(m.chosen)] if m.chosen in GESTURES else 0.0
        text = f"robot answers {m.trigger} with {m.chosen} ({m.mode}, p {p:.2f})"
        return [self._line(m.t, text, hug=True)]

    def _wizard(self, m: WizardReply) -> list[str]:
        answer = "carried out" if m.accepted else f"refused: {m.reason}"
        return [self._line(m.t, f"operator {m.operator} asked {m.action}: {answer}", hug=True)]

    def _behavior(self, m: BehaviorState) -> list[str]:
        was, self.behavior_state = self.behavior_state, m.state
        if m.state == "releasing":
            self.behavior_reason = m.reason
            if self.scene and was != "releasing":
                self.scenes.setdefault(self.scene, Facts()).behavior_releases.append(m.reason)
        if m.state == "fault" and was != "fault":
            self.behavior_reason = m.reason
            self.faults.append(Fault(m.t, "behavior", m.reason))
            return [self._line(m.t, f"FAULT behavior: {m.reason} (it releases and waits)")]
        if was == "fault" and m.state != "fault":
            return [self._line(m.t, f"behavior out of fault: {m.reason}")]
        return []

    def _arm_event(self, m: ArmEvent) -> list[str]:
        d = m.detail
        if m.kind == "closed":
            in_story = self.stage == "hugging" and self.closed_for < self.hug
            self.hug = self.hug if in_story else self.hug + 1
            self.closed_for = self.hug
            self.arms_closed += 1
            self.holding = True
            self.behavior_reason = ""
            return [self._line(m.t, f"the arms closed around visitor {self.visitor}", hug=True)]
        if m.kind == "gesture_started":
            self.arm_gestures["started"] += 1
            held = " (held while the user squeezes)" if d.get("modal") else ""
            return [self._line(m.t, f"arms {d.get('gesture', '?')} started{held}", hug=True)]
        if m.kind == "gesture_finished":
            self.arm_gestures["finished"] += 1
            cut = ", interrupted" if d.get("interrupted") else ""
            if cut:
                self.arm_gestures["interrupted"] += 1
            took = d.get("duration_s")
            after = f" after {float(took):.1f} s" if isinstance(took, int | float) else ""
            return [self._line(m.t, f"arms {d.get('gesture', '?')} finished{after}{cut}", hug=True)]
        if m.kind == "released" and self.holding and self.pending is None:
            arms_reason = str(d.get("reason", ""))
            if arms_reason == "command":
                reason = str(d.get("asked") or self.behavior_reason or "command")
                rel = Release(self.hug, reason, "behavior", m.t, self.wish_t, scene=self.scene)
            else:
                rel = Release(
                    self.hug, arms_reason or "?", "arms", m.t, self.wish_t, scene=self.scene
                )
            self.pending = rel
            self.releases.append(rel)
            return []
        if m.kind == "fault":
            cause = str(d.get("reason", "no reason given"))
            self.faults.append(Fault(m.t, "arms", cause))
            return [self._line(m.t, f"FAULT arms: {cause}")]
        if m.kind == "refused":
            why = d.get("reason") or ", ".join(f"{k}={v}" for k, v in d.items()) or "no reason"
            return [self._line(m.t, f"the arms refused a command: {why}")]
        return []

    def _status(self, m: ServiceStatus) -> list[str]:
        out: list[str] = []
        name, n = m.service, m.dropped_invalid
        last = self.dropped_last.get(name, 0)
        rise = n - last if n >= last else n  # a restarted service counts from 0 again
        self.dropped_last[name] = n
        if rise > 0:
            self.dropped[name] = self.dropped.get(name, 0) + rise
            total = self.dropped[name]
            text = f"{name} dropped {rise} invalid message(s) ({total} in all)"
            out.append(self._line(m.t, text))
        if m.state == "failed" and name not in self.failed:
            self.failed.add(name)
            detail = ", ".join(f"{k}={v}" for k, v in m.detail.items()) or "see its log"
            self.faults.append(Fault(m.t, name, f"failed: {detail}"))
            out.append(self._line(m.t, f"FAULT {name} failed: {detail}"))
        elif m.state != "failed":
            self.failed.discard(name)
        return out + self._status_fault(m)

    def _status_fault(self, m: ServiceStatus) -> list[str]:
        cause = m.detail.get("fault")
        name = m.service
        if not isinstance(cause, str) or not cause:
            self.status_fault.pop(name, None)
            return []
        said, since, told = self.status_fault.get(name, ("", m.t, False))
        if said != cause:
            since, told = m.t, any(f.source == name and f.cause == cause for f in self.faults)
        self.status_fault[name] = (cause, since, told)
        if told or m.t - since < STATUS_FAULT_S:
            return []
        self.status_fault[name] = (cause, since, True)
        self.faults.append(Fault(m.t, name, cause))
        text = f"FAULT {name} (its status, for {m.t - since:.0f} s): {cause}"
        return [self._line(m.t, text)]

    def _exit(self, e: ChildExit) -> list[str]:
        how = f"was killed by signal {-e.code}" if e.code < 0 else f"exited with code {e.code}"
        self.faults.append(Fault(e.t, e.name, how))
        then = "; restarting" if e.restarting else "; it stays down"
        return [self._line(e.t, f"{e.name} {how}{then} (log: {e.log_path})")]

    # ----------------------------------------------------------------------------- summary
    def detection(self) -> dict[str, Any]:
        """Per true gesture: bouts, felt (lenient), strict, and the windows' scores. The
        segments follow each other in time, so each window finds its own by bisection."""
        segs = sorted(self.segments, key=lambda seg: seg.start)
        starts = [seg.start for seg in segs]
        felt_bouts: set[int] = set()
        inside: Counter[str] = Counter()
        right: Counter[str] = Counter()
        said_in_hold: Counter[str] = Counter()
        for t, label in self.windows:
            i = bisect.bisect_right(starts, t) - 1
            if i < 0:
                continue
            seg = segs[i]
            if seg.gesture is not None and seg.covers(t, self.now, SETTLE_S):
                inside[seg.gesture] += 1
                right[seg.gesture] += label == seg.gesture
                if seg.gesture == "hold" and label != "hold":
                    said_in_hold[label] += 1
            for j in range(i, -1, -1):  # this window's segment, or one that ended just before
                if not segs[j].covers(t, self.now, 0.0, LATE_S):
                    break
                if segs[j].gesture == label:
                    felt_bouts.add(j)
        out: dict[str, Any] = {}
        for gesture in GESTURES:
            bouts = [j for j, seg in enumerate(segs) if seg.gesture == gesture]
            felt = sum(j in felt_bouts for j in bouts)
            against = said_in_hold[gesture]
            out[gesture] = {
                "bouts": len(bouts),
                "felt": felt,
                "lenient": _share(felt, len(bouts)),
                "said_during_hold": against,
                "strict": _share(felt, len(bouts) + against),
                "windows": inside[gesture],
                "windows_right": right[gesture],
                "windows_share": _share(right[gesture], inside[gesture]),
            }
        return out

    def summary(self) -> dict[str, Any]:
        by_reason: dict[str, list[Release]] = {}
        for rel in self.releases:
            by_reason.setdefault(rel.reason, []).append(rel)
        chosen: Counter[str] = Counter()
        by_trigger: dict[str, dict[str, int]] = {}
        for (trigger, answer), n in sorted(self.responses.items()):
            chosen[answer] += n
            by_trigger.setdefault(trigger, {})[answer] = n
        causes = _grouped(f"{f.source}: {f.cause}" for f in self.faults)
        return {
            "duration_s": round(self.now - self.start_t, 1) if self.now else 0.0,
            "visitors": self.visitor,
            "hugs": self.story_hugs,
            "arms_closed": self.arms_closed,
            "detection": self.detection(),
            "responses": {
                "chosen": dict(chosen),
                "by_detected": by_trigger,
                "modes": dict(self.modes),
                "arm_gestures": dict(self.arm_gestures),
            },
            "releases": {reason: _times(rels) for reason, rels in sorted(by_reason.items())},
            "release_list": [
                {
                    "hug": r.hug,
                    "reason": r.reason,
                    "by": r.by,
                    "t_s": round(r.t - self.start_t, 2),
                    "wish_to_free_s": _round(r.wish_to_free_s),
                    "free": r.free_t is not None,
                }
                for r in self.releases
            ],
            "faults": dict(causes),
            "fault_list": [
                {"t_s": round(f.t - self.start_t, 2), "source": f.source, "cause": f.cause}
                for f in self.faults
            ],
            "dropped_invalid": dict(sorted(self.dropped.items())),
        }


def summary_lines(summary: dict[str, Any]) -> list[str]:
    """The end summary as the console shows it."""
    s = summary
    out = [
        f"== {s['visitors']} visitor(s), {s['hugs']} hug(s) "
        f"(the arms closed {s['arms_closed']} time(s)) in {s['duration_s']:.0f} s"
    ]
    det = s["detection"]
    felt = [
        f"{g} {d['felt']}/{d['bouts']} felt, "
        f"strict {d['felt']}/{d['bouts'] + d['said_during_hold']}"
        f" (windows {d['windows_right']}/{d['windows']})"
        for g, d in det.items()
        if d["bouts"]
    ]
    out.append("   felt, per true gesture: " + ("; ".join(felt) or "no touch"))
    hold = det.get("hold", {})
    said = {g: d["said_during_hold"] for g, d in det.items() if d["said_during_hold"]}
    if hold.get("windows"):
        alarms = ", ".join(f"{g} {n}" for g, n in said.items()) or "none"
        out.append(f"   during true holds, windows that named a gesture: {alarms}")
    r = s["responses"]
    mix = ", ".join(f"{g} {n}" for g, n in sorted(r["chosen"].items())) or "none"
    out.append(f"   robot's answers: {mix}")
    rel = [
        f"{reason} {v['count']} (wish to free median {_s(v['median_s'])}, max {_s(v['max_s'])}"
        + (f", {v['not_free']} not free at the end" if v["not_free"] else "")
        + ")"
        for reason, v in s["releases"].items()
    ]
    out.append("   releases: " + ("; ".join(rel) or "none"))
    faults = "; ".join(f"{c} ({n}x)" if n > 1 else c for c, n in s["faults"].items()) or "none"
    out.append(f"   faults: {faults}")
    drops = ", ".join(f"{k} {v}" for k, v in s["dropped_invalid"].items()) or "none"
    out.append(f"   invalid messages dropped: {drops}")
    if "run_folder" in s:
        out.append(f"   run folder: {s['run_folder']} (logs, summary.json)")
    return out


def _grouped(causes: Iterable[str]) -> dict[str, int]:
    """Causes counted alike when they differ only in their numbers (``right_lift is 12.2°
    from ...`` and ``... 13.1° ...``), each group named by its first one."""
    first: dict[str, str] = {}
    counts: Counter[str] = Counter()
    for cause in causes:
        shape = NUMBER.sub("#", cause)
        first.setdefault(shape, cause)
        counts[shape] += 1
    return {first[shape]: n for shape, n in counts.items()}


def _times(rels: list[Release]) -> dict[str, Any]:
    took = [t for r in rels if (t := r.wish_to_free_s) is not None]
    return {
        "count": len(rels),
        "median_s": _round(statistics.median(took)) if took else None,
        "max_s": _round(max(took)) if took else None,
        "not_free": sum(r.free_t is None for r in rels),
    }


def _share(n: int, of: int) -> float | None:
    return round(n / of, 3) if of else None


def _round(x: float | None) -> float | None:
    return None if x is None else round(x, 2)


def _s(x: float | None) -> str:
    return "-" if x is None else f"{x:.1f} s"
