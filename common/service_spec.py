"""One way to build a service: its name, its section's settings and its options, declared once.

A service's shell declares ``SPEC = ServiceSpec("sensor", SensorSettings, OPTIONS)``; its
``configure(parser)`` calls ``SPEC.add_options(parser)`` and its ``run(args, source)`` starts
with ``service, settings = SPEC.start(args, source)``: the command-line options become the
section's top layer, the bus, runtime and log sections and the service's own are loaded (a bad
value fails here, naming the setting), the logs are set up, and the Service is made, not yet
on the bus. What follows in ``run()`` is the service's own: its shell, then ``service.run()``.
"""

from __future__ import annotations

import argparse
import logging
from collections.abc import Callable
from dataclasses import dataclass
from typing import Generic, TypeVar

from common import logs
from common.config import (
    BusSettings,
    LogSettings,
    RuntimeSettings,
    Source,
    load,
    unknown_variables,
)
from common.options import Option, add_options, option_values
from common.service import Service
from common.service_settings import ServiceSettings

S = TypeVar("S")


@dataclass(frozen=True)
class ServiceSpec(Generic[S]):
    name: str
    settings: type[S]
    """The frozen settings dataclass of the service's section."""
    options: tuple[Option, ...] = ()
    section: str | None = None
    """The config section (``[name]``, ``HUGGIEBOT_<NAME>_<FIELD>``) unless named here."""
    check: Callable[[S], S] | None = None
    """Rules between settings, applied after loading (raises ConfigError)."""

    def add_options(self, parser: argparse.ArgumentParser) -> None:
        add_options(parser, self.options)

    def source(self, args: argparse.Namespace, source: Source) -> Source:
        """The configuration layers with the command line's options on top."""
        return source.with_section(self.section or self.name, option_values(args, self.options))

    def load(self, args: argparse.Namespace, source: Source) -> S:
        """The service's own section alone (for actions that start no service)."""
        own = load(self.settings, self.section or self.name, self.source(args, source))
        return self.check(own) if self.check is not None else own

    def start(self, args: argparse.Namespace, source: Source) -> tuple[Service, S]:
        """Load every section, set up the logs, make the Service; returns it and the
        service's own settings."""
        layers = self.source(args, source)
        common = ServiceSettings.load(layers)
        own = self.load(args, source)
        logs.setup(self.name, common.log)
        sections = [(BusSettings, "bus"), (RuntimeSettings, "runtime"), (LogSettings, "log")]
        sections.append((self.settings, self.section or self.name))
        for warning in unknown_variables(layers.env, sections, everything=False):
            logging.getLogger(f"huggiebot.{self.name}").warning("%s", warning)
        return Service(self.name, common), own
