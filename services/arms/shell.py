"""``huggiebot arms``: the hug controller at 100 Hz between the behavior service and the arm
driver.

The control loop runs in its own thread (``Service.thread``) on an injectable clock, so it
never waits on the service's worker. The worker's handlers only hand inputs over: commands,
the behavior's status (its heartbeat) and liveliness, and the driver's joint feedback.
Every tick: take the inputs, step the pure controller, send both arms' joint velocities,
publish ArmState (100 Hz) and any ArmEvents.

Watchdog: behavior publishes a Heartbeat (``heartbeat/behavior``, 10 Hz) only after its
logic really processed events, so a behavior whose handlers all fail falls silent even though
its process and its status timer live on; holding someone while behavior is silent for
``watchdog_s``, or its liveliness token vanishes, opens the arms.

Failures: commands and heartbeats come through the runtime's priority inbox (never dropped
behind the 200 Hz feedback) and their handlers are critical; a failing handler or a dying
control thread ends the process with a non-zero code. Either way JointCommands stop, and the
driver, hearing none, opens the arms by itself: the process's death is also a release.
"""

from __future__ import annotations

import argparse
import logging
import queue
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from common.config import Source
from common.fields import Scalar
from common.messages import ArmCommand, ArmEvent, ArmState, Heartbeat
from common.runtime import Service, ServiceSpec
from services.arms import admission
from services.arms.admission import CommandGate
from services.arms.core import ArmController
from services.arms.driver import ArmDriver, BusDriver, combined
from services.arms.interface import Command, Event
from services.arms.limits import ARMS
from services.arms.loop import Clock, FixedRateLoop, MonotonicClock
from services.arms.settings import OPTIONS, ArmsSettings, check

log = logging.getLogger("huggiebot.arms")
BEHAVIOR = "behavior"


SPEC = ServiceSpec("arms", ArmsSettings, OPTIONS, check=check)


def configure(parser: argparse.ArgumentParser) -> None:
    parser.description = (
        "The JACO hug controller: takes ArmCommands on huggiebot/<robot>/arms/command, drives "
        "both arms through driver/arms/<arm>/{feedback,command} at 100 Hz, publishes ArmState "
        "(100 Hz) on arms/state and ArmEvents on arms/event. Settings: [arms] in the config "
        "file or HUGGIEBOT_ARMS_<SETTING> (see 'huggiebot config table')."
    )
    SPEC.add_options(parser)


@dataclass(frozen=True)
class _Input:
    kind: str  # command | heartbeat | behavior_gone
    payload: Any = None
    at: float = 0.0


class ArmsShell:
    """Wires the bus, the driver and the controller together around the control loop."""

    def __init__(
        self,
        service: Service,
        settings: ArmsSettings,
        clock: Clock | None = None,
        driver: ArmDriver | None = None,
    ) -> None:
        self.service = service
        self.settings = settings
        self.clock = clock or MonotonicClock()
        self.driver = driver or BusDriver(service, self.clock)
        self.core = ArmController(settings, self.clock.now())
        self.inputs: queue.SimpleQueue[_Input] = queue.SimpleQueue()
        self.state_pub = service.publisher(service.keys.arms_state, ArmState)
        self.event_pub = service.publisher(service.keys.arms_event, ArmEvent, critical=True)
        self.loop = FixedRateLoop(1.0 / settings.rate_hz, self.tick, self.clock)
        self.last_phase = ""
        self.silent_ticks = 0
        self.gate = CommandGate.of(settings.senders, settings.command_max_age_s)
        self.operator_gate = CommandGate.of(settings.operators, settings.command_max_age_s)
        self.refused_commands = 0
        k = service.keys
        service.subscribe(k.arms_command, ArmCommand, self._on_command, critical=True)
        service.subscribe(k.arms_operator, ArmCommand, self._on_operator, critical=True)
        service.subscribe(k.heartbeat(BEHAVIOR), Heartbeat, self._on_heartbeat, critical=True)
        service.watch_alive(self._on_alive, pattern=BEHAVIOR, critical=True)
        service.thread(self.loop.run, name="arms-control")
        service.status_detail = self.detail

    # worker thread: hand over only ----------------------------------------------------------
    def _on_command(self, msg: ArmCommand, _key: str) -> None:
        self.inputs.put(_Input("command", msg, at=time.time()))

    def _on_operator(self, msg: ArmCommand, _key: str) -> None:
        self.inputs.put(_Input("operator", msg, at=time.time()))

    def _on_heartbeat(self, msg: Heartbeat, _key: str) -> None:
        self.inputs.put(_Input("heartbeat", at=self.clock.now()))

    def _on_alive(self, name: str, alive: bool) -> None:
        if name == BEHAVIOR:
            kind = "heartbeat" if alive else "behavior_gone"
            self.inputs.put(_Input(kind, at=self.clock.now()))

    # control thread -------------------------------------------------------------------------
    def tick(self, now: float) -> None:
        self.service.failpoint("arms-control")
        events: list[Event] = []
        while True:
            try:
                item = self.inputs.get_nowait()
            except queue.Empty:
                break
            if item.kind in ("command", "operator"):
                events += self._command(item.payload, item.at, now, item.kind == "operator")
            elif item.kind == "heartbeat":
                self.core.heartbeat(item.at)
            else:
                log.warning("the behavior service's liveliness token is gone")
                self.core.behavior_lost()
        readings = self.driver.readings()
        out = self.core.step(now, combined(readings, now, self.driver.refused()))
        if out.send:
            for index, arm in enumerate(ARMS):
                self.driver.send(arm, out.velocities_dps[index])
        else:
            self.silent_ticks += 1
        self._publish_state(out.phase, readings)
        for event in events + out.events:
            self._publish_event(event)
        if out.phase != self.last_phase:
            log.info("phase %s", out.phase)
            self.last_phase = str(out.phase)

    def _command(
        self, msg: ArmCommand, received: float, now: float, operator: bool = False
    ) -> list[Event]:
        """Admit (``admission``), then carry out; a refused command never reaches the core, so
        it cannot count as behavior's heartbeat either. An operator's command (``operator``:
        it came on arms/operator) passes the operators' gate, and is no heartbeat."""
        log.info("command %s %s from %s %s", msg.kind, msg.id, msg.sender, dict(msg.params))
        wrong_way = admission.channel_refusal(msg.kind, operator)
        if wrong_way is not None:
            self.refused_commands += 1
            return [Event("refused", msg.id, {"command": msg.kind, "reason": wrong_way})]
        gate = self.operator_gate if operator else self.gate
        verdict = gate.check(msg.sender, msg.seq, msg.t, msg.kind, received)
        if not verdict.take:
            self.refused_commands += 1
            why = verdict.objection or "refused"
            return [Event("refused", msg.id, {"command": msg.kind, "reason": why})]
        if verdict.objection is not None:
            log.warning(
                "%s taken although %s: letting go is always safe", msg.kind, verdict.objection
            )
        command = Command(msg.id, msg.kind, dict(msg.params), sender=msg.sender)
        if operator:
            return self.core.operator_command(command, now)
        return self.core.command(command, now)

    def _publish_state(self, phase: str, readings: dict[str, Any]) -> None:
        if any(arm not in readings for arm in ARMS):
            return
        angles = np.stack([readings[arm].angles_deg for arm in ARMS]).astype(np.float64)
        torques = np.stack([readings[arm].torques_nm for arm in ARMS]).astype(np.float64)
        self.state_pub.put(
            ArmState(
                seq=self.state_pub.next_seq(),
                t=time.time(),
                phase=str(phase),
                angles_deg=angles,
                torques_nm=torques,
            )
        )

    def _publish_event(self, event: Event) -> None:
        level = logging.WARNING if event.kind in ("refused", "fault", "released") else logging.INFO
        log.log(level, "event %s %s %s", event.kind, event.command_id, event.detail)
        self.event_pub.put(
            ArmEvent(
                seq=self.event_pub.next_seq(),
                t=time.time(),
                command_id=event.command_id,
                kind=event.kind,
                detail=event.detail,
            )
        )

    def detail(self) -> dict[str, Scalar]:
        out: dict[str, Scalar] = dict(self.core.summary())
        out.update(self.loop.jitter_ms())
        out["loop_overruns"] = self.loop.overruns
        out["silent_ticks"] = self.silent_ticks
        out["refused_commands"] = self.refused_commands
        return out


def run(args: argparse.Namespace, source: Source) -> int:
    service, settings = SPEC.start(args, source)
    ArmsShell(service, settings)
    return service.run()
