"""The sensor's logic without I/O: lines in, valid samples and fault counts out."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from services.sensor.protocol import FAULT_KINDS, Fault, Header, Reading, parse_line
from services.sensor.timing import BoardClock, RateMeter

# the parser's faults, and a valid line older than the one before it (the clock refuses it)
FAULTS = (*FAULT_KINDS, "out_of_order")
HIGH_RATE_SPAN_S = 1.0  # a rate is called high only when measured over at least this long

RateBand = Literal["low", "ok", "high"]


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
    rate_band: RateBand  # against [min_rate_hz, max_rate_hz], only while connected
    samples: int
    faults: dict[str, int]
    resets: int
    headers: int

    @property
    def rate_low(self) -> bool:
        return self.rate_band == "low"

    @property
    def rate_high(self) -> bool:
        return self.rate_band == "high"


@dataclass
class SensorCore:
    """Feeds lines through the parser and the clock; never lets an invalid sample out, nor
    one older than the last (its ``t`` always after the one before)."""

    min_rate_hz: float = 40.0
    max_rate_hz: float = 50.0
    clock: BoardClock = field(default_factory=BoardClock)
    meter: RateMeter = field(default_factory=RateMeter)
    faults: dict[str, int] = field(default_factory=lambda: dict.fromkeys(FAULTS, 0))
    seq: int = 0
    headers: int = 0
    last_fault: Fault | None = None

    def feed(self, raw: bytes, arrival: float) -> Sample | Fault | None:
        parsed = parse_line(raw)
        if parsed is None:
            return None
        if isinstance(parsed, Header):
            self.headers += 1
            self.clock.reset()
            return None
        if isinstance(parsed, Reading):
            t = self.clock.to_host(parsed.ms, arrival)
            if t is not None:
                return self._sample(parsed, t, arrival)
            parsed = Fault("out_of_order", f"ms {parsed.ms} after ms {self.clock.last_ms}")
        self.faults[parsed.kind] += 1
        self.last_fault = parsed
        return parsed

    def _sample(self, reading: Reading, t: float, arrival: float) -> Sample:
        self.seq += 1
        self.meter.add(arrival)
        return Sample(self.seq, t, reading.pressure_pa, reading.mic)

    def fault_partial(self) -> None:
        """A line cut off by a disconnect: count it like any truncated line."""
        self.faults["truncated"] += 1

    def status(self, now: float, connected: bool) -> Status:
        rate = self.meter.rate(now)
        band: RateBand = "ok"
        if connected and rate < self.min_rate_hz:
            band = "low"
        elif connected and rate > self.max_rate_hz and self.meter.span(now) >= HIGH_RATE_SPAN_S:
            band = "high"
        return Status(
            rate_hz=rate,
            rate_band=band,
            samples=self.seq,
            faults=dict(self.faults),
            resets=self.clock.resets,
            headers=self.headers,
        )
