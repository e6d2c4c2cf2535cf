from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.helpers.procs import Procs, free_port, processes


@pytest.fixture
def bus_port() -> int:
    return free_port()


@pytest.fixture
def bus_env(bus_port: int) -> dict[str, str]:
    """An environment whose services meet on their own loopback port, and nowhere else."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("HUGGIEBOT_")}
    env.update(
        HUGGIEBOT_PORT=str(bus_port),
        HUGGIEBOT_MULTICAST="false",
        HUGGIEBOT_RUNTIME_STATUS_PERIOD_S="0.5",
        PYTHONUNBUFFERED="1",
    )
    return env


@pytest.fixture
def procs(tmp_path: Path, bus_env: dict[str, str]) -> Iterator[Procs]:
    with processes(tmp_path, bus_env) as p:
        yield p
