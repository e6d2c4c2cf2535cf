"""A service's counters and the ServiceStatus made from them."""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from typing import Any

from common.messages import ServiceStatus

_LOG_AT = (1, 10, 100, 1000)  # repeated problems are logged at these counts, then every 10,000


def worth_logging(count: int) -> bool:
    """Whether the ``count``-th occurrence of one problem is logged (rate limiting)."""
    return count in _LOG_AT or count % 10000 == 0


@dataclass
class Counters:
    received: int = 0
    published: int = 0
    dropped_invalid: int = 0
    dropped_overflow: int = 0
    handler_errors: int = 0

    def fields(self) -> dict[str, int]:
        """The counters as log fields."""
        return asdict(self)


def status_message(
    seq: int, service: str, state: str, uptime_s: float, counters: Counters, detail: dict[str, Any]
) -> ServiceStatus:
    """The status a service publishes every period (and once more when it fails)."""
    return ServiceStatus(
        seq=seq,
        t=time.time(),
        service=service,
        state=state,
        uptime_s=uptime_s,
        detail=detail,
        **counters.fields(),
    )
