"""The sections every service reads: the bus, the runtime and the logs."""

from __future__ import annotations

from dataclasses import dataclass, field

from common.config import BusSettings, LogSettings, RuntimeSettings, Source, load


@dataclass(frozen=True)
class ServiceSettings:
    bus: BusSettings = field(default_factory=BusSettings)
    runtime: RuntimeSettings = field(default_factory=RuntimeSettings)
    log: LogSettings = field(default_factory=LogSettings)

    @classmethod
    def load(cls, source: Source | None = None) -> ServiceSettings:
        source = source or Source()
        return cls(
            bus=load(BusSettings, "bus", source),
            runtime=load(RuntimeSettings, "runtime", source),
            log=load(LogSettings, "log", source),
        )
