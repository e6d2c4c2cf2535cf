"""``huggiebot perception``: chest samples → contact events and gesture estimates.

One process can serve a fleet: with ``--all-robots`` it follows ``huggiebot/*/chest/sample``
and keeps one stream per robot id, publishing under each robot's own keys.

While chest samples flow and are classified, it sends each robot a Heartbeat
(``heartbeat/perception``, at most ``HEARTBEAT_S`` apart in the samples' own time): behavior
lets go of anyone held within half a second of it stopping, whether the board, the sensor or
perception froze.
"""

from __future__ import annotations

import argparse
import logging
import time
from dataclasses import dataclass, field

import numpy as np

from common.config import Source
from common.fields import Scalar
from common.keys import Keys, robot_of
from common.messages import ChestSample, ContactEvent, GestureEstimate, Heartbeat
from common.runtime import Service, ServiceSpec
from services.perception.classify import Classifier, load_classifier
from services.perception.model_file import ModelFileError
from services.perception.pipeline import PipelineError, pipeline_of
from services.perception.settings import OPTIONS, PerceptionSettings
from services.perception.stream import ChestStream, Contact, Window

log = logging.getLogger("huggiebot.perception")
HEARTBEAT_S = 0.1
SPEC = ServiceSpec("perception", PerceptionSettings, OPTIONS)


def configure(parser: argparse.ArgumentParser) -> None:
    parser.description = (
        "Classify the chest stream into hold, rub, pat and squeeze with the model from "
        "'huggiebot train'. Publishes ContactEvent on perception/contact (contact on, then on "
        "with the baseline after 150 samples, then off) and GestureEstimate on "
        "perception/gesture during contact: every 10 samples with the paper's pipeline, every "
        "5 with ours (the model file names its pipeline). Samples are placed on the model's "
        "45 Hz grid by their timestamps: another board rate is resampled, loudly."
    )
    SPEC.add_options(parser)


@dataclass
class RobotStream:
    keys: Keys
    stream: ChestStream
    last_arrival: float = 0.0
    stale: bool = False
    published_seq: dict[str, int] = field(default_factory=dict)
    handled: int = 0
    last_heartbeat: float = 0.0
    rate_said: str = ""  # what was last said about the board's rate ("", resampling, refused)


class PerceptionShell:
    def __init__(self, service: Service, settings: PerceptionSettings, classifier: Classifier):
        self.service = service
        self.settings = settings
        self.classifier = classifier
        self.pipeline = pipeline_of(classifier.model.meta)
        self.stream_settings = self.pipeline.stream(step=settings.step or None)
        self.robots: dict[str, RobotStream] = {}
        keys = Keys.fleet() if settings.all_robots else service.keys
        # One robot's perception is part of its safety chain: a failing handler restarts the
        # process. A fleet's is not one robot's, and its 13,500 samples/s would overrun the
        # priority inbox that critical subscriptions use.
        critical = not settings.all_robots
        service.subscribe(keys.chest_sample, ChestSample, self.on_sample, critical=critical)
        service.every(0.1, self.check_stale, critical=True)
        service.status_detail = self.detail

    def robot(self, key: str) -> RobotStream:
        robot = robot_of(key)
        found = self.robots.get(robot)
        if found is None:
            found = RobotStream(Keys(robot), ChestStream(self.stream_settings))
            self.robots[robot] = found
            log.info("following the chest stream of robot %s", robot)
        return found

    def on_sample(self, msg: ChestSample, key: str) -> None:
        arrival = time.monotonic()
        rs = self.robot(key)
        rs.last_arrival = arrival
        if rs.stale:
            rs.stale = False
            log.info("chest stream of %s is back", rs.keys.robot)
        for out in rs.stream.feed(msg.seq, msg.t, msg.pressure_pa, float(msg.mic)):
            if isinstance(out, Contact):
                self.publish_contact(rs, out)
            else:
                self.publish_gesture(rs, out, arrival)
        rs.handled += 1
        if rs.handled % 45 == 0:
            self.say_rate(rs)
        # paced in message time, like every logic timer: a replay at 5x still shows behavior
        # a heartbeat every 0.1 s of its clock (a clock that went back, a replay looping,
        # sends one at once). Stamped now, or with the sample's time when that is later (a
        # fast replay runs ahead of the wall clock); never with an old sample's time, which
        # would set a fresh behavior's clock into the past.
        if not 0.0 <= msg.t - rs.last_heartbeat < HEARTBEAT_S:
            rs.last_heartbeat = msg.t
            beat = Heartbeat(
                seq=self._seq(rs, "heartbeat"),
                t=max(time.time(), msg.t),
                service="perception",
                handled=rs.handled,
            )
            self.service.put(rs.keys.heartbeat("perception"), beat)

    def _seq(self, rs: RobotStream, kind: str) -> int:
        rs.published_seq[kind] = rs.published_seq.get(kind, 0) + 1
        return rs.published_seq[kind]

    def publish_contact(self, rs: RobotStream, c: Contact) -> None:
        self.service.put(
            rs.keys.perception_contact,
            ContactEvent(
                seq=self._seq(rs, "contact"),
                t=c.t,
                on=c.on,
                baseline_pa=c.baseline_pa,
                baseline_mic=c.baseline_mic,
            ),
        )

    def say_rate(self, rs: RobotStream) -> None:
        """Loudly, once per change: the board is resampled onto the model's grid, or refused."""
        grid = rs.stream.grid
        problem = grid.rate_problem()
        said = "refused" if problem else "resampling" if grid.resampling() else ""
        if said == rs.rate_said:
            return
        rs.rate_said = said
        if problem:
            log.error("%s: %s; no gesture estimates until it is back", rs.keys.robot, problem)
        elif said:
            log.warning(
                "%s: the chest board sends %.1f Hz, not the model's %g Hz: windows are "
                "resampled onto the model's time grid",
                rs.keys.robot,
                grid.board_rate() or 0.0,
                grid.rate_hz,
            )
        else:
            log.info("%s: the chest board is back at the model's rate", rs.keys.robot)

    def publish_gesture(self, rs: RobotStream, w: Window, arrival: float) -> None:
        context = np.asarray([w.context], dtype=np.float64) if w.context else None
        (est,) = self.classifier.classify(w.samples[None], context)
        self.service.put(
            rs.keys.perception_gesture,
            GestureEstimate(
                seq=self._seq(rs, "gesture"),
                t=w.t,
                window_end_seq=w.end_seq,
                label=est.label,
                probabilities=est.probabilities,
                latency_ms=(time.monotonic() - arrival) * 1e3,
                gap=w.gap,
            ),
        )

    def check_stale(self) -> None:
        now = time.monotonic()
        for rs in self.robots.values():
            if not rs.stale and now - rs.last_arrival > self.settings.stale_s:
                rs.stale = True
                log.warning(
                    "chest stream of %s is stale: no sample for %.1f s",
                    rs.keys.robot,
                    now - rs.last_arrival,
                )

    def detail(self) -> dict[str, Scalar]:
        stale = sorted(r for r, s in self.robots.items() if s.stale)
        return {
            "robots": len(self.robots),
            "stale": ",".join(stale)[:200],
            "gaps": sum(s.stream.gaps for s in self.robots.values()),
            "refused_windows": sum(s.stream.refused for s in self.robots.values()),
            "regrips": sum(s.stream.rejoined for s in self.robots.values()),
            "resampling": ",".join(sorted(r for r, s in self.robots.items() if s.rate_said))[:200],
            "model": self.settings.model[-200:],
        }


def run(args: argparse.Namespace, source: Source) -> int:
    service, perception = SPEC.start(args, source)
    try:
        classifier = load_classifier(perception.model)
        pipeline = pipeline_of(classifier.model.meta)
    except (ModelFileError, PipelineError) as exc:
        log.error("%s", exc)
        return 2
    meta = classifier.model.meta
    log.info(
        "model %s: pipeline %s, W=%d O=%d T=%.2f, classes %s, trained %s (%s)",
        perception.model,
        pipeline.name,
        meta.window,
        meta.overlap,
        meta.threshold,
        list(meta.classes),
        meta.created,
        meta.protocol,
    )
    PerceptionShell(service, perception, classifier)
    return service.run()
