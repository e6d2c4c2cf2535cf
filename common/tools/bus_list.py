"""``huggiebot bus list``: the live services, with state, uptime and counters."""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Iterable

import zenoh

from common.bus import open_session
from common.display import LIST_HEADERS, service_rows, table
from common.keys import Keys
from common.messages import ServiceStatus
from common.runtime import ServiceSettings
from common.tools.bus_options import Subparsers
from common.tools.bus_taps import POLL_S, ServiceWatch


def configure(sub: Subparsers) -> None:
    ls = sub.add_parser(
        "list",
        help="the services alive on the bus, with state, uptime and counters",
        description="List the services that hold a liveliness token, with each one's state, "
        "uptime, messages received and published, messages dropped (invalid + inbox "
        "overflow) and handler errors, from the ServiceStatus it publishes every status "
        "period (1 s by default). Waits until every live service has reported (or "
        "--timeout). Exits 1 when no service is alive.",
    )
    ls.add_argument("--all-robots", action="store_true", help="every robot id, not only ours")
    ls.add_argument(
        "--timeout",
        type=float,
        default=3.0,
        help="the longest to wait for the services and their statuses, in seconds (default 3)",
    )


def list_settled(
    elapsed_s: float,
    quiet_s: float,
    alive: set[tuple[str, str]],
    reported: Iterable[tuple[str, str]],
    min_s: float = 0.5,
    min_quiet_s: float = 0.3,
) -> bool:
    """Whether ``bus list`` has waited enough: every live service has reported a status, and
    no new token came for a while (tokens of peers met late arrive in that time)."""
    return elapsed_s >= min_s and quiet_s >= min_quiet_s and alive <= set(reported)


def run(settings: ServiceSettings, args: argparse.Namespace) -> int:
    keys = Keys.fleet() if args.all_robots else Keys(settings.bus.robot)
    session = open_session(settings.bus)
    try:
        alive, statuses = _watch_services(session, keys, args.timeout)
    finally:
        session.close()
    if not alive:
        print("no live services", file=sys.stderr)
        return 1
    print(table(LIST_HEADERS, service_rows(alive, statuses)))
    silent = sorted(f"{r}/{s}" for r, s in alive - set(statuses))
    if silent:
        print(f"no status within {args.timeout:g} s from: {', '.join(silent)}", file=sys.stderr)
    return 0


def _watch_services(
    session: zenoh.Session, keys: Keys, timeout_s: float
) -> tuple[set[tuple[str, str]], dict[tuple[str, str], ServiceStatus]]:
    watch = ServiceWatch(session, keys)
    started = time.monotonic()
    try:
        while True:
            alive, statuses, last_token = watch.snapshot()
            now = time.monotonic()
            if now - started >= timeout_s or list_settled(
                now - started, now - last_token, alive, statuses
            ):
                return alive, statuses
            time.sleep(POLL_S)
    finally:
        watch.close()
