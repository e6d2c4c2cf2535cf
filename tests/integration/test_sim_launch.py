"""`huggiebot sim`: the whole simulated robot hugs a simulated visitor, then stops cleanly."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from tests.conftest import SimulatedHug

pytestmark = pytest.mark.robot


def test_the_simulated_robot_hugs_a_visitor_on_the_secure_bus_and_stops_cleanly(
    simulated_hug: SimulatedHug,
) -> None:
    """Every service is a client of a router with mutual TLS and the access table, so if the
    table lacked a key some service needs, no hug would happen. (The open default bus runs the
    whole robot in the fault-injection suite; the sim training its own model when it has none,
    in the fresh-machine test.)"""
    sim = simulated_hug
    assert sim.code == 0, sim.stderr[-3000:]
    err = sim.stderr
    assert sim.model.exists() and sim.recording.exists()
    assert "world:" in err and "hugging: the arms closed" in err, err[-3000:]
    done = re.search(r"simulation stopped after (\d+) visitor\(s\) and (\d+) hug\(s\)", err)
    assert done and int(done.group(2)) >= 1, err[-3000:]
    rates = [float(m.group(1)) for m in re.finditer(r"chest ([\d.]+) Hz", sim.stdout)]
    assert rates and 40 <= sorted(rates)[len(rates) // 2] <= 50, sim.stdout[-2000:]
    assert "robot: closing" in sim.stdout or "robot: embraced" in sim.stdout
    assert "Traceback" not in err
    assert "secure bus: mutual TLS" in err
    everyone = "up: arms,arms-sim,behavior,console,face,perception,router,sensor,sim,vision"
    assert everyone in sim.stdout, sim.stdout[-2000:]
    logs = re.search(r"logs kept in (\S+)", err)
    assert logs, err[-2000:]
    for log in Path(logs.group(1)).glob("*.log"):
        text = log.read_text()
        assert "mutual TLS as" in text or log.stem == "router", log
        assert "not among" not in text and "Traceback" not in text, (log, text[-2000:])
    face = (Path(logs.group(1)) / "face.log").read_text()  # it heard behavior on the router
    assert re.search(r"speech( \([^)]*\))?: Can I have a hug, please\?", face), face[-2000:]
