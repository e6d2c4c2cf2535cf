"""``huggiebot config show``: the effective configuration and every setting."""

from __future__ import annotations

import argparse
import dataclasses

from common.config import BusSettings, LogSettings, RuntimeSettings, Source, describe
from common.runtime import ServiceSettings

SECTIONS: list[tuple[str, type]] = [
    ("bus", BusSettings),
    ("runtime", RuntimeSettings),
    ("log", LogSettings),
]


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "what",
        nargs="?",
        default="show",
        choices=["show", "table"],
        help="show: the effective values; table: every setting as a Markdown table",
    )


def run(args: argparse.Namespace, source: Source) -> int:
    if args.what == "table":
        print("| environment | file | default | meaning |\n|---|---|---|---|")
        for section, cls in SECTIONS:
            for env, key, default, help_text in describe(cls, section):
                print(f"| `{env}` | `{key}` | `{default}` | {help_text} |")
        return 0
    settings = ServiceSettings.load(source)
    for section, _ in SECTIONS:
        values = dataclasses.asdict(getattr(settings, section))
        print(f"[{section}]")
        for name, value in values.items():
            print(f"{name} = {value!r}")
    bus = settings.bus
    print(f"# effective listen: {list(bus.listen_endpoints())}")
    print(f"# effective connect: {list(bus.connect_endpoints())}")
    return 0
