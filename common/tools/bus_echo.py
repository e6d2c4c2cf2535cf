"""``huggiebot bus echo KEYEXPR``: every message decoded, one line each (or JSON)."""

from __future__ import annotations

import argparse
import sys
import time

from common.display import INLINE_MAX, format_message, message_json
from common.messages import Message
from common.runtime import Service, ServiceSettings
from common.tools.bus_options import Subparsers, add_stop_options
from common.tools.bus_taps import QUIET_NOTE_S, KeyWatch, no_match_note
from common.tools.tool_keys import resolve_key


def configure(sub: Subparsers) -> None:
    echo = sub.add_parser(
        "echo",
        help="print decoded messages live, one line each",
        description="Print every message on KEYEXPR, decoded, one line each. A key that does "
        "not start with 'huggiebot/' is taken relative to the robot: 'chest/sample' means "
        "'huggiebot/<robot>/chest/sample'. Wildcards: '*' one chunk, '**' any. Arrays of up "
        f"to {INLINE_MAX} numbers are shown whole, larger ones as <dtype shape>; gesture "
        "probabilities are labelled with the gesture names. Invalid messages are counted "
        "and logged, never printed; a message stamped further than [runtime] max_skew_s "
        "from this host's clock, which services refuse, is printed marked. If nothing "
        f"arrives within {QUIET_NOTE_S:g} s, a note on stderr names the keys in use that are "
        "closest to KEYEXPR.",
    )
    echo.add_argument("keyexpr", help="key expression, e.g. chest/sample or 'huggiebot/**'")
    add_stop_options(echo)
    echo.add_argument(
        "--json",
        action="store_true",
        help='one JSON object per line: {"key", "kind", "fields"} (large arrays summarised)',
    )
    echo.add_argument(
        "--field",
        action="append",
        dest="fields",
        metavar="NAME",
        help="print only this field (repeatable); messages with none of them are skipped",
    )


def run(settings: ServiceSettings, args: argparse.Namespace) -> int:
    tool = Service("echo", settings, announce=False)
    key = resolve_key(tool.keys, args.keyexpr)
    names: list[str] | None = args.fields
    seen = 0
    started = time.monotonic()
    watch: KeyWatch | None = None
    noted_kinds: set[str] = set()

    def show(msg: Message, concrete: str) -> None:
        nonlocal seen
        if names and _missing_fields(msg, names, concrete, noted_kinds) == len(names):
            return
        skew = tool.skew_of(msg)  # a service would refuse it; echo shows it, marked
        if args.json:
            line = message_json(concrete, msg, names, skew)
        else:
            line = format_message(concrete, msg, names)
            if skew is not None:
                line += f"  [t is {skew:+.1f} s from this host's clock]"
        print(line, flush=True)
        seen += 1
        if args.count and seen >= args.count:
            tool.stop()

    def start_watch() -> None:
        nonlocal watch
        assert tool.session is not None
        watch = KeyWatch(tool.session)

    def check_time() -> None:
        nonlocal watch
        elapsed = time.monotonic() - started
        if watch is not None and elapsed >= QUIET_NOTE_S:
            if tool.counters.received == 0:
                print(
                    no_match_note(key, tool.keys.robot, watch.seen(), QUIET_NOTE_S), file=sys.stderr
                )
            watch.close()
            watch = None
        if args.timeout and elapsed >= args.timeout:
            tool.stop()

    tool.subscribe_any(key, show)
    tool.on_start(start_watch)
    tool.every(0.1, check_time)
    code = tool.run()
    if tool.counters.dropped_invalid:
        print(f"{tool.counters.dropped_invalid} invalid message(s) dropped", file=sys.stderr)
    return code


def _missing_fields(msg: Message, names: list[str], key: str, noted: set[str]) -> int:
    """How many of ``names`` the message lacks; the first time per kind, a note says which."""
    missing = [n for n in names if n not in type(msg)._names]
    if missing and msg.KIND not in noted:
        noted.add(msg.KIND)
        print(
            f"note: {msg.KIND} (on {key}) has no field {', '.join(missing)}; its fields: "
            f"{', '.join(type(msg)._names)}",
            file=sys.stderr,
        )
    return len(missing)
