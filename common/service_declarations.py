"""What a service declares before it runs: typed publishers, subscriptions, timers and alive
watchers, and the QoS of a critical publisher."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Final, Generic, TypeVar

import zenoh

from common.messages import Message, wire_encoding
from common.service_status import Counters

M = TypeVar("M", bound=Message)

# Critical publishers: never dropped (block instead), ahead of data traffic, not batched.
# Reliability is set explicitly: zenoh-python's Reliability.DEFAULT reads BEST_EFFORT.
CRITICAL_QOS: Final[dict[str, Any]] = {
    "congestion_control": zenoh.CongestionControl.BLOCK,
    "priority": zenoh.Priority.INTERACTIVE_HIGH,
    "express": True,
    "reliability": zenoh.Reliability.RELIABLE,
}


class Publisher(Generic[M]):
    """A typed publisher: only messages of its type go out, each counted."""

    def __init__(
        self, counters: Counters, key: str, msg_type: type[M], *, critical: bool = False
    ) -> None:
        self.key = key
        self.msg_type = msg_type
        self.critical = critical
        self._counters = counters
        self._pub: zenoh.Publisher | None = None
        self.seq = 0

    def next_seq(self) -> int:
        self.seq += 1
        return self.seq

    @property
    def declared(self) -> bool:
        return self._pub is not None

    def declare(self, session: zenoh.Session) -> zenoh.Publisher:
        """Declare it on the bus, with the message kind's encoding (and CRITICAL_QOS)."""
        qos = CRITICAL_QOS if self.critical else {}
        self._pub = session.declare_publisher(
            self.key, encoding=wire_encoding(self.msg_type), **qos
        )
        return self._pub

    def put(self, msg: M) -> None:
        if not isinstance(msg, self.msg_type):
            raise TypeError(f"{self.key} carries {self.msg_type.__name__}, not {type(msg)}")
        if self._pub is None:
            raise RuntimeError(f"publisher {self.key} used before the service started")
        self._pub.put(msg.encode())
        self._counters.published += 1


def name_of(fn: Callable[..., Any]) -> str:
    return str(getattr(fn, "__qualname__", None) or repr(fn))


@dataclass
class Subscription:
    key: str
    msg_type: type[Message] | None  # None: any known kind (tools such as ``bus echo``)
    handler: Callable[[Any, str], None]
    max_bytes: int
    critical: bool = False

    @property
    def what(self) -> str:
        return f"handler {name_of(self.handler)} for {self.key}"


@dataclass
class Timer:
    period_s: float
    fn: Callable[[], None]
    critical: bool = False
    injectable: bool = True  # False only for the runtime's own status timer
    due: float = 0.0

    @property
    def what(self) -> str:
        return f"timer {name_of(self.fn)}"


@dataclass
class AliveWatcher:
    pattern: str
    handler: Callable[[str, bool], None]
    critical: bool = False

    @property
    def what(self) -> str:
        return f"alive watcher {name_of(self.handler)}"


Declared = Subscription | Timer | AliveWatcher
"""Anything whose function the worker calls, guarded."""
