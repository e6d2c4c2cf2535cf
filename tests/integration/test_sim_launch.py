"""`huggiebot sim`: the whole simulated robot hugs a simulated visitor, then stops cleanly."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from tests.helpers.procs import Procs

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def sim_model(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The model `huggiebot sim` trains when it has none, made once for these tests."""
    from sim.launch import ensure_model

    path = tmp_path_factory.mktemp("sim") / "gesture.onnx"
    ensure_model(path)
    return path


def test_the_simulated_robot_hugs_a_visitor_and_stops_cleanly(procs: Procs, tmp_path: Path) -> None:
    model = tmp_path / "gesture.onnx"  # missing: the sim trains its own first
    sim = procs.huggiebot(
        "sim", "--duration", "45", "--summary-every", "1", "--model", str(model), name="sim"
    )
    assert sim.wait(timeout=150) == 0, sim.stderr()[-3000:]
    err = sim.stderr()
    assert model.exists()
    assert "world:" in err and "hugging: the arms closed" in err, err[-3000:]
    done = re.search(r"simulation stopped after (\d+) visitor\(s\) and (\d+) hug\(s\)", err)
    assert done and int(done.group(2)) >= 1, err[-3000:]
    rates = [float(m.group(1)) for m in re.finditer(r"chest ([\d.]+) Hz", sim.stdout())]
    assert rates and 40 <= sorted(rates)[len(rates) // 2] <= 50, sim.stdout()[-2000:]
    assert "robot: closing" in sim.stdout() or "robot: embraced" in sim.stdout()
    assert "Traceback" not in err


def test_killing_perception_mid_hug_releases_the_visitor(procs: Procs, sim_model: Path) -> None:
    """No dead service can trap a user: SIGKILL perception while the arms hold someone."""
    import os
    import signal
    import subprocess

    from tests.helpers.procs import wait_until

    model = sim_model
    sim = procs.huggiebot(
        "sim", "--duration", "45", "--summary-every", "1", "--model", str(model), name="sim"
    )
    sim.wait_for_output("hugging: the arms closed", timeout=120)
    found = subprocess.run(
        ["pgrep", "-f", f"perception --model {model}"],
        capture_output=True,
        text=True,
        check=False,
    ).stdout.split()
    assert found, "perception child not found"
    os.kill(int(found[0]), signal.SIGKILL)
    killed = sim.stderr().count("world:")
    sim.wait_for_output("perception exited with code -9; restarting", timeout=5)
    wait_until(
        lambda: (
            "the arms opened"
            in "\n".join(line for line in sim.stderr().splitlines()[-50:] if "world:" in line)
            or None
        ),
        timeout=5,
    )
    assert sim.stderr().count("world:") > killed
    assert sim.wait(timeout=90) == 0
    logs = re.search(r"logs kept in (\S+)", sim.stderr())
    assert logs
    behavior_log = (Path(logs.group(1)) / "behavior.log").read_text()
    assert "service_lost:perception" in behavior_log
