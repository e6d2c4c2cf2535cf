"""The robot's voice: espeak-ng when it is installed, a clear log line otherwise.

Speaking never blocks the service's worker: espeak-ng is started with ``subprocess.Popen`` and
left to run; finished processes are reaped on the next utterance. The Speech
message goes on the bus whatever happens here — the shell publishes it first.
"""

from __future__ import annotations

import logging
import shutil
import subprocess
from collections.abc import Callable
from typing import Literal

SpeakMode = Literal["auto", "espeak", "log"]
ESPEAK = "espeak-ng"
log = logging.getLogger("huggiebot.behavior.speech")


class SpeechError(ValueError):
    """espeak-ng was asked for but cannot be used."""


class Speaker:
    """``say(text)`` out loud or into the log, as ``mode`` and the machine allow."""

    def __init__(
        self,
        mode: SpeakMode = "auto",
        which: Callable[[str], str | None] = shutil.which,
        spawn: Callable[[list[str]], subprocess.Popen[bytes]] | None = None,
    ) -> None:
        self.mode = mode
        self.program = which(ESPEAK) if mode != "log" else None
        if mode == "espeak" and self.program is None:
            raise SpeechError(f"speak=espeak, but {ESPEAK} is not on PATH; install it or use auto")
        self._spawn = spawn or _spawn
        self._running: list[subprocess.Popen[bytes]] = []

    @property
    def aloud(self) -> bool:
        return self.program is not None

    def say(self, text: str) -> None:
        self._reap()
        if self.program is None:
            why = "speak=log" if self.mode == "log" else f"no {ESPEAK} installed"
            log.info("speech (%s): %s", why, text)
            return
        try:
            self._running.append(self._spawn([self.program, "--", text]))
        except OSError as exc:
            log.warning("speech (%s failed: %s): %s", ESPEAK, exc, text)
            return
        log.info("speech: %s", text)

    def _reap(self) -> None:
        self._running = [p for p in self._running if p.poll() is None]


def _spawn(argv: list[str]) -> subprocess.Popen[bytes]:
    return subprocess.Popen(
        argv,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
