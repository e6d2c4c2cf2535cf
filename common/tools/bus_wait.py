"""``huggiebot bus wait SERVICE…``: until the named services are up, for healthchecks and scripts.

A service is up when it holds its liveliness token (``alive/<name>``) and its latest status
says ``running``. That is what a container healthcheck should ask: a process that exists but
has not opened the bus, or a service whose status says ``failed``, is not healthy.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import threading
import time
from collections.abc import Iterable, Mapping
from typing import TYPE_CHECKING

from common.bus import BusUnavailableError, open_session
from common.config import BusSettings
from common.keys import Keys
from common.messages import ServiceStatus
from common.tools.bus_options import Subparsers
from common.tools.bus_taps import POLL_S, ServiceWatch

if TYPE_CHECKING:
    from common.runtime import ServiceSettings


def configure(sub: Subparsers) -> None:
    wait = sub.add_parser(
        "wait",
        help="wait until services are alive and running (healthchecks, scripts)",
        description="Wait until every named service holds its liveliness token and its latest "
        "status (one per status period, 1 s by default) says 'running'. Exits 0 as soon as "
        "they all do, 1 at --timeout naming each one that is not, and why. Example, as a "
        "container healthcheck: huggiebot bus wait behavior --timeout 8",
    )
    wait.add_argument("services", nargs="+", metavar="SERVICE", help="service names")
    wait.add_argument(
        "--timeout", type=float, default=10.0, help="the longest to wait, in seconds (default 10)"
    )
    wait.add_argument("--quiet", action="store_true", help="print nothing when they are up")


def not_up(
    wanted: Iterable[str], alive: set[str], statuses: Mapping[str, ServiceStatus]
) -> dict[str, str]:
    """Each wanted service that is not up yet, with why."""
    why: dict[str, str] = {}
    for name in wanted:
        status = statuses.get(name)
        if name not in alive:
            why[name] = "no liveliness token (not started, or cannot reach the bus)"
        elif status is None:
            why[name] = "alive, but no status yet"
        elif status.state != "running":
            why[name] = f"status says {status.state!r}"
    return why


def as_client(bus: BusSettings) -> BusSettings:
    """A tool asks; it never routes. With the router's own settings (its container's
    environment, for its healthcheck) it is a client of the router's own endpoints."""
    if bus.mode != "router":
        return bus
    return dataclasses.replace(bus, mode="client", connect=bus.listen_endpoints(), listen=None)


def run(settings: ServiceSettings, args: argparse.Namespace) -> int:
    keys = Keys(settings.bus.robot)
    started = time.monotonic()
    gave_up = threading.Event()  # --timeout bounds the wait for a router too
    timer = threading.Timer(args.timeout, gave_up.set)
    timer.daemon = True
    timer.start()
    try:
        session = open_session(as_client(settings.bus), gave_up)
    except BusUnavailableError as exc:
        print(f"no bus within {args.timeout:g} s: {exc}", file=sys.stderr)
        return 1
    finally:
        timer.cancel()
    watch = ServiceWatch(session, keys)
    try:
        while True:
            alive, statuses, _ = watch.snapshot()
            here = {service for robot, service in alive if robot == keys.robot}
            mine = {s: st for (robot, s), st in statuses.items() if robot == keys.robot}
            missing = not_up(args.services, here, mine)
            if not missing:
                if not args.quiet:
                    print(f"up: {', '.join(args.services)}")
                return 0
            if time.monotonic() - started >= args.timeout:
                for name, reason in missing.items():
                    print(f"{name}: {reason}", file=sys.stderr)
                return 1
            time.sleep(POLL_S)
    finally:
        watch.close()
        session.close()
