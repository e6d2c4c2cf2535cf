"""``huggiebot bus hz KEYEXPR``: rate, jitter and sequence gaps of a key, every second."""

from __future__ import annotations

import argparse
import sys
import time

from common.display import hz_line
from common.keys import Keys
from common.rates import Stream
from common.runtime import ServiceSettings
from common.tools.bus_options import Subparsers, add_stop_options
from common.tools.bus_taps import POLL_S, QUIET_NOTE_S, KeyWatch, Tap, no_match_note, tapped
from common.tools.bus_wire import peek
from common.tools.tool_keys import resolve_key


def configure(sub: Subparsers) -> None:
    hz = sub.add_parser(
        "hz",
        help="rate, jitter and sequence gaps of a key, every second",
        description="Print, every second and for each key matching KEYEXPR: the rate, the "
        "mean, standard deviation (jitter), min and max of the intervals between arrivals "
        "over the last --window messages, and the gaps in the messages' seq numbers since "
        "the start (gaps: places where numbers were skipped; missing: how many; back: a "
        "number not above the previous one, e.g. a publisher that restarted). Times are "
        "arrival times on this host. Exits 1 if nothing arrived.",
    )
    hz.add_argument("keyexpr", help="key expression, relative to the robot unless absolute")
    hz.add_argument("--window", type=int, default=100, help="messages per window (default 100)")
    add_stop_options(hz)


def run(settings: ServiceSettings, args: argparse.Namespace) -> int:
    if args.window < 2:
        print("--window needs at least 2 messages", file=sys.stderr)
        return 2
    keys = Keys(settings.bus.robot)
    expr = resolve_key(keys, args.keyexpr)
    streams: dict[str, Stream] = {}
    with tapped(settings.bus, expr) as (session, tap):
        _loop(args, tap, KeyWatch(session), streams, keys.robot, expr)
    if not streams:
        print(f"no messages on {expr}", file=sys.stderr)
        return 1
    return 0


def _loop(
    args: argparse.Namespace,
    tap: Tap,
    watch: KeyWatch,
    streams: dict[str, Stream],
    robot: str,
    expr: str,
) -> None:
    started = time.monotonic()
    next_report = started + 1.0
    noted = False
    while True:
        time.sleep(POLL_S)
        for a in tap.drain():
            header = peek(a.payload)
            stream = streams.setdefault(a.key, Stream(args.window))
            stream.add(a.at, header.seq if header else None)
        now = time.monotonic()
        total = sum(s.total for s in streams.values())
        done = bool(args.count and total >= args.count) or bool(
            args.timeout and now - started >= args.timeout
        )
        if now >= next_report or (done and streams):
            next_report = now + 1.0
            _report(streams)
        if not noted and (streams or now - started >= QUIET_NOTE_S):
            noted = True
            if not streams:
                print(no_match_note(expr, robot, watch.seen(), QUIET_NOTE_S), file=sys.stderr)
            watch.close()
        if done:
            return


def _report(streams: dict[str, Stream]) -> None:
    """One line per key; with several keys, a blank line ends each report."""
    for key in sorted(streams):
        s = streams[key]
        print(hz_line(key, s.stats(), s.seq, s.take_new()))
    if len(streams) > 1:
        print()
    sys.stdout.flush()
