"""``huggiebot operator estop|reset``: a person at the robot stops the arms, or ends a stop.

Both go to the arms on ``arms/operator`` under the operator's identity (on a secure bus, the
``operator`` certificate unless HUGGIEBOT_IDENTITY names another), and wait for the arms'
answer on ``arms/event``: ``stopped`` for an e-stop, ``reset`` for a reset, or ``refused`` with
its reason. An emergency stop latches: the arms open, stay open and refuse every move until
this reset (or the console's reset button). Behavior never ends one (docs/arms.md).

Exit codes: 0 the arms answered as asked, 1 refused or no answer, 2 a usage or bus error.
"""

from __future__ import annotations

import argparse
import sys
import threading
import time
import uuid

import zenoh

from common import access, logs
from common.bus import open_session
from common.codec import DecodeError
from common.config import Source
from common.display import format_message
from common.keys import Keys
from common.messages import ArmCommand, ArmCommandKind, ArmEvent, wire_encoding
from common.runtime import ServiceSettings

ANSWERS = {ArmCommandKind.ESTOP: "stopped", ArmCommandKind.RESET: "reset"}


def configure(parser: argparse.ArgumentParser) -> None:
    parser.description = __doc__.split("\n\n")[1] if __doc__ else ""
    parser.add_argument(
        "action",
        choices=("estop", "reset"),
        help="estop: stop the arms (they open and stay open); reset: end an emergency stop",
    )
    parser.add_argument(
        "--timeout", type=float, default=3.0, help="seconds to wait for the arms' answer (3)"
    )


def run(args: argparse.Namespace, source: Source) -> int:
    settings = ServiceSettings.load(source)
    logs.setup("operator", settings.log)
    if not 0 < args.timeout <= 60:
        print(f"--timeout {args.timeout} is not between 0 and 60 s", file=sys.stderr)
        return 2
    kind = ArmCommandKind(args.action)
    keys = Keys(settings.bus.robot)
    identity = settings.bus.identity or access.OPERATOR
    command = ArmCommand(
        seq=int(time.time() * 1_000_000),
        t=time.time(),
        sender=identity,
        id=f"operator-{kind}-{uuid.uuid4().hex[:8]}",
        kind=kind.value,
        params={},
    )
    answers: list[ArmEvent] = []
    heard = threading.Event()

    def on_event(sample: zenoh.Sample) -> None:
        try:
            event = ArmEvent.decode(bytes(sample.payload.to_bytes()))
        except (DecodeError, ValueError, TypeError):
            return
        if event.command_id == command.id and event.kind in (ANSWERS[kind], "refused"):
            answers.append(event)
            heard.set()

    session = open_session(settings.bus, identity=identity)
    try:
        events = session.declare_subscriber(keys.arms_event, on_event)
        publisher = session.declare_publisher(
            keys.arms_operator, encoding=wire_encoding(ArmCommand)
        )
        time.sleep(0.3)  # let the new publisher meet the arms' subscriber
        publisher.put(command.encode())
        print(format_message(keys.arms_operator, command))
        heard.wait(args.timeout)
        publisher.undeclare()
        events.undeclare()
    finally:
        session.close()
    if not answers:
        print(
            f"no answer from the arms within {args.timeout:g} s: is 'huggiebot arms' running on "
            f"this bus (robot {settings.bus.robot!r})?",
            file=sys.stderr,
        )
        return 1
    answer = answers[0]
    print(format_message(keys.arms_event, answer))
    if answer.kind == "refused":
        print(f"refused: {answer.detail.get('reason')}", file=sys.stderr)
        return 1
    return 0
