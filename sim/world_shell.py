"""The world's shell: the story (``sim/world.py``) played live, on the bus and the chest board.

``sim/world.py``'s ``Story`` is the world's pure core: given time and what the robot does, it
says what the visitor does. ``WorldShell`` is its imperative shell, the one place where the
simulated world meets the robot: it keeps the story's clock, feeds it the robot's speech, arm
events and the arm simulator's contacts, and turns its decisions into

- the chest: the fake chest board's signal (the hug's pressure and microphone samples on the
  room's resting pressure, with the sensor's noise), on a pty or on TCP;
- the camera: depth frames of the visitor's walk (and of a scenario's other people) on
  camera/depth, at ``CAMERA_HZ``; or, without a camera (``huggiebot sim --no-camera``), where
  those people stand, on sim/truth with label ``people`` at the same rate, for vision's
  stand-in (``sim/camera/stand_in.py``) to turn into what vision would see;
- the torso: SimPerson on sim/person, for the arm simulator to hug;
- the truth: SimTruth on sim/truth, label ``visitor`` (who is there, when they want out) and
  label ``touch`` (what the hands do, each change stamped on the chest samples' clock); with
  scenario files, the visitor's truth also names the scenario, the visitor's number in it,
  their true height and how many scenarios are over.

Both ``huggiebot sim`` and ``huggiebot sim --world-only`` run it. The arms are not part of it:
``sim/arms/world.py``'s ``ArmsWorld`` is their physics, run by ``huggiebot arms-sim``, which
hugs the torso this shell announces and says on sim/truth whether an arm touches it.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from common.fields import Scalar
from common.messages import ArmEvent, DepthFrame, ServiceStatus, SimPerson, SimTruth, Speech
from common.runtime import Publisher, Service
from sim.camera.camera import CameraSim
from sim.camera.noise import NoiseModel
from sim.camera.scenario import Scenario
from sim.chestboard import Address, FakeChestBoard
from sim.world import Story, TouchTruth

log = logging.getLogger("huggiebot.sim")

CAMERA_HZ = 15.0
TOUCH_CHECK_S = 0.05  # how often the touch truth is checked for a change (publishing latency)
TOUCH_REFRESH_S = 1.0  # the current touch truth again, for a listener who joined late
RESTING_PA = 100_800.0  # the untouched chamber: room pressure plus its inflation


class WorldShell:
    """Plays ``story`` live: the chest board's signal, the camera, the torso, the truth."""

    def __init__(
        self,
        service: Service,
        story: Story,
        link: Path | None,
        listen: Address | None = None,
        *,
        camera: bool = True,
    ) -> None:
        """The board on a pty at ``link`` or on TCP at ``listen``: one of them; without a
        ``camera``, the people's places instead of depth frames."""
        self.service = service
        self.story = story
        self.lock = threading.Lock()
        self.started = time.monotonic()
        self.board = FakeChestBoard(self._touch(), link, listen=listen)
        self.camera = CameraSim(
            Scenario("nobody", (), float("inf")),
            CAMERA_HZ,
            noise=NoiseModel(),
            seed=story.seed,
            start_time=time.time(),
        )
        self._shown: tuple[int, ...] = (-1, -1)
        self._logged = 0
        self._touch_sent = -float("inf")  # monotonic time of the last touch truth
        self._touch_since = time.time()  # Unix time of the current touch state's change
        keys = service.keys
        self.person = service.publisher(keys.sim_person, SimPerson)
        self.truth = service.publisher(keys.sim_truth, SimTruth)
        service.subscribe(keys.behavior_say, Speech, self.on_speech)
        service.subscribe(keys.arms_event, ArmEvent, self.on_arm_event)
        service.subscribe(keys.sim_truth, SimTruth, self.on_truth)
        service.subscribe(keys.status("behavior"), ServiceStatus, self.on_behavior_status)
        service.every(0.1, self.tick)
        service.every(TOUCH_CHECK_S, self.publish_touch)
        if camera:
            frames = service.publisher(keys.camera_depth, DepthFrame)
            service.thread(lambda stop: self.film(stop, frames), name="camera")
        else:  # on the worker, as the other truths: one publisher, one thread, seq in order
            service.every(1.0 / CAMERA_HZ, self.put_people)

    def now(self) -> float:
        return time.monotonic() - self.started

    def unix(self, story_t: float) -> float:
        """A story time as Unix time: the mapping the sensor makes of the board's clock (both
        count from the same monotonic clock), so it lines up with the chest samples' t."""
        return time.time() + story_t - self.now()

    def _touch(self) -> Iterator[tuple[float, int]]:
        rng = np.random.default_rng(self.story.seed)
        while True:
            with self.lock:
                felt = self.story.touch_sample(self.now())
            noise = float(rng.normal(0.0, 3.2))
            if felt is None:
                yield RESTING_PA + noise, int(rng.integers(3, 9))
            else:
                yield RESTING_PA + felt[0] + noise, felt[1]

    def on_speech(self, msg: Speech, _key: str) -> None:
        with self.lock:
            self.story.heard(self.now(), msg.text)

    def on_arm_event(self, msg: ArmEvent, _key: str) -> None:
        with self.lock:
            reason = msg.detail.get("reason")
            self.story.arm_event(self.now(), msg.kind, reason if isinstance(reason, str) else "")

    def on_behavior_status(self, msg: ServiceStatus, _key: str) -> None:
        if msg.detail.get("ready") is True:
            with self.lock:
                self.story.robot_up(self.now())

    def on_truth(self, msg: SimTruth, _key: str) -> None:
        if msg.label == "arms":
            with self.lock:
                self.story.touch(self.now(), bool(msg.fields.get("touches")))

    def tick(self) -> None:
        with self.lock:
            self.story.advance(self.now())
            for line in self.story.log[self._logged :]:
                log.info("world: %s", line.strip())
            self._logged = len(self.story.log)
            guest = self.story.guest
            present = self.story.torso_present and guest is not None
            lean = self.story.lean_n(self.now())
            height = guest.body.height_m if guest else 1.7
            girth = guest.girth_m if guest else 1.0
            path_version = (
                guest.number if guest else -1,
                len(guest.visitor.waypoints) if guest else 0,
                len(self.story.others),
                self.story.scene,
            )
            visitor = self._visitor_truth()
            if path_version != self._shown:
                self._shown = path_version
                people = (guest.visitor.person(),) if guest else ()
                self.camera.scenario = Scenario(
                    "visitor" if guest else "nobody",
                    (*people, *self.story.others),
                    float("inf"),
                )
        self.person.put(
            SimPerson(
                seq=self.person.next_seq(),
                t=time.time(),
                present=present,
                girth_m=girth,
                height_m=float(np.clip(height, 1.0, 2.3)),
                gap_m=0.0,
                lean_n=lean,
            )
        )
        self.truth.put(
            SimTruth(seq=self.truth.next_seq(), t=time.time(), label="visitor", fields=visitor)
        )

    def publish_touch(self) -> None:
        """What the visitor's hands do: each change stamped with its moment, and the current
        state again every TOUCH_REFRESH_S (t = now, ``since`` = the change)."""
        with self.lock:
            changes = self.story.touch_changes(self.now())
            current = self.story.touch_now
        for change in changes:
            self._touch_since = self.unix(change.at)
            self._put_touch(change, self._touch_since)
        if not changes and time.monotonic() - self._touch_sent >= TOUCH_REFRESH_S:
            self._put_touch(current, time.time())

    def _put_touch(self, touch: TouchTruth, t: float) -> None:
        fields: dict[str, Scalar] = {
            "action": touch.action,
            "contact": touch.contact,
            "visitor": touch.visitor,
            "hug": touch.hug,
            "since": self._touch_since,
        }
        self.truth.put(SimTruth(seq=self.truth.next_seq(), t=t, label="touch", fields=fields))
        self._touch_sent = time.monotonic()

    def _visitor_truth(self) -> dict[str, Scalar]:
        """Who is there and, once hugging, when they want out (Unix time), for tests."""
        story, guest = self.story, self.story.guest
        wish = guest.wish_at if guest is not None else float("inf")
        return {
            "visitor": guest.number if guest else 0,
            "stage": story.stage.value,
            "hugs": story.hugs,
            "leans_back": bool(guest and guest.leans_back),
            "wish_t": time.time() + wish - self.now() if wish != float("inf") else None,
            **self._scenario_truth(),
        }

    def _scenario_truth(self) -> dict[str, Scalar]:
        """Which scenario file is being played (none: the default story's fields only)."""
        story, guest = self.story, self.story.guest
        if not story.scenarios:
            return {}
        spec = story.scenarios[story.scene] if story.scene >= 0 else None
        return {
            "scenario": spec.name if spec else "",
            "scene": story.scene + 1,
            "scene_visitor": guest.in_scene if guest else 0,
            "height_m": guest.body.height_m if guest else None,
            "scenes_done": story.scenes_done,
            "done": story.done,
        }

    def film(self, stop: threading.Event, frames: Publisher[DepthFrame]) -> None:
        period = 1.0 / CAMERA_HZ
        next_t = time.monotonic()
        while not stop.is_set():
            next_t += period
            with self.lock:
                t = self.now()
            frames.put(self.camera.frame(t, seq=frames.next_seq()))
            delay = next_t - time.monotonic()
            if delay > 0:
                stop.wait(delay)
            else:
                next_t = time.monotonic()

    def put_people(self) -> None:
        """Where the camera's people stand now, stamped as a frame taken now would be."""
        # here, not at the top: it needs vision's core (OpenCV), which the world's own image
        # (compose's sim profile, always with a camera) does not carry
        from sim.camera import ideal

        with self.lock:
            t = self.now()
            people = ideal.standing(self.camera.scenario.people, t)
        stamp = self.camera.start_time + t
        fields = ideal.fields(people)
        self.truth.put(SimTruth(seq=self.truth.next_seq(), t=stamp, label="people", fields=fields))
