"""``huggiebot console``: the Wizard-of-Oz operator's web page.

The page (``services/console/static``, at ``http://127.0.0.1:8471/``) shows the live hug: the
behavior's state, the user's distance and height, the chest signals and the classifier's
probabilities as small plots, the last decisions; and has a button (and a key) for each of the
operator's requests. A request goes on behavior/wizard as a WizardRequest, exactly as from
``huggiebot wizard``, so the behavior applies the same safety rules; its WizardReply (carried
out, or refused and why) is shown on the page, and a request nobody answers within 2 s is shown
as unanswered. A release is always sent, whatever the page or this service believes.

The emergency stop does not go through behavior: its button puts an ArmCommand (``estop``,
sender ``console``) on arms/operator, straight to the arms, as ``huggiebot operator estop`` does,
and always, whatever the page or this service believes. While behavior's state is ``stopped``
(the stop is latched) the page shows a banner and a Reset button, which asks for a confirmation
before it sends the ``reset``. The arms' answer for the command's id on arms/event (stopped,
reset, or refused and why) is shown on the page.

The page binds to 127.0.0.1 unless ``--http`` names another address, and then only with a token
(``--token``, or ``auto`` for a fresh one): the page's URL carries it, and the WebSocket that
sends requests refuses anyone without it, and any page of another site.
"""

from __future__ import annotations

import argparse
import getpass
import logging
import secrets
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, Final

from common import messages as msg
from common.config import ConfigError, Source
from common.runtime import Service, ServiceSpec
from common.web import ListenError, PageServer, bind, is_loopback, parse_listen
from services.console import pages as pg
from services.console.settings import OPTIONS, ConsoleSettings

STATIC: Final = Path(__file__).with_name("static")
log = logging.getLogger("huggiebot.console")
SPEC = ServiceSpec("console", ConsoleSettings, OPTIONS)


class ConsoleShell:
    """Bus → page (the live hug), page → bus (the operator's requests)."""

    def __init__(self, service: Service, pages: PageServer, operator: str) -> None:
        self.service = service
        self.pages = pages
        self.requests = pg.Requests(operator)
        self.arms_commands = pg.ArmCommands()
        self.chest = pg.ChestBatch()
        self.behavior_alive = False
        self.wizard_mode: bool | None = None
        self.state_seen = False
        self.sent = 0
        self.refused = 0
        self.arms_sent = 0
        k = service.keys
        self.wizard = service.publisher(k.behavior_wizard, msg.WizardRequest, critical=True)
        self.arms = service.publisher(k.arms_operator, msg.ArmCommand, critical=True)
        forward = (
            (k.vision_user, msg.UserObservation, pg.user_page),
            (k.perception_contact, msg.ContactEvent, pg.contact_page),
            (k.perception_gesture, msg.GestureEstimate, pg.gesture_page),
            (k.behavior_decision, msg.BehaviorDecision, pg.decision_page),
        )
        for key, kind, page in forward:
            service.subscribe(key, kind, self._forwarder(page))
        service.subscribe(k.behavior_state, msg.BehaviorState, self.on_state)
        service.subscribe(k.chest_sample, msg.ChestSample, lambda m, _k: self.chest.add(m))
        service.subscribe(k.behavior_wizard_reply, msg.WizardReply, self.on_reply, critical=True)
        service.subscribe(k.arms_event, msg.ArmEvent, self.on_arm_event, critical=True)
        service.subscribe(k.status("behavior"), msg.ServiceStatus, self.on_behavior_status)
        service.watch_alive(self.on_alive, "behavior")
        service.every(0.02, self.take_requests, critical=True)
        service.every(pg.CHEST_BATCH_S, self.flush)
        service.thread(pages.serve, "pages")
        service.on_start(lambda: log.info("console on %s", pages.url()))
        service.on_start(self.greet)
        service.status_detail = self.detail

    def _forwarder(self, page: Callable[[Any], dict[str, Any]]) -> Callable[[Any, str], None]:
        def forward(m: Any, _key: str) -> None:
            self.pages.send(page(m))

        return forward

    def greet(self) -> None:
        self.pages.send(
            {
                "type": "hello",
                "service": "console",
                "robot": self.service.keys.robot,
                "operator": self.requests.operator,
                "actions": list(msg.WIZARD_ACTIONS),
                "wizard_mode": self.wizard_mode,
            }
        )

    def take_requests(self) -> None:
        now = time.time()
        for message in self.pages.take():
            if message.get("type") == "arms":
                self.arms_command(message, now)
            else:
                self.request(message, now)
        for late in self.requests.overdue(now):
            log.warning("request %s (%d) unanswered", late["action"], late["seq"])
            self.pages.send(late)
        for late in self.arms_commands.overdue(now):
            log.warning("%s %s unanswered by the arms", late["command"], late["id"])
            self.pages.send(late)

    def request(self, message: dict[str, Any], now: float) -> None:
        made = self.requests.make(message, now)
        if isinstance(made, str):
            self.refused += 1
            self.pages.send(pg.reply_page(0, str(message.get("action", "?")), False, made))
            return
        self.wizard.put(made)  # always, even with no behavior seen: a release must go out
        self.sent += 1
        log.info("request %s (%d) sent", made.action, made.seq)
        self.pages.send({"type": "sent", "seq": made.seq, "action": made.action})
        if not self.behavior_alive:
            self.pages.send(
                pg.reply_page(made.seq, made.action, False, "no behavior service is running")
            )

    def arms_command(self, message: dict[str, Any], now: float) -> None:
        made = self.arms_commands.make(message, now)
        if isinstance(made, str):
            self.refused += 1
            command = str(message.get("command", "?"))
            self.pages.send(pg.arms_page("", command, "refused", made, final=True))
            return
        self.arms.put(made)  # always: the arms, not this page, decide what a stop or reset does
        self.arms_sent += 1
        log.warning("%s %s (%d) sent to the arms", made.kind, made.id, made.seq)
        text = f"{pg.arms_name(made.kind)} sent to the arms (arms/operator)"
        self.pages.send(pg.arms_page(made.id, made.kind, "sent", text, final=False, seq=made.seq))

    def on_arm_event(self, m: msg.ArmEvent, _key: str) -> None:
        answer = self.arms_commands.answer(m)
        if answer is not None:
            log.info("arms: %s", answer["text"])
            self.pages.send(answer)

    def on_reply(self, m: msg.WizardReply, _key: str) -> None:
        if self.requests.answered(m):
            self.pages.send(pg.reply_page(m.request_seq, m.action, m.accepted, m.reason))

    def on_state(self, m: msg.BehaviorState, _key: str) -> None:
        self.state_seen = True
        self.pages.send(pg.state_page(m))

    def on_behavior_status(self, m: msg.ServiceStatus, _key: str) -> None:
        """Wizard mode, and the phase for a console started after behavior's last change (the
        status is used only until a state message comes, so it never overrides a newer one)."""
        phase = m.detail.get("phase")
        if not self.state_seen and isinstance(phase, str) and m.state == "running":
            reason = "from behavior's status"
            self.pages.send({"type": "state", "state": phase, "reason": reason, "t": m.t})
        mode = m.detail.get("mode")
        wizard = mode == "wizard" if isinstance(mode, str) else None
        if wizard != self.wizard_mode:
            self.wizard_mode = wizard
            self.greet()

    def on_alive(self, _service: str, alive: bool) -> None:
        self.behavior_alive = alive
        if not alive:  # a restarted behavior announces its state; until then, none is known
            self.state_seen = False
        self.pages.send({"type": "bus", "behavior": alive})

    def flush(self) -> None:
        batch = self.chest.flush()
        if batch is not None:
            self.pages.send(batch)

    def detail(self) -> dict[str, Any]:
        c = self.pages.counters
        return {
            "requests_sent": self.sent,
            "requests_refused_here": self.refused,
            "arms_commands_sent": self.arms_sent,
            "pages": c.pages,
            "page_refused": c.refused,
            "page_bad_messages": c.bad_messages,
            "page_dropped": c.dropped,
        }


def _user() -> str:
    try:
        return getpass.getuser()
    except (KeyError, OSError):  # a container's uid with no name
        return "operator"


def configure(parser: argparse.ArgumentParser) -> None:
    parser.description = (
        "The Wizard-of-Oz operator's web page: the live hug (state, user, chest signals, "
        "classifier probabilities, decisions) and a button for each response, sent to "
        "behavior under its safety rules (start it with --wizard for rub/pat/squeeze; release "
        "works in any mode); an emergency stop of the arms, and its reset while one is latched. "
        "Open http://127.0.0.1:8471/ in a browser on this machine."
    )
    SPEC.add_options(parser)


def run(args: argparse.Namespace, source: Source) -> int:
    service, console = SPEC.start(args, source)
    host, port = parse_listen(console.http)
    token = secrets.token_urlsafe(16) if console.token == "auto" else console.token
    if not is_loopback(host) and not token:
        raise ConfigError(
            f"console: serving the page on {console.http} lets other machines move the robot; "
            "give it a token (--token SECRET, or --token auto) or use 127.0.0.1"
        )
    try:
        sock = bind(host, port)
    except ListenError as exc:
        raise ConfigError(f"console: {exc}") from None
    pages = PageServer(STATIC, sock, token=token, keep=("state", "user", "contact", "bus"))
    ConsoleShell(service, pages, (console.operator or f"{_user()}@console")[:64])
    return service.run()
