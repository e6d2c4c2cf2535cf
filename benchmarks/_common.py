"""Shared bits of the benchmark scripts: the command line's opening, the machine, percentiles."""

from __future__ import annotations

import argparse
import os
import platform

import numpy as np


def machine() -> str:
    cpu = "unknown cpu"
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, {platform.system()}"


def pct(values: list[float] | np.ndarray, q: float) -> float:
    return float(np.percentile(np.asarray(values), q)) if len(values) else float("nan")


def bench_parser(doc: str | None, quick_help: str = "a short smoke run") -> argparse.ArgumentParser:
    """A benchmark's command line: its docstring as the help, and ``--quick``."""
    parser = argparse.ArgumentParser(
        description=doc, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--quick", action="store_true", help=quick_help)
    return parser


def begin(parser: argparse.ArgumentParser) -> argparse.Namespace:
    """The arguments, after the machine the figures are measured on is printed."""
    args = parser.parse_args()
    print(f"machine: {machine()}")
    return args
