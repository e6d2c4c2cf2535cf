"""Child processes with their output in files, and their bounded stop.

One way to start a child and one way to end it, for every place that runs the robot's
processes itself (``huggiebot sim``'s supervisor, the integration tests): the output goes
to files anyone may read while it runs, stdin is closed, and a stop never hangs: SIGTERM,
a bounded wait for the child to finish cleanly (a recorder finishing its file, a service
opening the arms), then SIGKILL and a bounded reap.
"""

from __future__ import annotations

import logging
import signal
import subprocess
from pathlib import Path

log = logging.getLogger("huggiebot.processes")

KILL_WAIT_S = 3.0
"""After SIGKILL, how long to wait for the kernel to end the child before giving up on it."""


def start(
    args: list[str],
    env: dict[str, str],
    stdout: Path,
    stderr: Path | None = None,
    *,
    append: bool = False,
) -> subprocess.Popen[bytes]:
    """Run ``args`` with its stdout in ``stdout`` and its stderr in ``stderr`` (the same file
    when None); ``append`` keeps what a file holds (a child restarted onto its own log)."""
    mode = "ab" if append else "wb"
    with open(stdout, mode) as out:
        if stderr is None:
            return subprocess.Popen(args, env=env, stdout=out, stderr=out, stdin=subprocess.DEVNULL)
        with open(stderr, mode) as err:
            return subprocess.Popen(args, env=env, stdout=out, stderr=err, stdin=subprocess.DEVNULL)


def stop(popen: subprocess.Popen[bytes], timeout_s: float) -> int | None:
    """End ``popen``: SIGTERM, up to ``timeout_s`` to exit, then SIGKILL; reaped either way.

    Returns its exit code, or None if it outlived SIGKILL by ``KILL_WAIT_S`` (a process stuck
    in the kernel): that is logged, never raised, so a caller stopping several children goes
    on to the next one.
    """
    if popen.poll() is not None:
        return popen.returncode
    popen.send_signal(signal.SIGTERM)
    try:
        return popen.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        log.warning(
            "pid %d did not stop within %.1f s of SIGTERM: killing it", popen.pid, timeout_s
        )
    popen.kill()
    try:
        return popen.wait(timeout=KILL_WAIT_S)
    except subprocess.TimeoutExpired:
        log.error("pid %d outlived SIGKILL by %.1f s", popen.pid, KILL_WAIT_S)
        return None
