"""The sensor's logic without I/O: lines in, valid samples and fault counts out."""

from __future__ import annotations

from dataclasses import dataclass, field

from services.sensor.protocol import FAULT_KINDS, Fault, Header, Reading, parse_line
from services.sensor.timing import BoardClock, RateMeter


@dataclass(frozen=True, slots=True)
class Sample:
    """A valid reading, stamped on the host clock, with the service's own sequence number."""

    seq: int
    t: float
    pressure_pa: float
    mic: int


@dataclass(frozen=True)
class Status:
    rate_hz: float
    rate_low: bool
    samples: int
    faults: dict[str, int]
    resets: int
    headers: int


@dataclass
class SensorCore:
    """Feeds lines through the parser and the clock; never lets an invalid sample out."""

    min_rate_hz: float = 40.0
    clock: BoardClock = field(default_factory=BoardClock)
    meter: RateMeter = field(default_factory=RateMeter)
    faults: dict[str, int] = field(default_factory=lambda: dict.fromkeys(FAULT_KINDS, 0))
    seq: int = 0
    headers: int = 0
    last_fault: Fault | None = None

    def feed(self, raw: bytes, arrival: float) -> Sample | Fault | None:
        parsed = parse_line(raw)
        if parsed is None:
            return None
        if isinstance(parsed, Fault):
            self.faults[parsed.kind] += 1
            self.last_fault = parsed
            return parsed
        if isinstance(parsed, Header):
            self.headers += 1
            self.clock.reset()
            return None
        return self._sample(parsed, arrival)

    def _sample(self, reading: Reading, arrival: float) -> Sample:
        self.seq += 1
        self.meter.add(arrival)
        t = self.clock.to_host(reading.ms, arrival)
        return Sample(self.seq, t, reading.pressure_pa, reading.mic)

    def fault_partial(self) -> None:
        """A line cut off by a disconnect: count it like any truncated line."""
        self.faults["truncated"] += 1

    def status(self, now: float, connected: bool) -> Status:
        rate = self.meter.rate(now)
        return Status(
            rate_hz=rate,
            rate_low=connected and rate < self.min_rate_hz,
            samples=self.seq,
            faults=dict(self.faults),
            resets=self.clock.resets,
            headers=self.headers,
        )
