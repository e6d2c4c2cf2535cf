"""Which services are on the bus, by their liveliness tokens."""

from __future__ import annotations

import time
from collections.abc import Iterable

import zenoh

from common.keys import Keys, service_of_alive


def alive_services(session: zenoh.Session, keys: Keys, timeout_s: float = 1.0) -> set[str]:
    """The services whose liveliness tokens are on the bus now."""
    replies = session.liveliness().get(keys.alive("*"), timeout=timeout_s)
    found = set()
    for reply in replies:
        if reply.ok is not None:
            found.add(service_of_alive(str(reply.ok.key_expr)))
    return found


def wait_for_services(
    session: zenoh.Session,
    keys: Keys,
    services: Iterable[str],
    timeout_s: float,
    poll_s: float = 0.2,
) -> set[str]:
    """Wait until every named service is alive; returns those still missing at the timeout."""
    wanted = set(services)
    deadline = time.monotonic() + timeout_s
    while True:
        missing = wanted - alive_services(session, keys, timeout_s=min(1.0, timeout_s))
        if not missing or time.monotonic() >= deadline:
            return missing
        time.sleep(poll_s)
