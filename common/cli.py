"""The ``huggiebot`` command.

Every subcommand lives in its own module, imported only when it runs, so ``huggiebot --help``
is fast and a container with one service's dependencies can still run that service. A module
named here provides ``configure(parser)`` and ``run(args, source) -> int``.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from common.bus import BusUnavailableError
from common.config import ConfigError, Source
from common.tools.bus_options import ActionParser

# name → (module, one-line help). Order is the order of --help.
COMMANDS: dict[str, tuple[str, str]] = {
    "sim": ("sim.launch", "run the whole robot in simulation on this machine"),
    "study": (
        "sim.study.cli",
        "the paper's studies in simulation (elicitation, validation), scenario files in lockstep",
    ),
    "synth": ("sim.synth_cli", "simulated chest data: a labelled corpus, and its figures"),
    "router": ("common.tools.router", "run a Zenoh router (for deployments with several hosts)"),
    "certs": ("common.tools.certs", "make development certificates for the secure bus"),
    "bus": ("common.tools.bus", "look at the bus: list live services, echo or publish messages"),
    "config": ("common.tools.config_show", "show the effective configuration and every setting"),
    "record": ("common.tools.record", "record the bus to an MCAP file ('record info FILE')"),
    "replay": ("common.tools.replay", "play an MCAP recording back onto the bus"),
    "view": ("common.tools.view", "look at the bus or a recording in Rerun: signals, arms, depth"),
    "export": ("common.tools.export", "a recording's chest data as a training corpus"),
    "sensor": ("services.sensor.shell", "read the chest board (serial) and publish ChestSamples"),
    "perception": ("services.perception.shell", "classify the chest stream: contact and gestures"),
    "train": ("services.perception.train_cli", "train the gesture classifier on a corpus"),
    "evaluate": ("services.perception.evaluate", "run the live classifier over recordings"),
    "behavior": ("services.behavior.shell", "the hug state machine and Eq. 3 responses ('table')"),
    "wizard": ("services.behavior.wizard", "Wizard-of-Oz operator console: trigger the responses"),
    "console": (
        "services.console.shell",
        "the operator's web page: live hug, Wizard-of-Oz buttons",
    ),
    "face": ("services.face.shell", "the robot's face as a web page, and its voice"),
    "vision": ("services.vision.shell", "find the user in depth: distance, height, approach"),
    "camera-sim": ("sim.camera.publish", "publish a simulated camera scenario on camera/depth"),
    "arms": ("services.arms.shell", "the JACO hug controller: arm commands in, joint velocities"),
    "arms-sim": ("sim.arms.service", "two simulated JACO arms and a person, as the arm driver"),
    "operator": (
        "common.tools.operator",
        "an operator's emergency stop of the arms, and the reset that alone ends one",
    ),
}

EPILOG = """\
Every command reads the same layered configuration: defaults (peer mode on 127.0.0.1, no router
needed), then a TOML file (--config or HUGGIEBOT_CONFIG), then HUGGIEBOT_* environment
variables, then the options below. 'huggiebot config show' prints every setting.
"""


_BUS_OPTIONS: tuple[tuple[str, dict[str, Any]], ...] = (
    ("--config", {"type": Path, "help": "TOML configuration file"}),
    ("--robot", {"help": "robot id, the first part of every key (default huggie)"}),
    ("--mode", {"help": "Zenoh mode: peer, client or router"}),
    (
        "--bus-port",
        {"dest": "bus_port", "help": "loopback rendezvous port of the default endpoints (7447)"},
    ),
    ("--connect", {"help": "comma-separated endpoints to connect to"}),
    ("--listen", {"help": "comma-separated endpoints to listen on"}),
    ("--log-format", {"dest": "log_format", "help": "console or json"}),
    ("--log-level", {"dest": "log_level", "help": "debug, info, warning or error"}),
)


def _bus_options(parser: argparse.ArgumentParser) -> None:
    """The bus and logging options, on a command and on each of its actions.

    On an action (``bus list --robot X``) an option defaults to SUPPRESS, so a value given
    before the action is kept unless the action's own overrides it. An action that defines
    an option of the same name keeps its own.
    """
    _add_bus_options(parser, {})
    for action in _actions_of(parser):
        _add_bus_options(action, {"default": argparse.SUPPRESS})


def _add_bus_options(parser: argparse.ArgumentParser, extra: dict[str, Any]) -> None:
    g = parser.add_argument_group("bus and logging (override file and environment)")
    for flag, kwargs in _BUS_OPTIONS:
        if flag not in parser._option_string_actions:
            g.add_argument(flag, **kwargs, **extra)


def _actions_of(parser: argparse.ArgumentParser) -> list[argparse.ArgumentParser]:
    """The parsers of a command's actions (subcommands), each once."""
    found: dict[int, argparse.ArgumentParser] = {}
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                found.setdefault(id(sub), sub)
    return list(found.values())


def source_from(args: argparse.Namespace) -> Source:
    """The configuration layers for a parsed command line (options are text, like env)."""
    bus = {
        name: getattr(args, attr)
        for name, attr in (
            ("robot", "robot"),
            ("mode", "mode"),
            ("port", "bus_port"),
            ("connect", "connect"),
            ("listen", "listen"),
        )
        if getattr(args, attr, None) is not None
    }
    log = {
        name.removeprefix("log_"): getattr(args, name)
        for name in ("log_format", "log_level")
        if getattr(args, name, None) is not None
    }
    return Source(
        file=getattr(args, "config", None),
        overrides={"bus": bus, "log": log},
        overrides_are_text=True,
    )


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="huggiebot",
        description="HuggieBot: an autonomous hugging robot as services on a Zenoh bus.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=ActionParser)
    for name, (module, help_text) in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        p.set_defaults(_module=module)
        if only == name:
            mod = importlib.import_module(module)
            mod.configure(p)
            _bus_options(p)
    return parser


# an importable package → the extra of pyproject.toml that brings it
EXTRA_OF: dict[str, str] = {
    "aiohttp": "face",  # and console
    "serial": "sensor",
    "onnxruntime": "perception",
    "onnx": "perception",
    "cv2": "vision",
    "pyrealsense2": "realsense",
    "mujoco": "sim",
    "sklearn": "train",
    "skl2onnx": "train",
    "mcap": "record",
    "rerun": "view",
    "cryptography": "security",
    "matplotlib": "plots",
}


def missing_package(command: str | None, exc: ModuleNotFoundError) -> str:
    """What to install when a command's dependency is not there."""
    name = (exc.name or "?").split(".")[0]
    extra = EXTRA_OF.get(name)
    hint = f"; install the '{extra}' extra (uv sync --extra ...)" if extra else ""
    return f"huggiebot {command}: the Python package {name!r} is not installed{hint}"


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    command = next((a for a in argv if not a.startswith("-")), None)
    try:
        parser = build_parser(only=command if command in COMMANDS else None)
        args = parser.parse_args(argv)
        if args.command is None:
            parser.print_help()
            return 0
        module: Any = importlib.import_module(args._module)
    except ModuleNotFoundError as exc:
        print(missing_package(command, exc), file=sys.stderr)
        return 2
    try:
        return int(module.run(args, source_from(args)))
    except ConfigError as exc:
        print(f"huggiebot {args.command}: configuration error: {exc}", file=sys.stderr)
        return 2
    except BusUnavailableError as exc:
        print(f"huggiebot {args.command}: {exc}", file=sys.stderr)
        return 3
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:  # the output went to `head` or a closed pager
        sys.stderr.close()
        return 0


if __name__ == "__main__":
    sys.exit(main())
