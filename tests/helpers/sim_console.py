"""What ``huggiebot sim`` told on its console and in its run folder, once interrupted."""

from __future__ import annotations

import json
import re
import signal
from pathlib import Path
from typing import Any

from tests.helpers.procs import Proc

RELEASE = re.compile(
    r"hug (\d+): released: (\w+) \(([^)]*)\); free (\d+\.\d) s (after|before) the visitor's wish"
)


def interrupt_and_read(sim: Proc, runs: Path) -> tuple[str, dict[str, Any]]:
    """Ctrl-C the launcher; its console output and its run folder's summary.json."""
    sim.signal(signal.SIGINT)
    assert sim.wait(timeout=60) in (0, 130), sim.stderr()[-3000:]
    out = sim.stdout()
    assert "Traceback" not in sim.stderr(), sim.stderr()[-3000:]
    folder = re.search(r"run folder: (\S+) \(logs, summary.json\)", out)
    assert folder, out[-3000:]
    path = Path(folder.group(1))
    assert path.parent == runs and re.fullmatch(r"\d{4}-\d\d-\d\d_\d\d-\d\d-\d\d(-\d+)?", path.name)
    assert (path / "sensor.log").is_file() and (path / "perception.log").is_file()
    assert f"logs kept in {path}" in sim.stderr()
    return out, json.loads((path / "summary.json").read_text())
