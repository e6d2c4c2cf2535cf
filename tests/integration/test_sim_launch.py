"""`huggiebot sim`: the simulated robot comes up, runs, and stops cleanly on its own."""

from __future__ import annotations

import re

import pytest

from tests.helpers.procs import Procs

pytestmark = pytest.mark.integration


def test_sim_runs_the_chest_pipeline_and_stops_cleanly(procs: Procs) -> None:
    sim = procs.huggiebot("sim", "--duration", "7", "--summary-every", "1", name="sim")
    assert sim.wait(timeout=40) == 0
    lines = [line for line in sim.lines() if "chest" in line]
    rates = [float(m.group(1)) for line in lines if (m := re.search(r"chest ([\d.]+) Hz", line))]
    assert rates and 40 <= rates[-1] <= 50, sim.stdout()
    assert "simulation stopped" in sim.stderr()
    assert "not built yet" in sim.stderr()
    assert "Traceback" not in sim.stderr()
