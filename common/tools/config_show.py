"""``huggiebot config show``: the effective configuration and every setting.

``show`` prints TOML that ``--config`` reads back (an unset setting is a comment), exits 2
when a value is refused, and warns of any ``HUGGIEBOT_*`` variable no setting reads, naming
the nearest one.

Service sections are named by dotted path and imported only here, so ``common`` does not
depend on any service at import time.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import json
import sys

from common.config import (
    BusSettings,
    ConfigError,
    Source,
    describe,
    load,
    toml_value,
    unknown_variables,
)

SECTIONS: list[tuple[str, str]] = [
    ("bus", "common.config:BusSettings"),
    ("runtime", "common.config:RuntimeSettings"),
    ("log", "common.config:LogSettings"),
    ("sensor", "services.sensor.settings:SensorSettings"),
    ("perception", "services.perception.settings:PerceptionSettings"),
    ("behavior", "services.behavior.settings:BehaviorSettings"),
    ("vision", "services.vision.settings:VisionSettings"),
    ("arms", "services.arms.settings:ArmsSettings"),
    ("face", "services.face.settings:FaceSettings"),
    ("console", "services.console.settings:ConsoleSettings"),
]


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "what",
        nargs="?",
        default="show",
        choices=["show", "table", "acl", "acl-json"],
        help="show: the effective values; table: every setting as a Markdown table; acl: who "
        "may put and read each key on a secure bus; acl-json: the router's Zenoh "
        "access_control section made from it, for this robot id (for zenohd too)",
    )


def _classes() -> list[tuple[str, type]]:
    out = []
    for section, path in SECTIONS:
        module, _, name = path.partition(":")
        try:
            out.append((section, getattr(importlib.import_module(module), name)))
        except (ImportError, AttributeError) as exc:  # a container without that service
            print(f"# [{section}] not available here: {exc}", file=sys.stderr)
    return out


def run(args: argparse.Namespace, source: Source) -> int:
    if args.what in ("acl", "acl-json"):
        from common import access

        if args.what == "acl":
            print(access.table())
        else:
            robot = load(BusSettings, "bus", source).robot
            print(json.dumps({"access_control": access.zenoh_acl(robot)}, indent=2))
        return 0
    classes = _classes()
    if args.what == "table":
        print("| environment | file | default | meaning |\n|---|---|---|---|")
        for section, cls in classes:
            for env, key, default, help_text in describe(cls, section):
                print(f"| `{env}` | `{key}` | `{default}` | {help_text} |")
        return 0
    for warning in unknown_variables(source.env, [(c, s) for s, c in classes], everything=True):
        print(f"huggiebot config: warning: {warning}", file=sys.stderr)
    errors = 0
    for section, cls in classes:
        try:
            values = dataclasses.asdict(load(cls, section, source))
        except ConfigError as exc:
            print(f"# [{section}] error: {exc}")
            print(f"huggiebot config: [{section}]: {exc}", file=sys.stderr)
            errors += 1
            continue
        print(f"[{section}]")
        for name, value in values.items():
            text = toml_value(value)
            print(f"# {name} is unset" if text is None else f"{name} = {text}")
        if section == "bus":
            bus = load(BusSettings, section, source)
            print(f"# effective listen: {list(bus.listen_endpoints())}")
            print(f"# effective connect: {list(bus.connect_endpoints())}")
    return 2 if errors else 0
