"""Real processes for integration tests: started, watched with bounded waits, always reaped."""

from __future__ import annotations

import os
import re
import socket
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from common import processes as child_process

HUGGIEBOT = [sys.executable, "-m", "common.cli"]
STOP_TIMEOUT_S = 3.0  # after SIGTERM, before SIGKILL


def free_port() -> int:
    """A loopback TCP port that nobody holds right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def loopback_env(port: int, status_period_s: float = 0.5) -> dict[str, str]:
    """An environment whose services meet on their own loopback port, and nowhere else."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("HUGGIEBOT_")}
    env.update(
        HUGGIEBOT_PORT=str(port),
        HUGGIEBOT_MULTICAST="false",
        HUGGIEBOT_RUNTIME_STATUS_PERIOD_S=str(status_period_s),
        PYTHONUNBUFFERED="1",
    )
    return env


def wait_until(predicate: Callable[[], Any], timeout: float, poll: float = 0.05) -> Any:
    """Poll ``predicate`` until it returns something truthy; fail after ``timeout`` seconds."""
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"condition not met within {timeout} s")
        time.sleep(poll)


class Proc:
    """A child process whose stdout and stderr go to files the test can read at any time."""

    def __init__(self, args: list[str], env: dict[str, str], workdir: Path, name: str) -> None:
        self.name = name
        self.out_path = workdir / f"{name}.out"
        self.err_path = workdir / f"{name}.err"
        self.popen = child_process.start(args, env, self.out_path, self.err_path)

    @property
    def pid(self) -> int:
        return self.popen.pid

    def stdout(self) -> str:
        return self.out_path.read_text(errors="replace")

    def stderr(self) -> str:
        return self.err_path.read_text(errors="replace")

    def lines(self) -> list[str]:
        return self.stdout().splitlines()

    def wait_for_output(self, pattern: str, timeout: float, stream: str = "stderr") -> str:
        rx = re.compile(pattern)

        def found() -> str | None:
            text = self.stderr() if stream == "stderr" else self.stdout()
            m = rx.search(text)
            return m.group(0) if m else None

        try:
            return str(wait_until(found, timeout))
        except AssertionError:
            raise AssertionError(
                f"{self.name}: {pattern!r} not seen in {stream} within {timeout} s\n"
                f"--- stdout ---\n{self.stdout()[-3000:]}\n--- stderr ---\n{self.stderr()[-3000:]}"
            ) from None

    def signal(self, sig: int) -> None:
        if self.popen.poll() is None:
            os.kill(self.popen.pid, sig)

    def wait(self, timeout: float) -> int:
        return self.popen.wait(timeout=timeout)

    def stop(self) -> None:
        child_process.stop(self.popen, STOP_TIMEOUT_S)


class Procs:
    def __init__(self, workdir: Path, env: dict[str, str]) -> None:
        self.workdir = workdir
        self.env = env
        self.started: list[Proc] = []

    def start(self, args: list[str], name: str, env: dict[str, str] | None = None) -> Proc:
        proc = Proc(args, {**self.env, **(env or {})}, self.workdir, name)
        self.started.append(proc)
        return proc

    def huggiebot(self, *args: str, name: str, env: dict[str, str] | None = None) -> Proc:
        return self.start([*HUGGIEBOT, *args], name, env)

    def stop_all(self) -> None:
        for proc in reversed(self.started):
            proc.stop()


@contextmanager
def processes(workdir: Path, env: dict[str, str]) -> Iterator[Procs]:
    procs = Procs(workdir, env)
    try:
        yield procs
    finally:
        procs.stop_all()
