"""``huggiebot bus keys``: every key in use, with kind, encoding, count, rate and publishers."""

from __future__ import annotations

import argparse
import sys
import time
from typing import Final

from common import access
from common.display import table
from common.keys import ROOT, Keys
from common.rates import KeyTally
from common.runtime import ServiceSettings
from common.tools.bus_options import Subparsers
from common.tools.bus_taps import POLL_S, Arrival, tapped
from common.tools.bus_wire import encoding_text, kind_text, peek, senders_of
from common.tools.tool_keys import resolve_key

KEYS_HELP = """\
Every key published to during the window, with: KIND, the kind and version at the head of
each payload ('?' when the payload is not a message); ENCODING, the kind and version the
sample's Zenoh encoding names (our publishers send application/msgpack;huggiebot.<kind>.v<N>;
anything else is shown as it came, e.g. zenoh/bytes from a put without an encoding); COUNT
and RATE over the window; DECLARED, who may publish the key according to the access table
(common/access.py; '-' for a key the table does not list); SEEN, the values of the messages'
own 'sender' or 'service' field, for the kinds that have one ('-' otherwise). Zenoh does not
tell a subscriber who published a sample, so nothing else is claimed."""

KEYS_HEADERS: Final = ("KEY", "KIND", "ENCODING", "COUNT", "RATE/s", "DECLARED", "SEEN")


def configure(sub: Subparsers) -> None:
    keys = sub.add_parser(
        "keys",
        help="every key in use: kind, count, rate, publishers",
        description=KEYS_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    keys.add_argument(
        "keyexpr", nargs="?", default="**", help="what to watch, relative to the robot (**)"
    )
    keys.add_argument("--duration", type=float, default=2.0, help="seconds to watch (default 2)")
    keys.add_argument("--all-robots", action="store_true", help="every robot id, not only ours")


def declared_publishers(key: str) -> tuple[str, ...] | None:
    """Who may publish the concrete ``key`` according to the access table; None if unlisted."""
    parts = key.split("/", 2)
    if len(parts) < 3 or parts[0] != ROOT:
        return None
    for route in access.ROUTES:
        if route.key == parts[2]:
            return route.publishers
    return None


def keys_rows(tallies: dict[str, KeyTally], window_s: float) -> list[list[str]]:
    rows = []
    for key in sorted(tallies):
        tally = tallies[key]
        declared = declared_publishers(key)
        rows.append(
            [
                key,
                ", ".join(sorted(tally.kinds)),
                ", ".join(sorted(encoding_text(e) for e in tally.encodings)),
                str(tally.count),
                f"{tally.rate_hz(window_s):.1f}",
                ", ".join(declared) if declared else "-",
                ", ".join(sorted(tally.senders)) or "-",
            ]
        )
    return rows


def run(settings: ServiceSettings, args: argparse.Namespace) -> int:
    keys = Keys.fleet() if args.all_robots else Keys(settings.bus.robot)
    expr = resolve_key(keys, args.keyexpr)
    tallies: dict[str, KeyTally] = {}
    with tapped(settings.bus, expr) as (_session, tap):
        deadline = time.monotonic() + args.duration
        while time.monotonic() < deadline:
            time.sleep(POLL_S)
            _tally(tallies, tap.drain())
        tap.close()
        _tally(tallies, tap.drain())
    if not tallies:
        print(f"nothing published on {expr} in {args.duration:g} s", file=sys.stderr)
        return 1
    print(table(KEYS_HEADERS, keys_rows(tallies, args.duration)))
    return 0


def _tally(tallies: dict[str, KeyTally], arrivals: list[Arrival]) -> None:
    for a in arrivals:
        header = peek(a.payload)
        tally = tallies.setdefault(a.key, KeyTally())
        tally.add(kind_text(header), a.encoding, senders_of(header, a.payload))
