"""``huggiebot behavior``: the hug state machine (``core``) on the bus.

The shell subscribes to what the behavior needs (vision/user, perception/contact and
perception/gesture, arms/event, chest/status, every service's status/*, and the operator's
requests on behavior/wizard), turns each message into a core event (``mapping``), runs the core
and publishes what it returns: ArmCommands, BehaviorState on every change, a BehaviorDecision
for every decision, Speech (spoken by ``huggiebot face``, which owns the voice so that the
mouth moves with the sound) and a WizardReply for every operator request (a release is taken
in any mode; the other requests only in Wizard-of-Oz mode). It watches the needed services'
liveliness tokens: all alive → ServicesReady; one gone → ServiceLost, and the core releases
into a safe fault.

Failure. Every handler that feeds the core (vision's excepted), the liveliness watcher and the
tick timer are *critical*: if one raises, the runtime calls :meth:`BehaviorShell.safe_release`
(an ArmCommand ``release {reason: behavior_failure}`` published straight away, without the
core, which may be what is broken) and exits 70 for the supervisor to restart it. After every
Tick the core handled, at most every ``HEARTBEAT_S``, a Heartbeat on ``heartbeat/behavior``
tells the arms that the logic itself works (the status timer alone would not: it keeps running
when every handler raises); the arms' watchdog opens the arms when it stops.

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
from dataclasses import replace
from typing import Final

from common import messages as msg
from common.config import Source
from common.fields import Scalar
from common.messages import ArmCommandKind as Kind
from common.runtime import Service
from common.service_spec import ServiceSpec
from services.behavior import core, eq3, log_lines, mapping, settings

log = logging.getLogger("huggiebot.behavior")

HEARTBEAT_S: Final = 0.1
"""The shortest interval between heartbeats (they follow the Ticks, 20 a second by default)."""
_HEARTBEAT_SLACK_S: Final = 1e-3  # float rounding: two 50 ms Ticks may be 0.0999… s apart
FAILURE_REASON: Final = "behavior_failure"
SPEC: Final = ServiceSpec("behavior", settings.BehaviorSettings, settings.OPTIONS)


class BehaviorShell:
    """Wires the bus, the core and the clock together."""

    def __init__(
        self,
        service: Service,
        prepared: settings.Prepared,
        *,
        mono: Callable[[], float] = time.monotonic,
        wall: Callable[[], float] = time.time,
        run_id: str | None = None,
    ) -> None:
        self.service = service
        self.prepared = prepared
        self.mono = mono
        self.wall = wall
        self.run = run_id or secrets.token_hex(3)
        start = wall()
        self.clock = mapping.MessageClock(start, mono())
        self.behavior = core.Behavior(prepared.model, prepared.rules, prepared.seed, start)
        self.readiness = mapping.Readiness.of(prepared.needed, gated=(core.ARMS_SERVICE,))
        self.chest_problem: str | None = None
        self.last_label: str | None = None
        self.decisions = 0
        self.handled = 0  # events the core has processed without raising
        self.last_heartbeat: float | None = None  # monotonic
        self.stop_requested = False
        self._declare(service)

    @property
    def wizard(self) -> bool:
        return self.prepared.rules.wizard

    @property
    def phase(self) -> core.Phase:
        return self.behavior.state.phase

    def _declare(self, service: Service) -> None:
        """What releases or keeps a person safe is critical (fails the service if it raises);
        vision only starts hugs, so a bug there is logged and the service goes on."""
        k = service.keys
        self.arms = service.publisher(
            k.arms_command,
            msg.ArmCommand,
            critical=True,
            first_seq=mapping.first_command_seq(self.wall()),
        )
        self.heartbeats = service.publisher(k.heartbeat(service.name), msg.Heartbeat, critical=True)
        self.states = service.publisher(k.behavior_state, msg.BehaviorState)
        self.decision_pub = service.publisher(k.behavior_decision, msg.BehaviorDecision)
        self.say = service.publisher(k.behavior_say, msg.Speech)
        self.replies = service.publisher(k.behavior_wizard_reply, msg.WizardReply, critical=True)
        self.request: msg.WizardRequest | None = None  # the one being handled, for its reply
        service.subscribe(k.vision_user, msg.UserObservation, self.on_user)
        service.subscribe(k.perception_contact, msg.ContactEvent, self.on_contact, critical=True)
        service.subscribe(k.perception_gesture, msg.GestureEstimate, self.on_gesture, critical=True)
        service.subscribe(k.arms_event, msg.ArmEvent, self.on_arm_event, critical=True)
        service.subscribe(k.chest_status, msg.SensorStatus, self.on_chest_status, critical=True)
        service.subscribe(k.status(), msg.ServiceStatus, self.on_status, critical=True)
        service.subscribe(
            k.heartbeat("perception"), msg.Heartbeat, self.on_heartbeat, critical=True
        )
        service.subscribe(k.behavior_wizard, msg.WizardRequest, self.on_wizard, critical=True)
        service.watch_alive(self.on_alive, critical=True)
        service.every(1.0 / self.prepared.tick_hz, self.tick, critical=True)
        service.on_failure(self.safe_release)
        service.on_start(self.start)
        service.status_detail = self.detail

    # inputs ------------------------------------------------------------------------------
    def _observe(self, m: msg.Message) -> float:
        """The time the core gets for ``m``: its own ``t``, or the clock's now when the clock
        refuses ``t`` as too far ahead. The event still counts (a contact-off must release),
        but a bad source clock cannot push timers, or a status's freshness, into the future."""
        mono = self.mono()
        if self.clock.observe(m.t, mono):
            return m.t
        return self.clock.now(mono)

    def on_user(self, m: msg.UserObservation, _key: str) -> None:
        t = self._observe(m)
        self.feed(_at(mapping.user_event(m), t))

    def on_contact(self, m: msg.ContactEvent, _key: str) -> None:
        t = self._observe(m)
        log.info(
            "contact %s", "on" if m.on else "off", extra=log_lines.fields(baseline=m.baseline_pa)
        )
        self.feed(_at(mapping.contact_event(m), t))

    def on_gesture(self, m: msg.GestureEstimate, _key: str) -> None:
        t = self._observe(m)
        if m.label != self.last_label:
            (log.info if self.wizard else log.debug)("gesture detected: %s", m.label)
            self.last_label = m.label
        self.feed(_at(mapping.gesture_event(m), t))

    def on_arm_event(self, m: msg.ArmEvent, _key: str) -> None:
        t = self._observe(m)
        level = logging.WARNING if m.kind in ("refused", "fault") else logging.INFO
        log.log(
            level,
            "arm event %s for %s",
            m.kind,
            m.command_id or "-",
            extra=log_lines.fields(**m.detail),
        )
        self.feed(_at(mapping.arm_event(m), t))

    def on_wizard(self, m: msg.WizardRequest, _key: str) -> None:
        t = self._observe(m)
        log.info("wizard request %s from %s", m.action, m.operator or "?")
        self.request = m
        try:
            self.feed(_at(mapping.wizard_event(m), t))
        finally:
            self.request = None

    def answer(self, c: core.Answer) -> None:
        """The operator's reply: what became of their request, and why."""
        m = self.request
        reply = mapping.reply_message(c, self.replies.next_seq(), m)
        self.replies.put(reply)
        if c.accepted:
            log.info("wizard request %s carried out%s", c.action, f": {c.reason}" * bool(c.reason))
        else:
            log.warning("wizard request %s refused: %s", c.action, c.reason)

    def on_chest_status(self, m: msg.SensorStatus, _key: str) -> None:
        """A board unplugged or a rate out of band reaches the core as stale input (it lets
        go of anyone held); every change is logged once."""
        t = self._observe(m)
        problem = mapping.chest_problem(m)
        if problem != self.chest_problem:
            if problem:
                log.warning("chest data unusable: %s", problem)
            else:
                log.info("chest data fine again (%.1f Hz)", m.rate_hz)
            self.chest_problem = problem
        event = mapping.chest_event(m)
        if event is not None:
            self.feed(_at(event, t))

    def on_status(self, m: msg.ServiceStatus, _key: str) -> None:
        """Every service's 1 Hz status, sent by the worker that also handles its messages:
        silence while holding someone means that worker may be stuck. Our own is skipped (it
        would only prove that our status timer runs)."""
        if m.service == self.service.name:
            return
        if m.service in self.prepared.rules.hold_needs:
            self.feed(core.StatusSeen(self._arrival(), m.service))
        if m.service in self.readiness.gated:
            before = self.readiness.waiting.get(m.service)
            change = self.readiness.status(m.service, mapping.arms_problem(m))
            if change == "ready":
                self._ready(self._arrival())
            elif (now := self.readiness.waiting.get(m.service)) != before and now is not None:
                log.info("service %s alive but not ready: %s", m.service, now)

    def on_heartbeat(self, m: msg.Heartbeat, key: str) -> None:
        """Perception's proof that chest samples are being classified right now."""
        t = self._observe(m)
        if m.service in self.prepared.rules.hold_needs and key.endswith(f"/{m.service}"):
            self.feed(core.HeartbeatSeen(t, m.service))

    def _arrival(self) -> float:
        """When a status arrived, on the behavior's clock. A status says "this worker runs
        now" and is stamped on its host's wall clock, so it counts when it comes, not by its
        stamp: a live service beside a replay (the replay's time ahead or behind) is judged by
        what it does, and its stamps never set or drag the message clock."""
        return self.clock.now(self.mono())

    def on_alive(self, service: str, alive: bool) -> None:
        change = self.readiness.update(service, alive)
        now = self.clock.now(self.mono())
        if change == "ready":
            self._ready(now)
        elif change == "lost":
            log.warning("needed service %s is gone", service)
            self.feed(core.ServiceLost(now, service))
        elif service in self.readiness.needed and alive:
            waiting = [f"{n} ({why})" for n, why in self.readiness.waiting.items()]
            log.info(
                "service %s alive; still waiting for %s",
                service,
                ", ".join(self.readiness.missing + waiting),
            )

    def _ready(self, now: float) -> None:
        log.info("every needed service is alive and ready: %s", ", ".join(self.prepared.needed))
        self.feed(core.ServicesReady(now))

    def tick(self) -> None:
        now = self.clock.now(self.mono())
        if self.stop_requested:
            self.let_go(now)
            self.service.stop()
            return
        self.feed(core.Tick(now))
        self.heartbeat()

    def heartbeat(self) -> None:
        """After a Tick the core handled: proof for the arms' watchdog that the logic runs.

        Stamped with this host's clock, as statuses are: it tells the arms about now, not
        about the message time line (which follows a replay's past)."""
        mono = self.mono()
        last = self.last_heartbeat
        if last is not None and mono - last < HEARTBEAT_S - _HEARTBEAT_SLACK_S:
            return
        self.last_heartbeat = mono
        seq = self.heartbeats.next_seq()
        self.heartbeats.put(
            msg.Heartbeat(seq=seq, t=self.wall(), service=self.service.name, handled=self.handled)
        )

    def safe_release(self, why: str) -> None:
        """The runtime's safe action when a critical handler raised: open the arms, without
        the core (it may be what is broken) and with as few moving parts as possible."""
        log.critical("behavior failed (%s): sending release to the arms", why)
        try:
            t = self.clock.now(self.mono())
        except Exception:
            t = self.wall()
        seq = self.arms.next_seq()
        self.arms.put(
            msg.ArmCommand(
                seq=seq,
                t=t,
                sender=mapping.SENDER,
                id=mapping.command_id(self.run, seq),
                kind=Kind.RELEASE.value,
                params={"reason": FAILURE_REASON},
            )
        )

    def request_stop(self) -> None:
        """SIGINT/SIGTERM: let go of anyone held (at the next tick, on the worker), then stop.
        A second signal stops at once."""
        if self.stop_requested:
            self.service.stop()
        self.stop_requested = True

    def let_go(self, now: float) -> None:
        """The behavior is going away: open the arms (or lower an invitation) first."""
        if self.phase in core.HOLDING or self.phase in (core.Phase.RELEASING, core.Phase.FAULT):
            self.send_arm(core.MoveArms(now, Kind.RELEASE, {"reason": "behavior_stopping"}))
        elif self.phase is core.Phase.INVITING:
            self.send_arm(core.MoveArms(now, Kind.REST, {"reason": "behavior_stopping"}))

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
        self.handled += 1
        for command in commands:
            if isinstance(command, core.MoveArms):
                self.send_arm(command)
        for command in commands:
            if not isinstance(command, core.MoveArms):
                self.emit(command)

    def emit(self, c: core.Command) -> None:
        match c:
            case core.MoveArms():
                self.send_arm(c)
            case core.Say():
                self.say.put(mapping.speech_message(c, self.say.next_seq()))
                log.info("speech: %s", c.text)
            case core.StateChanged():
                self.states.put(mapping.state_message(c, self.states.next_seq()))
                log.log(log_lines.state_level(c), "state %s (%s)", c.state, c.reason)
            case core.Decision():
                self.send_decision(c)
            case core.Answer():
                self.answer(c)

    def send_arm(self, c: core.MoveArms) -> None:
        m = mapping.arm_command_message(c, self.arms.next_seq(), self.run)
        self.arms.put(m)
        log.log(
            log_lines.command_level(c, self.phase),
            "arm command %s id=%s",
            m.kind,
            m.id,
            extra=log_lines.fields(**m.params),
        )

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
            extra=log_lines.fields(p=",".join(f"{p:.3f}" for p in m.probabilities)),
        )

    def detail(self) -> dict[str, Scalar]:
        now = self.clock.now(self.mono())
        return {
            "phase": str(self.phase),
            "ready": self.readiness.ready,
            "missing": ",".join(self.readiness.missing),
            "mode": "wizard" if self.wizard else "autonomous",
            "run": self.run,
            "seed": self.prepared.seed,
            "decisions": self.decisions,
            "handled": self.handled,
            "chest": self.chest_problem or "ok",
            "silent": ",".join(core.silent_services(self.behavior.state, now)),
        }


def _at(event: core.Event, t: float) -> core.Event:
    return event if event.t == t else replace(event, t=t)


# ---------------------------------------------------------------------------------- command


def configure(parser: argparse.ArgumentParser) -> None:
    parser.description = (
        "The hug state machine and the paper's Eq. 3 response model. 'run' (the default) "
        "starts the service; 'table' prints the Eq. 3 probability table of the ratings file."
    )
    parser.add_argument(
        "action", nargs="?", default="run", choices=("run", "table"), help="run or table"
    )
    SPEC.add_options(parser)


def run(args: argparse.Namespace, source: Source) -> int:
    if args.action == "table":
        print(eq3.render_table(settings.build_model(SPEC.load(args, source))))
        return 0
    service, section = SPEC.start(args, source)
    shell = BehaviorShell(service, settings.prepare(section))

    def let_go_on_signals() -> None:
        """Replace the runtime's stop-at-once handlers (installed by ``run``, together with
        its fault injection for tests) by ours, which let go of anyone held first."""
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, lambda *_: shell.request_stop())

    service.on_start(let_go_on_signals)
    return service.run()
