"""A test-side subscriber on the real bus: decodes one message type into a list."""

from __future__ import annotations

import threading
import time
from types import TracebackType
from typing import Generic, TypeVar

import zenoh

from common.bus import open_session
from common.codec import DecodeError
from common.config import BusSettings
from common.messages import Message

M = TypeVar("M", bound=Message)


class Probe(Generic[M]):
    """Collects every ``msg_type`` on ``key``; counts payloads that fail to decode."""

    def __init__(
        self,
        port: int,
        key: str,
        msg_type: type[M],
        settings: BusSettings | None = None,
        identity: str = "observer",
    ) -> None:
        self.key = key
        self.msg_type = msg_type
        self.got: list[M] = []
        self.keys: list[str] = []  # the concrete key of each message in ``got``
        self.arrivals: list[float] = []  # time.time() when each message in ``got`` arrived
        self.invalid = 0
        self._lock = threading.Lock()
        self._session = open_session(settings or BusSettings(port=port), identity=identity)
        self._sub = self._session.declare_subscriber(key, self._on_sample)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        arrived = time.time()
        try:
            msg = self.msg_type.decode(sample.payload.to_bytes())
        except DecodeError:
            with self._lock:
                self.invalid += 1
            return
        with self._lock:
            self.got.append(msg)
            self.keys.append(str(sample.key_expr))
            self.arrivals.append(arrived)

    def snapshot(self) -> list[M]:
        with self._lock:
            return list(self.got)

    def keyed(self) -> list[tuple[str, M]]:
        with self._lock:
            return list(zip(self.keys, self.got, strict=True))

    def close(self) -> None:
        self._sub.undeclare()
        self._session.close()

    def __enter__(self) -> Probe[M]:
        return self

    def __exit__(
        self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()
