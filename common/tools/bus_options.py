"""The command-line pieces the bus tools share: each action's parser and its common options."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from typing import Any, TypeAlias

Subparsers: TypeAlias = "argparse._SubParsersAction[argparse.ArgumentParser]"


class ActionParser(argparse.ArgumentParser):
    """The parser of a command or of one bus action: options may come anywhere after it,
    between its positional arguments too (``bus pub KEY --robot r2 KIND F=V``, ``record info
    --robot r2 FILE``). Plain argparse stops filling positionals at the first option and
    refuses what follows; intermixed parsing takes the options out first, then the
    positionals. A parser with actions of its own parses plainly (argparse cannot intermix
    those), and each action's parser intermixes its own arguments."""

    _intermixing = False

    def parse_known_args(  # type: ignore[override]  # one signature for the overloads
        self, args: Sequence[str] | None = None, namespace: Any = None
    ) -> tuple[Any, list[str]]:
        has_actions = any(isinstance(a, argparse._SubParsersAction) for a in self._actions)
        if self._intermixing or has_actions:  # the intermixed parse's own passes, or actions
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
