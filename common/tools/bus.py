"""``huggiebot bus``: list live services, echo and publish messages (like ``ros2 topic``)."""

from __future__ import annotations

import argparse
import json
import sys
import time
from typing import Any

from common import access, logs
from common.bus import open_session
from common.codec import DecodeError
from common.config import Source
from common.display import format_message
from common.keys import ROOT, Keys
from common.messages import Message, message_types
from common.runtime import Service, ServiceSettings


def configure(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    ls = sub.add_parser("list", help="list the services alive on the bus (liveliness tokens)")
    ls.add_argument("--all-robots", action="store_true", help="every robot id, not only ours")
    ls.add_argument("--timeout", type=float, default=1.5, help="seconds to wait for answers")

    echo = sub.add_parser(
        "echo",
        help="print decoded messages live, one line each",
        description="Print every message on KEYEXPR, decoded, one line each. A key that does "
        "not start with 'huggiebot/' is taken relative to the robot: 'chest/sample' means "
        "'huggiebot/<robot>/chest/sample'. Wildcards: '*' one chunk, '**' any. Invalid "
        "messages are counted and logged, never printed; a message stamped further than "
        "[runtime] max_skew_s from this host's clock, which services refuse, is printed "
        "marked.",
    )
    echo.add_argument("keyexpr", help="key expression, e.g. chest/sample or 'huggiebot/**'")
    echo.add_argument("--count", type=int, default=0, help="exit after this many (0: never)")
    echo.add_argument("--timeout", type=float, default=0.0, help="exit after S seconds (0: never)")

    pub = sub.add_parser(
        "pub",
        help="publish a message from the command line",
        description="Publish a message: KIND is a message kind (see --list-kinds); FIELD=VALUE "
        "pairs give its fields, VALUE as JSON (text without quotes is taken as text). seq and "
        "t are filled in when left out (seq: microseconds since 1970, so it grows across "
        "runs). Example: huggiebot bus pub arms/command arm_command sender=behavior id=c1 "
        'kind=gesture \'params={"gesture": "rub"}\'',
    )
    pub.add_argument("keyexpr", nargs="?", help="key, relative to the robot unless absolute")
    pub.add_argument("kind", nargs="?", help="message kind")
    pub.add_argument("fields", nargs="*", help="FIELD=VALUE pairs")
    pub.add_argument("--rate", type=float, default=1.0, help="messages per second when --count>1")
    pub.add_argument("--count", type=int, default=1, help="how many to publish")
    pub.add_argument("--list-kinds", action="store_true", help="list message kinds and fields")


def resolve_key(keys: Keys, keyexpr: str) -> str:
    return keyexpr if keyexpr.startswith(ROOT + "/") else f"{ROOT}/{keys.robot}/{keyexpr}"


def run(args: argparse.Namespace, source: Source) -> int:
    settings = ServiceSettings.load(source)
    logs.setup("bus", settings.log)
    if args.action == "list":
        return _list(settings, args)
    if args.action == "echo":
        return _echo(settings, args)
    return _pub(settings, args)


def _list(settings: ServiceSettings, args: argparse.Namespace) -> int:
    keys = Keys.fleet() if args.all_robots else Keys(settings.bus.robot)
    session = open_session(settings.bus)
    try:
        found: dict[str, set[str]] = {}
        replies = session.liveliness().get(keys.alive("*"), timeout=args.timeout)
        for reply in replies:
            if reply.ok is not None:
                parts = str(reply.ok.key_expr).split("/")
                found.setdefault(parts[1], set()).add(parts[-1])
    finally:
        session.close()
    if not any(found.values()):
        print("no live services", file=sys.stderr)
        return 1
    for robot in sorted(found):
        for service in sorted(found[robot]):
            print(f"{robot}\t{service}")
    return 0


def _echo(settings: ServiceSettings, args: argparse.Namespace) -> int:
    tool = Service("echo", settings, announce=False)
    key = resolve_key(tool.keys, args.keyexpr)
    seen = 0
    started = time.monotonic()

    def show(msg: Message, concrete: str) -> None:
        nonlocal seen
        line = format_message(concrete, msg)
        skew = tool.skew_of(msg)  # a service would refuse it; echo shows it, marked
        if skew is not None:
            line += f"  [t is {skew:+.1f} s from this host's clock]"
        print(line, flush=True)
        seen += 1
        if args.count and seen >= args.count:
            tool.stop()

    def check_timeout() -> None:
        if args.timeout and time.monotonic() - started >= args.timeout:
            tool.stop()

    tool.subscribe_any(key, show)
    tool.every(0.1, check_timeout)
    code = tool.run()
    if tool.counters.dropped_invalid:
        print(f"{tool.counters.dropped_invalid} invalid message(s) dropped", file=sys.stderr)
    return code


def _parse_fields(pairs: list[str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for pair in pairs:
        name, sep, text = pair.partition("=")
        if not sep or not name:
            raise ValueError(f"{pair!r} is not FIELD=VALUE")
        try:
            out[name] = json.loads(text)
        except json.JSONDecodeError:
            out[name] = text
    return out


def _pub(settings: ServiceSettings, args: argparse.Namespace) -> int:
    kinds = message_types()
    if args.list_kinds or not args.kind:
        for kind, cls in sorted(kinds.items()):
            print(f"{kind}: {', '.join(cls._names)}")
        return 0 if args.list_kinds else 2
    found = kinds.get(args.kind)
    if found is None:
        print(f"unknown kind {args.kind!r}; known: {', '.join(sorted(kinds))}", file=sys.stderr)
        return 2
    cls = found
    try:
        fields = _parse_fields(args.fields)
        unknown = set(fields) - set(cls._names)
        if unknown:
            raise ValueError(f"{args.kind} has no field(s) {sorted(unknown)}; it has {cls._names}")
        # one build up front, so a bad field fails before the bus is opened
        cls(**{"seq": 0, "t": time.time(), **fields})
    except (ValueError, TypeError, DecodeError) as exc:
        print(f"cannot build {args.kind}: {exc}", file=sys.stderr)
        return 2
    keys = Keys(settings.bus.robot)
    key = resolve_key(keys, args.keyexpr)
    identity = settings.bus.identity or access.OBSERVER
    if settings.bus.secure and not access.may_put(identity, keys.robot, key):
        print(
            f"note: the access table does not let {identity!r} put on {key}; the router will "
            "drop it (HUGGIEBOT_IDENTITY names the certificate to use)",
            file=sys.stderr,
        )
    first_seq = int(time.time() * 1_000_000)  # numbers that grow across runs, like behavior's
    session = open_session(settings.bus, identity=identity)
    try:
        publisher = session.declare_publisher(key)
        time.sleep(0.3)  # give the new publisher time to meet the subscribers
        for i in range(args.count):
            msg = cls(**{"seq": first_seq + i, "t": time.time(), **fields})
            publisher.put(msg.encode())
            print(format_message(key, msg))
            if i + 1 < args.count:
                time.sleep(1.0 / args.rate)
        time.sleep(0.2)
        publisher.undeclare()
    finally:
        session.close()
    return 0
