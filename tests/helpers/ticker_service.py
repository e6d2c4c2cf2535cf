"""A minimal service on the real runtime, for foundation tests: publishes ChestSamples.

Run as ``python -m tests.helpers.ticker_service RATE_HZ``; the values are a known ramp so a
receiver can check them exactly.
"""

from __future__ import annotations

import sys
import time

from common import logs
from common.messages import ChestSample
from common.runtime import Service, ServiceSettings


def main() -> int:
    rate = float(sys.argv[1]) if len(sys.argv) > 1 else 45.0
    settings = ServiceSettings.load()
    logs.setup("ticker", settings.log)
    service = Service("ticker", settings)
    pub = service.publisher(service.keys.chest_sample, ChestSample)

    def tick() -> None:
        seq = pub.next_seq()
        pub.put(ChestSample(seq=seq, t=time.time(), pressure_pa=100_000.0 + seq, mic=seq % 1024))

    service.every(1.0 / rate, tick)
    return service.run()


if __name__ == "__main__":
    sys.exit(main())
