"""``huggiebot wizard``: the Wizard-of-Oz operator console (the paper's elicitation study).

The operator watches the hug and presses a key for the robot's response; each key publishes a
WizardRequest on ``behavior/wizard``. The behavior service, started with ``--wizard``, turns it
into the arm command under the usual safety rules and publishes a BehaviorDecision with mode
"wizard"; every request is answered on ``behavior/wizard/reply`` (carried out, or refused and
why), and the console prints the answer. A release is carried out in any mode. The console
prints the behavior's state changes and decisions as they happen, and holds the liveliness
token ``alive/wizard`` (so a lab can list "wizard" among the behavior's needed services).
``huggiebot console`` is the same, as a web page.

``--send ACTION`` publishes one request, waits for its answer and exits (for scripts and
tests): 0 when it was carried out, 1 when it was refused (the reason on stderr), when no behavior
listens or when no answer comes within ``--timeout``.
"""

from __future__ import annotations

import argparse
import contextlib
import getpass
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any, TextIO

import zenoh

from common import logs
from common.bus import open_session
from common.codec import DecodeError
from common.config import Source
from common.keys import Keys
from common.messages import (
    WIZARD_ACTIONS,
    BehaviorDecision,
    BehaviorState,
    WizardReply,
    WizardRequest,
)
from common.runtime import ServiceSettings
from services.behavior.core import IN_HUG

HELP = "keys: r rub · p pat · s squeeze · S squeeze start/stop · x release · q quit · ? help"
KEYMAP = {
    "r": "rub",
    "p": "pat",
    "s": "squeeze",
    "x": "release",
    "q": "quit",
    "?": "help",
    "h": "help",
}
WORDS = (*WIZARD_ACTIONS, "quit", "help")
IN_HUG_STATES = frozenset(p.value for p in IN_HUG)
_FLUSH_S = 0.2  # after the last put, before the session closes: let the sample leave


@dataclass
class Keymap:
    """Keys → requests. S starts a squeeze unless the behavior is squeezing, then stops it;
    until the behavior's state has been seen, S simply alternates."""

    phase: str | None = None
    toggled: bool = False

    def action(self, key: str) -> str | None:
        """A request action, 'quit', 'help', or None for a key that means nothing."""
        if key in WORDS:
            return key
        if key == "S":
            squeezing = self.phase == "squeezing" if self.phase is not None else self.toggled
            self.toggled = not squeezing
            return "squeeze_stop" if squeezing else "squeeze_start"
        return KEYMAP.get(key)


def keys_of(line: str) -> list[str]:
    """A typed line: whole words that name an action (``rub``, ``squeeze_start``, ``quit``)
    count as one; anything else is read key by key."""
    out: list[str] = []
    for word in line.split():
        out += [word] if word in WORDS else list(word)
    return out


class Console:
    """Publishes requests and shows what the behavior does."""

    def __init__(
        self, session: zenoh.Session, keys: Keys, operator: str, out: Callable[[str], None]
    ) -> None:
        self.keys = keys
        self.operator = operator
        self.out = out
        self.keymap = Keymap()
        self.seq = 0
        self.replies: dict[int, WizardReply] = {}  # our requests' answers, by number
        self._answered = threading.Condition()
        self.pub = session.declare_publisher(keys.behavior_wizard)
        self.subs = [
            session.declare_subscriber(keys.behavior_state, self._on_state),
            session.declare_subscriber(keys.behavior_decision, self._on_decision),
            session.declare_subscriber(keys.behavior_wizard_reply, self._on_reply),
        ]

    @property
    def listened(self) -> bool:
        status: Any = self.pub.matching_status  # a MatchingStatus (the stub says bool)
        return bool(getattr(status, "matching", status))

    def wait_for_listener(self, timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while not self.listened:
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.02)
        return True

    def send(self, action: str) -> WizardRequest:
        self.seq += 1
        request = WizardRequest(seq=self.seq, t=time.time(), action=action, operator=self.operator)
        self.pub.put(request.encode())
        return request

    def press(self, key: str) -> bool:
        """Handle one key; False when the operator quits."""
        action = self.keymap.action(key)
        if action == "quit":
            return False
        if action == "help" or action is None:
            self.out(HELP)
            return True
        self.send(action)
        self.out(f"→ {action}{self._note(action)}")
        return True

    def _note(self, action: str) -> str:
        """Why the request will probably go nowhere (the behavior's own answer follows)."""
        if not self.listened:
            return "  (nobody listens: start 'huggiebot behavior --wizard')"
        phase = self.keymap.phase
        if phase is not None and phase not in IN_HUG_STATES and action != "release":
            return f"  (the robot is {phase}, not in a hug: it will refuse)"
        return ""

    def close(self) -> None:
        for sub in self.subs:
            sub.undeclare()
        self.pub.undeclare()

    def _on_state(self, sample: zenoh.Sample) -> None:
        with contextlib.suppress(DecodeError):
            m = BehaviorState.decode(sample.payload.to_bytes())
            self.keymap.phase = m.state
            self.out(f"  state {m.state} ({m.reason})")

    def _on_decision(self, sample: zenoh.Sample) -> None:
        with contextlib.suppress(DecodeError):
            m = BehaviorDecision.decode(sample.payload.to_bytes())
            self.out(f"  decision #{m.index} {m.mode}: {m.trigger} -> {m.chosen}")

    def _on_reply(self, sample: zenoh.Sample) -> None:
        with contextlib.suppress(DecodeError):
            m = WizardReply.decode(sample.payload.to_bytes())
            if m.operator != self.operator or not 0 < m.request_seq <= self.seq:
                return  # another operator's
            with self._answered:
                self.replies[m.request_seq] = m
                self._answered.notify_all()
            self.out(f"  {describe(m)}")

    def wait_for_reply(self, seq: int, timeout_s: float) -> WizardReply | None:
        with self._answered:
            self._answered.wait_for(lambda: seq in self.replies, timeout_s)
            return self.replies.get(seq)


def describe(m: WizardReply) -> str:
    """An answer as the operator reads it."""
    if m.accepted:
        return f"{m.action}: carried out" + (f" ({m.reason})" if m.reason else "")
    return f"{m.action} refused: {m.reason}"


def configure(parser: argparse.ArgumentParser) -> None:
    parser.description = (
        "Wizard-of-Oz operator console: press a key to make the robot rub, pat or squeeze "
        "(or hold a squeeze, or release). Needs 'huggiebot behavior --wizard' on the bus. " + HELP
    )
    parser.add_argument("--send", choices=WIZARD_ACTIONS, help="publish one request and exit")
    parser.add_argument("--operator", default=None, help="operator name in the requests")
    parser.add_argument(
        "--timeout",
        type=float,
        default=5.0,
        help="with --send: seconds to wait for a behavior service to listen, and again for "
        "its answer (default 5)",
    )


def _operator(name: str | None) -> str:
    if name:
        return name[:64]
    try:
        return getpass.getuser()[:64]
    except (KeyError, OSError):
        return "operator"


def run(args: argparse.Namespace, source: Source) -> int:
    settings = ServiceSettings.load(source)
    logs.setup("wizard", settings.log)
    session = open_session(settings.bus, identity="wizard")
    console = Console(session, Keys(settings.bus.robot), _operator(args.operator), _print)
    try:
        if args.send:
            return _send_once(console, args.send, args.timeout)
        return _interactive(session, console)
    finally:
        console.close()
        session.close()


def _print(text: str) -> None:
    print(text, flush=True)


def _send_once(console: Console, action: str, timeout_s: float) -> int:
    if not console.wait_for_listener(timeout_s):
        print(
            f"huggiebot wizard: nobody listens on {console.keys.behavior_wizard} after "
            f"{timeout_s:g} s; is 'huggiebot behavior --wizard' running?",
            file=sys.stderr,
        )
        return 1
    request = console.send(action)
    print(f"sent {request.action} (seq {request.seq}, operator {request.operator})")
    reply = console.wait_for_reply(request.seq, timeout_s)
    if reply is None:
        print(f"huggiebot wizard: no answer within {timeout_s:g} s", file=sys.stderr)
        return 1
    if not reply.accepted:
        print(f"huggiebot wizard: {describe(reply)}", file=sys.stderr)
        return 1
    return 0


def _interactive(session: zenoh.Session, console: Console) -> int:
    token = session.liveliness().declare_token(console.keys.alive("wizard"))
    signal.signal(signal.SIGTERM, _interrupt)  # so the terminal is restored on SIGTERM too
    console.out(HELP)
    if not console.wait_for_listener(1.0):
        console.out("no behavior service listens yet: start 'huggiebot behavior --wizard'")
    try:
        for key in _keys(sys.stdin):
            if not console.press(key):
                break
    except KeyboardInterrupt:
        pass
    finally:
        time.sleep(_FLUSH_S)
        token.undeclare()
    return 0


def _interrupt(*_: object) -> None:
    raise KeyboardInterrupt


def _keys(stream: TextIO) -> Iterator[str]:
    """Single key presses from a terminal, or keys and words from piped lines."""
    if not stream.isatty():
        for line in stream:
            yield from keys_of(line)
        return
    with _cbreak(stream):
        while True:
            key = stream.read(1)
            if not key:
                return
            if not key.isspace():
                yield key


@contextlib.contextmanager
def _cbreak(stream: TextIO) -> Iterator[None]:
    import termios
    import tty

    fd = stream.fileno()
    saved: Any = termios.tcgetattr(fd)
    tty.setcbreak(fd)
    try:
        yield
    finally:
        termios.tcsetattr(fd, termios.TCSADRAIN, saved)
