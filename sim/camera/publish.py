"""``huggiebot camera-sim``: a simulated RealSense scenario on camera/depth, for manual tests.

Renders the chosen scenario in real time at ``--rate`` and publishes each DepthFrame on
``huggiebot/<robot>/camera/depth`` and what the people really do on ``sim/truth``; or, with
``--record FILE.db3``, writes the scenario into a RealSense recording (no bus) that
``huggiebot vision bag FILE.db3`` plays.
"""

from __future__ import annotations

import argparse
import logging
import threading
import time
from pathlib import Path

from common import logs
from common.config import Source
from common.messages import DepthFrame, SimTruth
from common.runtime import Service, ServiceSettings
from sim.camera.camera import CameraSim
from sim.camera.noise import NoiseModel
from sim.camera.scenario import SCENARIOS

log = logging.getLogger("huggiebot.camera-sim")


def configure(parser: argparse.ArgumentParser) -> None:
    parser.description = __doc__.split("\n\n")[1] if __doc__ else ""
    parser.add_argument("--scenario", choices=sorted(SCENARIOS), default="walk-in")
    parser.add_argument("--rate", type=float, default=30.0, help="frames per second (15-30)")
    parser.add_argument("--no-noise", action="store_true", help="perfect depth, no sensor noise")
    parser.add_argument("--seed", type=int, default=0, help="seed of the sensor noise")
    parser.add_argument("--loop", action="store_true", help="start the scenario again at its end")
    parser.add_argument("--record", type=Path, help="write a RealSense recording (.db3) instead")


def run(args: argparse.Namespace, source: Source) -> int:
    settings = ServiceSettings.load(source)
    logs.setup("camera-sim", settings.log)
    scenario = SCENARIOS[args.scenario]()
    noise = None if args.no_noise else NoiseModel()
    if args.record is not None:
        from sim.camera.recording import record

        sim = CameraSim(scenario, args.rate, noise, args.seed, start_time=time.time())
        n = record(sim.frames(), args.record, fps=round(args.rate))
        log.info("wrote %d frames of %s to %s", n, scenario.name, args.record)
        return 0
    service = Service("camera-sim", settings)
    depth = service.publisher(service.keys.camera_depth, DepthFrame)
    truth = service.publisher(service.keys.sim_truth, SimTruth)

    def play(stop: threading.Event) -> None:
        log.info("playing %s at %.0f Hz: %s", scenario.name, args.rate, scenario.about)
        while not stop.is_set():
            started = time.time()
            sim = CameraSim(scenario, args.rate, noise, args.seed, start_time=started)
            frame_no = 0
            while not stop.is_set():
                t = time.time() - started
                if t > scenario.duration_s:
                    break
                depth.put(sim.frame(t, seq=depth.next_seq()))
                truth.put(sim.truth_message(t, truth.next_seq()))
                frame_no += 1
                stop.wait(max(0.0, started + frame_no / args.rate - time.time()))
            if not args.loop:
                log.info("scenario %s finished", scenario.name)
                service.stop()
                return

    service.thread(play, name="camera-sim")
    return service.run()
