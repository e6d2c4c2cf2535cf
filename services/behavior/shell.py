"""``huggiebot behavior``: the hug state machine (``core``) on the bus.

The shell subscribes to what the behavior needs (vision/user, perception/contact and
perception/gesture, arms/event, chest/status, and behavior/wizard in Wizard-of-Oz mode),
turns each message into a core event (``mapping``), runs the core and publishes what it
returns: ArmCommands, BehaviorState on every change, a BehaviorDecision for every decision and
Speech (also spoken aloud, ``speech``). It watches the needed services' liveliness tokens:
all alive → ServicesReady; one gone → ServiceLost, and the core releases into a safe fault.

Time: events from messages carry the message's ``t``; Ticks (``tick_hz``) and the liveliness
events carry :class:`mapping.MessageClock`'s "now" (latest message time + monotonic time
elapsed since it arrived), so the core's timers — staleness first — run through silence.
"""

from __future__ import annotations

import argparse
import logging
import secrets
import signal
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any, Literal

from common import logs
from common import messages as msg
from common.config import ConfigError, Source, load, setting
from common.fields import Scalar
from common.keys import check_service_name
from common.runtime import Service, ServiceSettings
from services.behavior import core, eq3, mapping
from services.behavior.speech import Speaker, SpeakMode, SpeechError

log = logging.getLogger("huggiebot.behavior")


@dataclass(frozen=True)
class BehaviorServiceSettings:
    """The ``[behavior]`` section. For the safeguards, none = the mode's default (see docs)."""

    ratings: str | None = setting(
        None, "Eq. 3 ratings file (JSON: ratings, eta, m); none = the packaged paper matrix"
    )
    eta: float | None = setting(None, "override the file's neutral rating eta", lo=0.0, hi=10.0)
    m: float | None = setting(
        None, "override the file's exponent m (0 uniform, 3 the paper, inf always the best)", lo=0
    )
    seed: int | None = setting(
        None, "seed of the response draws; none = a fresh one each start (logged)", lo=0
    )
    needed: tuple[str, ...] = setting(
        ("perception", "vision", "arms"),
        "services that must be alive (liveliness) before inviting; losing one releases",
        check=check_service_name,
    )
    paper_mode: bool = setting(
        False, "HuggieBot 3.0 as published: no re-grip guard, no timeouts, no staleness check"
    )
    regrip_guard_s: float | None = setting(
        None, "a contact-off shorter than this is a re-grip (0 = release at once)", lo=0, hi=5
    )
    invite_timeout_s: float | None = setting(
        None, "lower the arms if nobody approaches within this (0 = wait forever)", lo=0.0
    )
    stale_after_s: float | None = setting(
        None, "release if no perception message for this long in a hug (0 = never)", lo=0.0
    )
    contact_timeout_s: float | None = setting(
        None, "release if no contact comes this long after closing (0 = wait forever)", lo=0.0
    )
    tick_hz: float = setting(20.0, "rate of the core's timer ticks", lo=10.0, hi=1000.0)
    speak: Literal["auto", "espeak", "log"] = setting(
        "auto", "speech: espeak-ng if installed (auto), espeak-ng or fail, or only the log"
    )
    wizard: bool = setting(
        False, "Wizard-of-Oz: no automatic responses; an operator triggers them (huggiebot wizard)"
    )


@dataclass(frozen=True)
class Prepared:
    """Everything the shell needs, validated before the bus is opened."""

    model: eq3.ResponseModel
    ratings: str
    core: core.BehaviorSettings
    seed: int
    needed: tuple[str, ...]
    tick_hz: float
    speak: SpeakMode


def build_model(s: BehaviorServiceSettings) -> eq3.ResponseModel:
    """The ratings file with the eta/m overrides; a bad file fails naming the problem."""
    try:
        model = eq3.load_model(s.ratings or eq3.DEFAULT_RATINGS)
        if s.eta is not None:
            model = replace(model, eta=s.eta)
        if s.m is not None:
            model = replace(model, m=s.m)
    except ValueError as exc:
        raise ConfigError(str(exc)) from None
    return model


def _off(value: float | None, default: float | None) -> float | None:
    """A timeout setting: none = the mode's default, 0 = off (the core's None)."""
    if value is None:
        return default
    return None if value == 0 else value


def core_settings(s: BehaviorServiceSettings) -> core.BehaviorSettings:
    base = core.BehaviorSettings.paper() if s.paper_mode else core.BehaviorSettings()
    try:
        return replace(
            base,
            regrip_guard_s=base.regrip_guard_s if s.regrip_guard_s is None else s.regrip_guard_s,
            invite_timeout_s=_off(s.invite_timeout_s, base.invite_timeout_s),
            stale_after_s=_off(s.stale_after_s, base.stale_after_s),
            contact_timeout_s=_off(s.contact_timeout_s, base.contact_timeout_s),
            wizard=s.wizard,
        )
    except ValueError as exc:
        raise ConfigError(f"behavior: {exc}") from None


def prepare(s: BehaviorServiceSettings) -> Prepared:
    return Prepared(
        model=build_model(s),
        ratings=s.ratings or str(eq3.DEFAULT_RATINGS),
        core=core_settings(s),
        seed=secrets.randbits(32) if s.seed is None else s.seed,
        needed=s.needed,
        tick_hz=s.tick_hz,
        speak=s.speak,
    )


class BehaviorShell:
    """Wires the bus, the core, the clock and the speaker together."""

    def __init__(
        self,
        service: Service,
        prepared: Prepared,
        speaker: Speaker,
        *,
        mono: Callable[[], float] = time.monotonic,
        wall: Callable[[], float] = time.time,
        run_id: str | None = None,
    ) -> None:
        self.service = service
        self.prepared = prepared
        self.speaker = speaker
        self.mono = mono
        self.run = run_id or secrets.token_hex(3)
        start = wall()
        self.clock = mapping.MessageClock(start, mono())
        self.behavior = core.Behavior(prepared.model, prepared.core, prepared.seed, start)
        self.readiness = mapping.Readiness.of(prepared.needed)
        self.chest_problem: str | None = None
        self.last_label: str | None = None
        self.decisions = 0
        self.stop_requested = False
        self._declare(service)

    @property
    def wizard(self) -> bool:
        return self.prepared.core.wizard

    @property
    def phase(self) -> core.Phase:
        return self.behavior.state.phase

    def _declare(self, service: Service) -> None:
        k = service.keys
        self.arms = service.publisher(k.arms_command, msg.ArmCommand)
        self.states = service.publisher(k.behavior_state, msg.BehaviorState)
        self.decision_pub = service.publisher(k.behavior_decision, msg.BehaviorDecision)
        self.say = service.publisher(k.behavior_say, msg.Speech)
        service.subscribe(k.vision_user, msg.UserObservation, self.on_user)
        service.subscribe(k.perception_contact, msg.ContactEvent, self.on_contact)
        service.subscribe(k.perception_gesture, msg.GestureEstimate, self.on_gesture)
        service.subscribe(k.arms_event, msg.ArmEvent, self.on_arm_event)
        service.subscribe(k.chest_status, msg.SensorStatus, self.on_chest_status)
        if self.wizard:
            service.subscribe(k.behavior_wizard, msg.WizardRequest, self.on_wizard)
        service.watch_alive(self.on_alive)
        service.every(1.0 / self.prepared.tick_hz, self.tick)
        service.on_start(self.start)
        service.status_detail = self.detail

    # inputs ------------------------------------------------------------------------------
    def _observe(self, m: msg.Message) -> None:
        self.clock.observe(m.t, self.mono())

    def on_user(self, m: msg.UserObservation, _key: str) -> None:
        self._observe(m)
        self.feed(mapping.user_event(m))

    def on_contact(self, m: msg.ContactEvent, _key: str) -> None:
        self._observe(m)
        log.info("contact %s", "on" if m.on else "off", extra=_fields(baseline=m.baseline_pa))
        self.feed(mapping.contact_event(m))

    def on_gesture(self, m: msg.GestureEstimate, _key: str) -> None:
        self._observe(m)
        if m.label != self.last_label:
            (log.info if self.wizard else log.debug)("gesture detected: %s", m.label)
            self.last_label = m.label
        self.feed(mapping.gesture_event(m))

    def on_arm_event(self, m: msg.ArmEvent, _key: str) -> None:
        self._observe(m)
        level = logging.WARNING if m.kind in ("refused", "fault") else logging.INFO
        log.log(
            level, "arm event %s for %s", m.kind, m.command_id or "-", extra=_fields(**m.detail)
        )
        self.feed(mapping.arm_event(m))

    def on_wizard(self, m: msg.WizardRequest, _key: str) -> None:
        self._observe(m)
        log.info("wizard request %s from %s", m.action, m.operator or "?")
        self.feed(mapping.wizard_event(m))

    def on_chest_status(self, m: msg.SensorStatus, _key: str) -> None:
        self._observe(m)
        problem = mapping.chest_problem(m)
        if problem != self.chest_problem:
            if problem:
                log.warning("chest data unusable: %s", problem)
            else:
                log.info("chest data fine again (%.1f Hz)", m.rate_hz)
            self.chest_problem = problem
        if problem and self.phase in core.HOLDING:
            self.feed(core.StaleInput(m.t, "chest"))

    def on_alive(self, service: str, alive: bool) -> None:
        change = self.readiness.update(service, alive)
        now = self.clock.now(self.mono())
        if change == "ready":
            log.info("every needed service is alive: %s", ", ".join(self.prepared.needed))
            self.feed(core.ServicesReady(now))
        elif change == "lost":
            log.warning("needed service %s is gone", service)
            self.feed(core.ServiceLost(now, service))
        elif service in self.readiness.needed and alive:
            missing = ", ".join(self.readiness.missing)
            log.info("service %s alive; still waiting for %s", service, missing)

    def tick(self) -> None:
        now = self.clock.now(self.mono())
        if self.stop_requested:
            self.let_go(now)
            self.service.stop()
            return
        self.feed(core.Tick(now))

    def request_stop(self) -> None:
        """SIGINT/SIGTERM: let go of anyone held (at the next tick, on the worker), then stop.
        A second signal stops at once."""
        if self.stop_requested:
            self.service.stop()
        self.stop_requested = True

    def let_go(self, now: float) -> None:
        """The behavior is going away: open the arms (or lower an invitation) first."""
        if self.phase in core.HOLDING or self.phase is core.Phase.RELEASING:
            self.send_arm(core.ArmCommand(now, "release", {"reason": "behavior_stopping"}))
        elif self.phase is core.Phase.INVITING:
            self.send_arm(core.ArmCommand(now, "rest", {"reason": "behavior_stopping"}))

    def start(self) -> None:
        p = self.prepared
        log.info(
            "behavior %s mode, run %s, seed %d, ratings %s (eta=%g, m=%g); waiting for %s",
            "wizard" if self.wizard else "autonomous",
            self.run,
            p.seed,
            p.ratings,
            p.model.eta,
            p.model.m,
            ", ".join(p.needed) or "nobody",
        )
        now = self.clock.now(self.mono())
        self.states.put(
            msg.BehaviorState(
                seq=self.states.next_seq(), t=now, state=self.phase.value, reason="start"
            )
        )
        if self.readiness.check():
            self.feed(core.ServicesReady(now))

    # the core and its outputs -----------------------------------------------------------
    def feed(self, event: core.Event) -> None:
        """Run the core; arm commands go out first (the arms are the latency that matters),
        then the records: decisions, state changes, speech, each with its log line."""
        commands = self.behavior.handle(event)
        for command in commands:
            if isinstance(command, core.ArmCommand):
                self.send_arm(command)
        for command in commands:
            if not isinstance(command, core.ArmCommand):
                self.emit(command)

    def emit(self, c: core.Command) -> None:
        match c:
            case core.ArmCommand():
                self.send_arm(c)
            case core.Say():
                self.say.put(mapping.speech_message(c, self.say.next_seq()))
                self.speaker.say(c.text)
            case core.StateChanged():
                self.states.put(mapping.state_message(c, self.states.next_seq()))
                log.info("state %s (%s)", c.state, c.reason)
            case core.Decision():
                self.send_decision(c)
            case core.Refused():
                log.warning("wizard request %s refused: %s", c.action, c.reason)

    def send_arm(self, c: core.ArmCommand) -> None:
        m = mapping.arm_command_message(c, self.arms.next_seq(), self.run)
        self.arms.put(m)
        log.info("arm command %s id=%s", m.kind, m.id, extra=_fields(**m.params))

    def send_decision(self, c: core.Decision) -> None:
        m = mapping.decision_message(c, self.decision_pub.next_seq())
        self.decision_pub.put(m)
        self.decisions += 1
        log.info(
            "decision #%d %s: %s -> %s (u=%.3f)",
            m.index,
            m.mode,
            m.trigger,
            m.chosen,
            m.draw,
            extra=_fields(p=",".join(f"{p:.3f}" for p in m.probabilities)),
        )

    def detail(self) -> dict[str, Scalar]:
        return {
            "phase": str(self.phase),
            "ready": self.readiness.ready,
            "missing": ",".join(self.readiness.missing),
            "mode": "wizard" if self.wizard else "autonomous",
            "run": self.run,
            "seed": self.prepared.seed,
            "decisions": self.decisions,
            "chest": self.chest_problem or "ok",
        }


def _fields(**values: Any) -> dict[str, dict[str, Any]]:
    return {"fields": {k: v for k, v in values.items() if v is not None}}


# ---------------------------------------------------------------------------------- command

_OPTIONS = {
    # option → (setting, help)
    "--ratings": ("ratings", "Eq. 3 ratings file (default: the packaged paper matrix)"),
    "--eta": ("eta", "override the neutral rating eta of the ratings file"),
    "--m": ("m", "override the exponent m of the ratings file (inf: always the best)"),
    "--seed": ("seed", "seed of the response draws (default: fresh, logged)"),
    "--needed": ("needed", "comma-separated services to wait for (perception,vision,arms)"),
    "--regrip-guard-s": ("regrip_guard_s", "re-grip guard, s (0: release at once)"),
    "--invite-timeout-s": ("invite_timeout_s", "invitation timeout, s (0: wait forever)"),
    "--stale-after-s": ("stale_after_s", "perception staleness limit, s (0: never)"),
    "--contact-timeout-s": ("contact_timeout_s", "no contact after closing, s (0: wait forever)"),
    "--tick-hz": ("tick_hz", "timer tick rate, Hz"),
    "--speak": ("speak", "auto, espeak or log"),
}
_FLAGS = {
    "--paper": ("paper_mode", "HuggieBot 3.0 as published: no beyond-paper safeguards"),
    "--wizard": ("wizard", "Wizard-of-Oz mode: an operator triggers the responses"),
}


def configure(parser: argparse.ArgumentParser) -> None:
    parser.description = (
        "The hug state machine and the paper's Eq. 3 response model. 'run' (the default) "
        "starts the service; 'table' prints the Eq. 3 probability table of the ratings file."
    )
    parser.add_argument(
        "action", nargs="?", default="run", choices=("run", "table"), help="run or table"
    )
    for option, (name, help_text) in _OPTIONS.items():
        parser.add_argument(option, dest=name, help=help_text)
    for option, (name, help_text) in _FLAGS.items():
        parser.add_argument(option, dest=name, action="store_const", const="true", help=help_text)


def _source(args: argparse.Namespace, source: Source) -> Source:
    names = [name for name, _ in (*_OPTIONS.values(), *_FLAGS.values())]
    overrides = {n: getattr(args, n) for n in names if getattr(args, n, None) is not None}
    return source.with_section("behavior", overrides)


def run(args: argparse.Namespace, source: Source) -> int:
    source = _source(args, source)
    settings = load(BehaviorServiceSettings, "behavior", source)
    if args.action == "table":
        print(eq3.render_table(build_model(settings)))
        return 0
    service_settings = ServiceSettings.load(source)
    prepared = prepare(settings)
    try:
        speaker = Speaker(prepared.speak)
    except SpeechError as exc:
        raise ConfigError(str(exc)) from None
    logs.setup("behavior", service_settings.log)
    service = Service("behavior", service_settings)
    shell = BehaviorShell(service, prepared, speaker)
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: shell.request_stop())
    return service.run(install_signals=False)
