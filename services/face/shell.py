"""``huggiebot face``: the robot's face as a web page, and its voice.

HuggieBot 3.0 has a screen under its camera whose face moves its mouth while the robot speaks.
This service serves that face (``services/face/static``) at ``http://127.0.0.1:8470/`` for a
kiosk browser on the robot's screen, and speaks: behavior publishes each sentence on
behavior/say; the face renders it with espeak-ng, plays it, and sends the page the sound's own
loudness envelope as playback starts, so mouth and voice stay together (``voice``). The face's
expression follows behavior/state, and its eyes turn toward the attended user from vision/user
(beyond the paper). A behavior whose liveliness token is gone shows as a fault; a latched
emergency stop (behavior's ``stopped``) shows as a fault with a notice that an operator must
reset it.

Speech is rendered and played on a thread of its own, never on the runtime's worker; a new
sentence stops the one still playing. The page needs nothing from the network: its files are
served from here.
"""

from __future__ import annotations

import argparse
import logging
import queue
import threading
from pathlib import Path
from typing import Any, Final

from common import messages as msg
from common.config import ConfigError, Source
from common.runtime import Service, ServiceSpec
from common.web import ListenError, PageServer, bind, is_loopback, parse_listen
from services.face.expression import UNKNOWN, expression_of, gaze_of, notice_of
from services.face.settings import OPTIONS, FaceSettings
from services.face.voice import FRAME_S, Utterance, Voice, VoiceError

STATIC: Final = Path(__file__).with_name("static")
log = logging.getLogger("huggiebot.face")
SPEC = ServiceSpec("face", FaceSettings, OPTIONS)


class FaceShell:
    """Bus messages → page messages; sentences → the voice thread."""

    def __init__(self, service: Service, settings: FaceSettings, pages: PageServer, voice: Voice):
        self.service = service
        self.settings = settings
        self.pages = pages
        self.voice = voice
        self.sentences: queue.Queue[msg.Speech] = queue.Queue(maxsize=16)
        self.spoken = 0
        self.state = UNKNOWN
        k = service.keys
        service.subscribe(k.behavior_state, msg.BehaviorState, self.on_state)
        service.subscribe(k.status("behavior"), msg.ServiceStatus, self.on_behavior_status)
        service.subscribe(k.behavior_say, msg.Speech, self.on_speech)
        service.subscribe(k.vision_user, msg.UserObservation, self.on_user)
        service.watch_alive(self.on_alive, "behavior")
        service.thread(pages.serve, "pages")
        service.thread(self.speak_loop, "voice")
        service.on_start(lambda: self.show(UNKNOWN, "no behavior heard yet"))
        service.on_start(lambda: log.info("face on %s", pages.url()))
        service.status_detail = self.detail

    def show(self, state: str, reason: str) -> None:
        self.state = state
        self.pages.send(
            {
                "type": "state",
                "state": state,
                "reason": reason,
                "expression": expression_of(state),
                "notice": notice_of(state),
            }
        )

    def on_state(self, m: msg.BehaviorState, _key: str) -> None:
        self.show(m.state, m.reason)

    def on_behavior_status(self, m: msg.ServiceStatus, _key: str) -> None:
        """A face started after behavior has seen no state change yet: behavior's status
        (every second) says its phase. Used only then, so an older status never overrides a
        newer state message."""
        phase = m.detail.get("phase")
        if self.state == UNKNOWN and isinstance(phase, str) and m.state == "running":
            self.show(phase, "from behavior's status")

    def on_alive(self, service: str, alive: bool) -> None:
        if not alive:
            self.show(UNKNOWN, f"{service} is not running")

    def on_user(self, m: msg.UserObservation, _key: str) -> None:
        gaze = gaze_of(m, self.settings.image_width, self.settings.image_height)
        x, y = gaze or (0.0, 0.0)
        self.pages.send({"type": "gaze", "present": gaze is not None, "x": x, "y": y})

    def on_speech(self, m: msg.Speech, _key: str) -> None:
        try:
            self.sentences.put_nowait(m)
        except queue.Full:
            log.warning("speech dropped (16 sentences are waiting): %s", m.text)

    def speak_loop(self, stop: threading.Event) -> None:
        """The voice thread: render, start playing, tell the pages, one sentence at a time."""
        while not stop.is_set():
            self.voice.poll()
            try:
                m = self.sentences.get(timeout=0.1)
            except queue.Empty:
                continue
            utterance = self.voice.render(m.text)
            audible = self.voice.play(utterance)
            self.spoken += 1
            self.pages.send(speech_message(utterance, self.spoken, audible))
        self.voice.stop()

    def detail(self) -> dict[str, Any]:
        c = self.pages.counters
        return {
            "state": self.state,
            "spoken": self.spoken,
            "voice": "espeak-ng" if self.voice.renders else "log",
            "player": self.voice.player or "none",
            "pages": c.pages,
            "page_refused": c.refused,
            "page_dropped": c.dropped,
        }


def speech_message(u: Utterance, index: int, audible: bool) -> dict[str, Any]:
    return {
        "type": "speech",
        "id": index,
        "text": u.text,
        "frame_s": FRAME_S,
        "envelope": list(u.envelope),
        "source": u.source,
        "audible": audible,
    }


def configure(parser: argparse.ArgumentParser) -> None:
    parser.description = (
        "Serve the robot's face as a web page (open it in a kiosk browser on the robot's "
        "screen: chromium --kiosk http://127.0.0.1:8470/) and speak what behavior says "
        "(behavior/say) with espeak-ng, the mouth moving with the sound. The expression follows "
        "behavior/state; the eyes follow the user (vision/user)."
    )
    SPEC.add_options(parser)


def run(args: argparse.Namespace, source: Source) -> int:
    service, face = SPEC.start(args, source)
    try:
        voice = Voice(face.speak, face.voice, face.player)
        host, port = parse_listen(face.http)
        sock = bind(host, port)
    except (VoiceError, ListenError) as exc:
        raise ConfigError(f"face: {exc}") from None
    if not is_loopback(host):
        log.warning("the face is served beyond this machine, on %s", face.http)
    pages = PageServer(
        STATIC,
        sock,
        keep=("state", "gaze"),
        takes_messages=False,
        greeting={"type": "hello", "service": "face", "robot": service.keys.robot},
    )
    FaceShell(service, face, pages, voice)
    return service.run()
