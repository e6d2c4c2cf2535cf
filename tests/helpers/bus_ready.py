"""Readiness on the real bus instead of a guessed sleep: a publisher that knows its
subscribers, and a request sent again until its answer is seen."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import zenoh

from tests.helpers.procs import wait_until


def wait_matched(publisher: zenoh.Publisher, timeout: float = 10.0) -> None:
    """Until a subscriber of the publisher's key is known to its session: what is put from
    then on reaches that subscriber."""

    def matched() -> bool:
        status: Any = publisher.matching_status  # a MatchingStatus, whatever the stubs say
        return bool(status.matching)

    wait_until(matched, timeout)


def send_until(
    send: Callable[[int], object], answered: Callable[[], Any], timeout: float, every: float = 0.2
) -> int:
    """``send(0)``, ``send(1)``, ... every ``every`` seconds until ``answered()`` is truthy (for
    a listener whose subscription may still be on its way); returns how many were sent."""
    deadline = time.monotonic() + timeout
    sent = 0
    while True:
        send(sent)
        sent += 1
        try:
            wait_until(answered, timeout=min(every, max(0.0, deadline - time.monotonic())))
        except AssertionError:
            if time.monotonic() > deadline:
                raise AssertionError(f"no answer within {timeout} s ({sent} sent)") from None
            continue
        return sent
