"""One perception process serves two robots at once, each under its own keys."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

from common.bus import open_session
from common.config import BusSettings
from common.keys import Keys
from common.messages import ChestSample, ContactEvent, GestureEstimate
from tests.helpers.bus_probe import Probe
from tests.helpers.procs import Procs, wait_until

pytestmark = pytest.mark.integration


def test_two_robots_one_process(procs: Procs, bus_port: int, gesture_model: Path) -> None:
    perception = procs.huggiebot(
        "perception", "--all-robots", "--model", str(gesture_model), name="p"
    )
    perception.wait_for_output("bus open", timeout=20)
    robots = ("left-lab", "right-lab")
    with (
        Probe(bus_port, Keys.fleet().perception_gesture, GestureEstimate) as gestures,
        Probe(bus_port, Keys.fleet().perception_contact, ContactEvent) as contacts,
    ):
        session = open_session(BusSettings(port=bus_port))
        pubs = {r: session.declare_publisher(Keys(r).chest_sample) for r in robots}
        time.sleep(0.5)
        rng = np.random.default_rng(0)
        rise = {"left-lab": 60.0, "right-lab": 0.0}  # only the left robot is being hugged
        for k in range(1, 45 * 7):
            for r in robots:
                touch = rise[r] if k > 45 else 0.0
                msg = ChestSample(
                    seq=k,
                    t=time.time(),
                    pressure_pa=101_000.0 + touch + float(rng.normal(0, 2)),
                    mic=int(rng.integers(3, 30)),
                )
                pubs[r].put(msg.encode())
            time.sleep(1 / 180)  # 4x real time
        wait_until(gestures.snapshot, timeout=10)
        time.sleep(1.0)
        for pub in pubs.values():
            pub.undeclare()
        session.close()
    contact_keys = {key for key, _ in contacts.keyed()}
    gesture_keys = {key for key, _ in gestures.keyed()}
    assert contact_keys == {Keys("left-lab").perception_contact}
    assert gesture_keys == {Keys("left-lab").perception_gesture}
    assert perception.stderr().count("following the chest stream of robot") == 2
