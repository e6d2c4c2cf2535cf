"""``huggiebot sensor``: the chest board on a serial port → ChestSamples on the bus."""

from __future__ import annotations

import argparse
import logging
import threading
import time
from collections import deque

from common.config import Source
from common.fields import Scalar
from common.messages import ChestSample, SensorStatus
from common.runtime import Service, ServiceSpec
from services.sensor.core import RateBand, SensorCore
from services.sensor.protocol import Fault
from services.sensor.serial_source import SerialLines
from services.sensor.settings import OPTIONS, SensorSettings

log = logging.getLogger("huggiebot.sensor")
SPEC = ServiceSpec("sensor", SensorSettings, OPTIONS)


def configure(parser: argparse.ArgumentParser) -> None:
    parser.description = (
        "Read the HuggieChest board (BME680 pressure + MAX4466 microphone, ~45 Hz) from a serial "
        "port and publish ChestSamples on huggiebot/<robot>/chest/sample, and a SensorStatus "
        "every second on chest/status. Malformed lines are counted, never published; an absent "
        "or unplugged port (or a closed connection) is retried."
    )
    SPEC.add_options(parser)


RATE_REPORT_MAX_HZ = 10_000.0
"""SensorStatus's bound: lines read in a burst after a stall (a frozen process, a full
buffer) measure as thousands of Hz; the status says the bound, with rate_high set, instead of
failing to publish."""


class SensorShell:
    """Wires the serial reader, the core and the bus together."""

    def __init__(self, service: Service, settings: SensorSettings) -> None:
        self.service = service
        self.settings = settings
        # Host time for the samples: the monotonic clock, shifted once onto Unix time, so a
        # wall-clock step (NTP) never makes the samples jump while the service runs.
        self._epoch = time.time() - time.monotonic()
        self.core = SensorCore(min_rate_hz=settings.min_rate_hz, max_rate_hz=settings.max_rate_hz)
        self.lock = threading.Lock()
        self.connected = False
        self.band: RateBand = "ok"
        self.samples = service.publisher(service.keys.chest_sample, ChestSample)
        self.status = service.publisher(service.keys.chest_status, SensorStatus)
        self.reader = SerialLines(
            settings.port,
            self.on_line,
            self.on_state,
            self.on_partial,
            self.clock,
            baud=settings.baud,
        )
        service.every(1.0, self.publish_status)
        self.publish_delays: deque[float] = deque(maxlen=2000)
        service.status_detail = self.detail

    def clock(self) -> float:
        return time.monotonic() + self._epoch

    def on_line(self, raw: bytes, arrival: float) -> None:
        self.service.failpoint("serial")
        with self.lock:
            out = self.core.feed(raw, arrival)
        if out is None:
            return
        if isinstance(out, Fault):
            n = self.core.faults[out.kind]
            if n in (1, 10, 100, 1000) or n % 10000 == 0:
                log.warning(
                    "bad line from the chest board (%s, %d so far): %s", out.kind, n, out.detail
                )
            return
        self.samples.put(
            ChestSample(seq=out.seq, t=out.t, pressure_pa=out.pressure_pa, mic=out.mic)
        )
        self.publish_delays.append(self.clock() - arrival)

    def detail(self) -> dict[str, Scalar]:
        """Port state, the rate band (low, ok, high: SensorStatus has no flag for high), and
        how long a line takes from the serial read to the bus (p50/p99)."""
        delays = sorted(self.publish_delays)
        out: dict[str, Scalar] = {
            "port": self.settings.port,
            "connected": self.connected,
            "rate_band": self.band,
        }
        if delays:
            out["line_to_publish_p50_ms"] = round(delays[len(delays) // 2] * 1e3, 3)
            out["line_to_publish_p99_ms"] = round(delays[int(len(delays) * 0.99)] * 1e3, 3)
        return out

    def on_state(self, connected: bool, why: str) -> None:
        self.connected = connected
        (log.info if connected else log.warning)(
            "chest board %s: %s", "connected" if connected else "disconnected", why
        )

    def on_partial(self) -> None:
        with self.lock:
            self.core.fault_partial()

    def publish_status(self) -> None:
        now = self.clock()
        with self.lock:
            st = self.core.status(now, self.connected)
        if st.rate_band != self.band:
            if st.rate_band == "low":
                log.warning(
                    "chest board rate %.1f Hz is below %.1f Hz: gestures will be misread",
                    st.rate_hz,
                    self.settings.min_rate_hz,
                )
            elif st.rate_band == "high":
                log.warning(
                    "chest board rate %.1f Hz is above %.1f Hz: gestures will be misread "
                    "(is it the right firmware?)",
                    st.rate_hz,
                    self.settings.max_rate_hz,
                )
            elif self.connected:
                log.info("chest board rate back to %.1f Hz", st.rate_hz)
        self.band = st.rate_band
        self.status.put(
            SensorStatus(
                seq=self.status.next_seq(),
                t=now,
                port=self.settings.port,
                connected=self.connected,
                rate_hz=min(st.rate_hz, RATE_REPORT_MAX_HZ),
                rate_low=st.rate_low,
                rate_high=st.rate_high,
                samples=st.samples,
                parse_errors={**st.faults, "board_resets": st.resets},
            )
        )


def run(args: argparse.Namespace, source: Source) -> int:
    service, settings = SPEC.start(args, source)
    shell = SensorShell(service, settings)
    service.thread(shell.reader.run, name="serial")
    return service.run()
