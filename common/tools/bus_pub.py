"""``huggiebot bus pub KEY KIND FIELD=VALUE…``: publish a message by hand."""

from __future__ import annotations

import argparse
import json
import sys
import time
from typing import Any

from common import access
from common.bus import open_session
from common.codec import DecodeError
from common.display import format_message
from common.keys import Keys
from common.messages import message_types, wire_encoding
from common.runtime import ServiceSettings
from common.tools.bus_options import Subparsers
from common.tools.tool_keys import resolve_key


def configure(sub: Subparsers) -> None:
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


def parse_fields(pairs: list[str]) -> dict[str, Any]:
    """``FIELD=VALUE`` pairs, each VALUE as JSON, or as text when it is not JSON."""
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


def run(settings: ServiceSettings, args: argparse.Namespace) -> int:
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
        fields = parse_fields(args.fields)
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
        publisher = session.declare_publisher(key, encoding=wire_encoding(cls))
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
