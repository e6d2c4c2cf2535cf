"""``huggiebot bus``: look at the bus like ``ros2 node list`` / ``ros2 topic``.

``list`` the live services with their health, ``keys`` every key in use, ``hz`` the rate,
jitter and sequence gaps of a key, ``echo`` messages decoded, ``pub`` a message, ``wait``
until services are up: one module each (``common/tools/bus_<action>.py``), beside what they
share (``bus_options``: parsing, ``bus_taps``: listening, ``bus_wire``: a payload's head).
The tools only look (identity ``observer``) except ``pub``. Bus and logging options work
before and after the action, between its positional arguments too.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from types import ModuleType

from common import logs
from common.config import Source
from common.runtime import ServiceSettings
from common.tools import bus_echo, bus_hz, bus_keys, bus_list, bus_pub, bus_wait
from common.tools.bus_options import add_actions

# the order of --help
_ACTIONS: dict[str, ModuleType] = {
    "list": bus_list,
    "keys": bus_keys,
    "hz": bus_hz,
    "echo": bus_echo,
    "pub": bus_pub,
    "wait": bus_wait,
}


def configure(parser: argparse.ArgumentParser) -> None:
    sub = add_actions(parser)
    for module in _ACTIONS.values():
        module.configure(sub)


def run(args: argparse.Namespace, source: Source) -> int:
    settings = ServiceSettings.load(source)
    logs.setup("bus", settings.log)
    action: Callable[[ServiceSettings, argparse.Namespace], int] = _ACTIONS[args.action].run
    return action(settings, args)
