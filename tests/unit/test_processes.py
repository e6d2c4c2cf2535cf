"""Child processes: output in files, and a stop that never hangs (common/processes.py)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from common import processes

pytestmark = pytest.mark.unit

PY = sys.executable


def _started(child: subprocess.Popen[bytes], log: Path, text: str, timeout: float = 10) -> None:
    """Wait (bounded) until the child has written ``text``: it is running its own code."""
    deadline = time.monotonic() + timeout
    while text not in log.read_text():
        assert child.poll() is None, log.read_text()
        assert time.monotonic() < deadline, f"the child never wrote {text!r}"
        time.sleep(0.02)


def test_output_goes_to_its_files_and_stdin_is_closed(tmp_path: Path) -> None:
    out, err = tmp_path / "out.log", tmp_path / "err.log"
    code = (
        "import sys; print('to out'); print('to err', file=sys.stderr); print(sys.stdin.read()=='')"
    )
    child = processes.start([PY, "-c", code], dict(os.environ), out, err)
    assert child.wait(timeout=30) == 0
    assert out.read_text().split() == ["to", "out", "True"]
    assert err.read_text().strip() == "to err"


def test_a_restarted_child_appends_to_its_log(tmp_path: Path) -> None:
    log = tmp_path / "child.log"
    for word in ("first", "second"):
        child = processes.start([PY, "-c", f"print('{word}')"], dict(os.environ), log, append=True)
        assert child.wait(timeout=30) == 0
    assert log.read_text().split() == ["first", "second"]


def test_a_child_that_finishes_on_sigterm_gives_its_own_code(tmp_path: Path) -> None:
    log = tmp_path / "child.log"
    code = (
        "import signal, sys, time\n"
        "signal.signal(signal.SIGTERM, lambda *_: sys.exit(3))\n"
        "print('ready', flush=True)\n"
        "time.sleep(60)\n"
    )
    child = processes.start([PY, "-c", code], dict(os.environ), log)
    _started(child, log, "ready")
    assert processes.stop(child, timeout_s=10) == 3


def test_a_child_that_ignores_sigterm_is_killed_after_the_bound(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    log = tmp_path / "child.log"
    code = (
        "import signal, time\n"
        "signal.signal(signal.SIGTERM, signal.SIG_IGN)\n"
        "print('ready', flush=True)\n"
        "time.sleep(60)\n"
    )
    child = processes.start([PY, "-c", code], dict(os.environ), log)
    _started(child, log, "ready")
    started = time.monotonic()
    assert processes.stop(child, timeout_s=0.5) == -signal.SIGKILL
    assert time.monotonic() - started < 10  # the bound, then SIGKILL: not the child's 60 s
    assert "did not stop within 0.5 s of SIGTERM" in caplog.text


def test_stopping_a_finished_child_returns_its_code_without_signals(tmp_path: Path) -> None:
    child = processes.start([PY, "-c", "raise SystemExit(5)"], dict(os.environ), tmp_path / "x")
    child.wait(timeout=30)
    assert processes.stop(child, timeout_s=0.1) == 5
