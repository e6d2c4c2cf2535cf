"""A test-side publisher on the real bus: puts messages on any key, holds liveliness tokens."""

from __future__ import annotations

import threading
import time
from types import TracebackType

import zenoh

from common.bus import open_session
from common.config import BusSettings
from common.messages import ArmCommand, Message


class Sender:
    """``settings`` and ``identity``: a client of a secure router, with that certificate."""

    def __init__(
        self, port: int, settings: BusSettings | None = None, identity: str = "observer"
    ) -> None:
        self._session = open_session(settings or BusSettings(port=port), identity=identity)
        self._publishers: dict[str, zenoh.Publisher] = {}
        self._lock = threading.Lock()
        self.seq = 0

    def put(self, key: str, msg: Message) -> None:
        """Safe from several threads (a heartbeat thread beside the test's own puts)."""
        payload = msg.encode()
        with self._lock:
            if key not in self._publishers:
                self._publishers[key] = self._session.declare_publisher(key)
            self._publishers[key].put(payload)

    def put_raw(self, key: str, payload: bytes) -> None:
        """Any bytes on ``key``: garbage, a malformed message, a forged one."""
        with self._lock:
            if key not in self._publishers:
                self._publishers[key] = self._session.declare_publisher(key)
            self._publishers[key].put(payload)

    def token(self, key: str) -> zenoh.LivelinessToken:
        """Hold a liveliness token (as a service would); undeclare it to vanish."""
        return self._session.liveliness().declare_token(key)

    def next_seq(self) -> int:
        with self._lock:
            self.seq += 1
            return self.seq

    def close(self) -> None:
        for pub in self._publishers.values():
            pub.undeclare()
        self._session.close()

    def __enter__(self) -> Sender:
        return self

    def __exit__(
        self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()


class _CommandNumbers:
    """ArmCommand numbers as behavior makes them: microseconds since 1970, always growing, so
    the arms (which refuse a number that does not grow) take a test's commands after a real
    behavior's."""

    def __init__(self) -> None:
        self._last = 0
        self._lock = threading.Lock()

    def next(self) -> int:
        with self._lock:
            self._last = max(self._last + 1, time.time_ns() // 1000)
            return self._last


_NUMBERS = _CommandNumbers()


def behavior_command(kind: str, cmd_id: str, **params: float | str | None) -> ArmCommand:
    """An ArmCommand as the behavior service sends it, stamped and numbered now."""
    return ArmCommand(
        seq=_NUMBERS.next(), t=time.time(), sender="behavior", id=cmd_id, kind=kind, params=params
    )
