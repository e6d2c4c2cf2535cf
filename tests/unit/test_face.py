"""The face's pure parts: expressions, gaze, the speech envelope, and the voice's choices."""

from __future__ import annotations

import itertools
import logging
import subprocess
import wave
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from common.messages import UserObservation
from services.face.expression import (
    EXPRESSIONS,
    KNOWN_STATES,
    STOPPED_NOTICE,
    UNKNOWN,
    expression_of,
    gaze_of,
    notice_of,
)
from services.face.voice import FRAME_S, Voice, VoiceError, envelope, estimate
from tests.helpers.sample_messages import sample_message

pytestmark = pytest.mark.unit

STATES = ("idle", "inviting", "closing", "embraced", "hugging", "robot_gesture", "squeezing")


def test_every_behavior_state_has_an_expression_and_a_lost_behavior_looks_worried() -> None:
    from services.behavior.core import Phase

    assert {p.value for p in Phase} <= KNOWN_STATES  # none falls back to idle unnoticed
    assert {expression_of(p.value) for p in Phase} == set(EXPRESSIONS)
    assert [expression_of(s) for s in STATES[2:]] == ["hugging"] * 5
    assert expression_of(UNKNOWN) == "fault"
    assert expression_of("a_state_of_a_later_version") == "idle"


def test_a_latched_emergency_stop_looks_worried_and_says_an_operator_must_reset() -> None:
    from services.behavior.phases import Phase

    assert expression_of(Phase.STOPPED) == "fault"
    assert notice_of(Phase.STOPPED) == STOPPED_NOTICE == "emergency stop — an operator must reset"
    assert [p for p in Phase if notice_of(p)] == [Phase.STOPPED]  # the others need nobody
    assert notice_of(UNKNOWN) == notice_of("a_state_of_a_later_version") == ""


def user(bbox: tuple[int, int, int, int], present: bool = True) -> UserObservation:
    obs: UserObservation = sample_message("vision/user", 1, 1.0, bbox=bbox, present=present)
    return obs


def test_the_eyes_look_at_the_user_mirrored_and_ahead_when_nobody_is_there() -> None:
    assert gaze_of(user((540, 360, 200, 300)), 1280, 720) == (0.0, 0.0)
    right_of_image = gaze_of(user((1080, 0, 200, 300)), 1280, 720)
    assert right_of_image is not None and right_of_image[0] < -0.8 and right_of_image[1] == -1.0
    assert gaze_of(user((0, 0, 0, 0)), 1280, 720) is None
    assert gaze_of(user((500, 100, 200, 300), present=False), 1280, 720) is None
    far = gaze_of(user((5000, 5000, 100, 100)), 1280, 720)
    assert far == (-1.0, 1.0)  # clipped


def tone(seconds: float, rate: int = 22050, amplitude: float = 8000.0) -> np.ndarray[Any, Any]:
    t = np.arange(int(seconds * rate)) / rate
    return (amplitude * np.sin(2 * np.pi * 220 * t)).astype(np.int16)


def test_the_envelope_is_loud_where_the_sound_is_and_zero_in_silence() -> None:
    rate = 22050
    sound = np.concatenate([tone(0.2), np.zeros(int(0.3 * rate), np.int16), tone(0.1) // 4])
    env = envelope(sound, rate)
    assert len(env) == pytest.approx(0.6 / FRAME_S, abs=1)
    assert min(env[1:9]) > 0.9  # the loud tone
    assert max(env[11:24]) == 0.0  # the silence
    assert 0.15 < env[27] < 0.4  # the quiet tone, a quarter as loud
    assert envelope(np.zeros(1000, np.int16), rate) == [0.0] * 3  # 441 samples a frame


def test_an_estimated_envelope_rises_per_syllable_and_pauses_at_commas() -> None:
    env = estimate("Can I have a hug, please?")
    bumps = sum(1 for a, b in itertools.pairwise(env) if a == 0.0 and b > 0.0)
    assert bumps >= 6 and env[-1] == 0.0 and max(env) <= 1.0
    assert estimate("...") == [0.0] * (3 * round(0.09 / FRAME_S)) + [0.0]


def fake_espeak(argv: list[str], **_: Any) -> subprocess.CompletedProcess[bytes]:
    path = Path(argv[argv.index("-w") + 1])
    with wave.open(str(path), "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(22050)
        w.writeframes(tone(0.5).tobytes())
    return subprocess.CompletedProcess(argv, 0, b"", b"")


def test_the_voice_renders_with_espeak_and_plays_the_same_file() -> None:
    started: list[list[str]] = []

    class Player:
        returncode = 0

        def poll(self) -> int:
            return 0

    def spawn(argv: list[str]) -> Any:
        started.append(argv)
        assert Path(argv[-1]).is_file()  # the rendered file, while it plays
        return Player()

    which = {"espeak-ng": "/usr/bin/espeak-ng", "aplay": "/usr/bin/aplay"}.get
    voice = Voice("auto", "en-us", which=which, run=fake_espeak, spawn=spawn)
    u = voice.render("hello")
    assert u.source == "espeak-ng" and u.duration_s == pytest.approx(0.5, abs=0.03)
    assert voice.play(u) and started[0][:2] == ["/usr/bin/aplay", "-q"]
    voice.poll()  # finished: the file is gone
    assert u.wav is not None and not u.wav.exists()


def test_without_espeak_or_a_player_the_mouth_still_has_an_envelope(
    caplog: pytest.LogCaptureFixture,
) -> None:
    caplog.set_level(logging.INFO)
    nothing = Voice("auto", which=lambda _: None)
    u = nothing.render("hello there")
    assert u.source == "estimate" and max(u.envelope) > 0.5 and not nothing.play(u)
    assert "no espeak-ng installed" in caplog.text
    silent = Voice("auto", which={"espeak-ng": "/bin/espeak-ng"}.get, run=fake_espeak)
    u = silent.render("hi")
    assert not silent.play(u) and "speaking silently" in caplog.text
    assert u.wav is not None and not u.wav.exists()


def test_a_failing_espeak_falls_back_to_the_estimate(caplog: pytest.LogCaptureFixture) -> None:
    def broken(argv: list[str], **_: Any) -> subprocess.CompletedProcess[bytes]:
        raise subprocess.CalledProcessError(1, argv, b"", b"no voice named 'xx'")

    u = Voice("auto", "xx", which=lambda _: "/bin/espeak-ng", run=broken).render("hi")
    assert u.source == "estimate" and "no voice named 'xx'" in caplog.text


def test_asking_for_what_is_not_installed_fails_at_start() -> None:
    with pytest.raises(VoiceError, match="espeak-ng is not on PATH"):
        Voice("espeak", which=lambda _: None)
    with pytest.raises(VoiceError, match="player=mpv"):
        Voice("log", player="mpv", which=lambda _: None)
    assert Voice("log", which=lambda _: "/bin/x").program is None  # log never looks


def test_a_missing_dependency_names_the_extra_to_install() -> None:
    from common.cli import missing_package

    text = missing_package("face", ModuleNotFoundError("No module named 'aiohttp'", name="aiohttp"))
    assert text == (
        "huggiebot face: the Python package 'aiohttp' is not installed; "
        "install the 'face' extra (uv sync --extra ...)"
    )
