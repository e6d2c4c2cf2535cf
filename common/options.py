"""A service's command-line options, each declared onto one setting of its section.

An option is one more layer of the configuration, above the file and the environment: its
text is read like an environment variable's, so ``--rate 50`` and ``HUGGIEBOT_ARMS_RATE_HZ=50``
mean the same. An option that is not given leaves the setting to the lower layers.
"""

from __future__ import annotations

import argparse
from collections.abc import Iterable
from dataclasses import dataclass


@dataclass(frozen=True)
class Option:
    """``flag`` (``--min-rate``, or a bare name for a positional argument) sets ``setting``."""

    flag: str
    setting: str
    help: str
    const: str | None = None
    """A switch that takes no value and sets the setting to this text (``"true"``)."""
    choices: tuple[str, ...] | None = None
    metavar: str | None = None

    @property
    def positional(self) -> bool:
        return not self.flag.startswith("-")

    def add_to(self, parser: argparse.ArgumentParser) -> None:
        kwargs: dict[str, object] = {"help": self.help}
        if self.choices is not None:
            kwargs["choices"] = self.choices
        if self.metavar is not None:
            kwargs["metavar"] = self.metavar
        if self.const is not None:
            kwargs.update(action="store_const", const=self.const)
        if self.positional:
            parser.add_argument(self.setting, nargs="?", **kwargs)  # type: ignore[arg-type]
        else:
            parser.add_argument(self.flag, dest=self.setting, **kwargs)  # type: ignore[arg-type]


def add_options(parser: argparse.ArgumentParser, options: Iterable[Option]) -> None:
    for option in options:
        option.add_to(parser)


def option_values(args: argparse.Namespace, options: Iterable[Option]) -> dict[str, object]:
    """The settings the given options set (those not given are left out)."""
    values = {o.setting: getattr(args, o.setting, None) for o in options}
    return {name: value for name, value in values.items() if value is not None}
