"""The face's settings (section ``[face]``, env ``HUGGIEBOT_FACE_<FIELD>``) and the
command-line options that set them."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from common.config import setting
from common.options import Option
from common.web import check_listen


@dataclass(frozen=True)
class FaceSettings:
    http: str = setting(
        "127.0.0.1:8470",
        "HOST:PORT of the face page; another address than loopback shows the face (and what "
        "the robot says) to that network",
        check=check_listen,
    )
    speak: Literal["auto", "espeak", "log"] = setting(
        "auto", "the voice: espeak-ng if installed (auto), espeak-ng or fail, or only the log"
    )
    voice: str = setting("en", "espeak-ng voice (espeak-ng --voices lists them)")
    player: str = setting(
        "auto", "audio player of the rendered speech: auto (aplay, paplay, pw-play), none, a name"
    )
    image_width: int = setting(1280, "the camera image's width, for the eyes", lo=16, hi=4096)
    image_height: int = setting(720, "the camera image's height, for the eyes", lo=16, hi=4096)


OPTIONS = (
    Option(
        "--http",
        "http",
        "where the page is served (default 127.0.0.1:8470)",
        metavar="HOST:PORT",
    ),
    Option("--speak", "speak", "auto, espeak or log"),
    Option("--voice", "voice", "espeak-ng voice, e.g. en, en-us, de"),
    Option("--player", "player", "auto, none, or an audio player's name"),
)
