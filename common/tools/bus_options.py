"""The command-line pieces the bus tools share: each action's parser and its common options."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from typing import Any, TypeAlias

Subparsers: TypeAlias = "argparse._SubParsersAction[argparse.ArgumentParser]"


class ActionParser(argparse.ArgumentParser):
    """The parser of one bus action: options may come anywhere after the action, between
    its positional arguments too (``bus pub KEY --robot r2 KIND F=V``, ``bus wait a --robot
    r2 b``). Plain argparse stops filling positionals at the first option and refuses what
    follows; intermixed parsing takes the options out first, then the positionals."""

    _intermixing = False

    def parse_known_args(  # type: ignore[override]  # one signature for the overloads
        self, args: Sequence[str] | None = None, namespace: Any = None
    ) -> tuple[Any, list[str]]:
        if self._intermixing:  # the intermixed parse's own passes go through here
            return super().parse_known_args(args, namespace)
        self._intermixing = True
        try:
            return self.parse_known_intermixed_args(args, namespace)
        finally:
            self._intermixing = False


def add_actions(parser: argparse.ArgumentParser) -> Subparsers:
    """The ``ACTION`` of a bus command, each parsed by an ``ActionParser``."""
    return parser.add_subparsers(
        dest="action", metavar="ACTION", required=True, parser_class=ActionParser
    )


def add_stop_options(parser: argparse.ArgumentParser) -> None:
    """``--count`` and ``--timeout``, for the actions that listen until told to stop."""
    parser.add_argument("--count", type=int, default=0, help="exit after this many (0: never)")
    parser.add_argument(
        "--timeout", type=float, default=0.0, help="exit after S seconds (0: never)"
    )
