"""The robot's voice, and the loudness of what it says, frame by frame, for the mouth.

The face owns the voice so that the mouth follows the sound actually played: espeak-ng renders
the sentence to a WAV file; the file's own samples give the envelope (RMS loudness per 20 ms,
:func:`envelope`); then an audio player plays that same file, and the envelope is sent to the
page at the moment the player starts. Without espeak-ng (``speak = "log"``, or none installed)
the text is logged and the mouth follows an envelope estimated from the text's syllables
(:func:`estimate`), marked as such. Without a player or an audio device the robot speaks
silently: the mouth still moves, and the log says once why nothing was heard.
"""

from __future__ import annotations

import logging
import os
import re
import shutil
import subprocess
import tempfile
import wave
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Final, Literal

import numpy as np
import numpy.typing as npt

SpeakMode = Literal["auto", "espeak", "log"]
ESPEAK: Final = "espeak-ng"
PLAYERS: Final = ("aplay", "paplay", "pw-play")
FRAME_S: Final = 0.02
_QUIET: Final = 0.04  # a frame below this share of the loud level is silence (mouth closed)
_SYLLABLE_S: Final = 0.2
_PAUSE_S: Final = 0.09
_SYNTH_TIMEOUT_S: Final = 10.0
log = logging.getLogger("huggiebot.face.voice")


class VoiceError(ValueError):
    """espeak-ng was asked for but cannot be used."""


@dataclass(frozen=True)
class Utterance:
    text: str
    envelope: tuple[float, ...]
    source: Literal["espeak-ng", "estimate"]
    wav: Path | None = None  # the rendered audio, played and then deleted

    @property
    def duration_s(self) -> float:
        return len(self.envelope) * FRAME_S


def envelope(samples: npt.NDArray[np.int16], rate: int, frame_s: float = FRAME_S) -> list[float]:
    """RMS loudness per frame, scaled so the loud frames (the 95th percentile) read 1, quiet
    ones 0."""
    n = max(1, round(rate * frame_s))
    frames = len(samples) // n + (1 if len(samples) % n else 0)
    padded = np.zeros(frames * n, dtype=np.float64)
    padded[: len(samples)] = samples
    rms = np.sqrt(np.mean(padded.reshape(frames, n) ** 2, axis=1))
    loud = float(np.percentile(rms, 95)) if frames else 0.0
    if loud <= 0.0:
        return [0.0] * frames
    level = np.clip(rms / loud, 0.0, 1.0)
    level[level < _QUIET] = 0.0
    return [round(float(v), 3) for v in level]


def estimate(text: str, frame_s: float = FRAME_S) -> list[float]:
    """An envelope from the text alone: one rise and fall per vowel group, a pause per
    punctuation mark. Used only when no audio is rendered."""
    out: list[float] = []
    per = max(1, round(_SYLLABLE_S / frame_s))
    bump = [round(float(np.sin(np.pi * (i + 0.5) / per)), 3) for i in range(per)] + [0.0]
    for token in re.findall(r"[aeiouy]+|[.,!?;:]", text.lower()):
        out += [0.0] * round(_PAUSE_S / frame_s) if token in ".,!?;:" else bump
    return [*out, 0.0]


def read_wav(path: Path) -> tuple[npt.NDArray[np.int16], int]:
    with wave.open(str(path), "rb") as w:
        if w.getsampwidth() != 2:
            raise ValueError(f"{path}: expected 16-bit audio, got {8 * w.getsampwidth()}-bit")
        data = np.frombuffer(w.readframes(w.getnframes()), dtype="<i2")
        channels = w.getnchannels()
        return data[::channels].astype(np.int16), w.getframerate()


class Voice:
    """Renders sentences (:meth:`render`) and plays them (:meth:`play`), one at a time."""

    def __init__(
        self,
        mode: SpeakMode = "auto",
        voice: str = "en",
        player: str = "auto",
        which: Callable[[str], str | None] = shutil.which,
        run: Callable[..., subprocess.CompletedProcess[bytes]] = subprocess.run,
        spawn: Callable[[list[str]], subprocess.Popen[bytes]] | None = None,
    ) -> None:
        self.mode = mode
        self.voice = voice
        self.program = which(ESPEAK) if mode != "log" else None
        if mode == "espeak" and self.program is None:
            raise VoiceError(f"speak=espeak, but {ESPEAK} is not on PATH; install it or use auto")
        names = PLAYERS if player == "auto" else () if player == "none" else (player,)
        self.player = next((p for p in map(which, names) if p is not None), None)
        if player not in ("auto", "none") and self.player is None:
            raise VoiceError(f"player={player}, but it is not on PATH; use auto or none")
        self._run = run
        self._spawn = spawn or _spawn
        self._playing: subprocess.Popen[bytes] | None = None
        self._wav: Path | None = None  # the file being played, deleted once it is done
        self._silent_said = False

    @property
    def renders(self) -> bool:
        return self.program is not None

    def render(self, text: str) -> Utterance:
        """The sentence as audio and its envelope; the estimate if it cannot be rendered."""
        if self.program is None:
            why = "speak=log" if self.mode == "log" else f"no {ESPEAK} installed"
            log.info("speech (%s): %s", why, text)
            return Utterance(text, tuple(estimate(text)), "estimate")
        fd, name = tempfile.mkstemp(prefix="huggiebot-speech-", suffix=".wav")
        path = Path(name)
        try:
            os.close(fd)
            self._run(
                [self.program, "-v", self.voice, "-w", str(path), "--", text],
                check=True,
                capture_output=True,
                timeout=_SYNTH_TIMEOUT_S,
            )
            samples, rate = read_wav(path)
        except (OSError, subprocess.SubprocessError, ValueError, EOFError, wave.Error) as exc:
            path.unlink(missing_ok=True)
            log.warning("speech (%s failed: %s): %s", ESPEAK, _why(exc), text)
            return Utterance(text, tuple(estimate(text)), "estimate")
        log.info("speech: %s", text)
        return Utterance(text, tuple(envelope(samples, rate)), "espeak-ng", path)

    def play(self, utterance: Utterance) -> bool:
        """Start playing (stopping what still plays); True if a player was started."""
        self.stop()
        self._wav = utterance.wav
        if utterance.wav is None or self.player is None:
            if utterance.wav is not None and not self._silent_said:
                log.warning("no audio player (%s) found: speaking silently", ", ".join(PLAYERS))
                self._silent_said = True
            self._forget_wav()
            return False
        try:
            self._playing = self._spawn([self.player, "-q", str(utterance.wav)])
        except OSError as exc:
            log.warning("%s failed to start (%s): speaking silently", self.player, exc)
            self._forget_wav()
            return False
        return True

    def poll(self) -> None:
        """Notice a player that failed (no audio device), once; reap a finished one."""
        p = self._playing
        if p is None or p.poll() is None:
            return
        self._playing = None
        self._forget_wav()
        if p.returncode != 0 and not self._silent_said:
            log.warning(
                "%s exited with code %s (no audio device?): speaking silently",
                self.player,
                p.returncode,
            )
            self._silent_said = True

    def stop(self) -> None:
        if self._playing is not None and self._playing.poll() is None:
            self._playing.terminate()
            self._playing.wait(timeout=2)
        self._playing = None
        self._forget_wav()

    def _forget_wav(self) -> None:
        if self._wav is not None:
            self._wav.unlink(missing_ok=True)
            self._wav = None


def _why(exc: BaseException) -> str:
    if isinstance(exc, subprocess.CalledProcessError):
        err = (exc.stderr or b"").decode(errors="replace").strip().splitlines()
        return f"exit code {exc.returncode}" + (f": {err[-1]}" if err else "")
    return f"{type(exc).__name__}: {exc}"


def _spawn(argv: list[str]) -> subprocess.Popen[bytes]:
    return subprocess.Popen(
        argv,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
