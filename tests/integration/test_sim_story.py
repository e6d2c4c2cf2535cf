"""`huggiebot sim` tells what happened: event lines, the end summary and summary.json.

The real processes on a real bus: the whole robot hugs a visitor who rubs, and the console
says the truth next to what perception felt, the robot's answer, and the release with its
reason and time (at the ordinary pace, whose slower walk vision follows more easily than
--quick's); the chest alone (--only-chest, --quick) is hugged by visitors on their own and
felt. Each run is stopped with Ctrl-C once the line it is waiting for has come, so the summary is
the one printed on an interrupt.
"""

from __future__ import annotations

import json
import re
import signal
from pathlib import Path
from typing import Any

import pytest

from tests.helpers.procs import Proc, Procs

pytestmark = [pytest.mark.integration, pytest.mark.timeout(240)]
RELEASE = re.compile(
    r"hug (\d+): released: (\w+) \(([^)]*)\); free (\d+\.\d) s (after|before) the visitor's wish"
)


def start(procs: Procs, runs: Path, model: Path, *extra: str) -> Proc:
    return procs.huggiebot(
        "sim",
        "--no-face",
        "--duration",
        "170",
        "--summary-every",
        "5",
        "--model",
        str(model),
        "--runs-dir",
        str(runs),
        *extra,
        name="sim",
    )


def interrupt_and_read(sim: Proc, runs: Path) -> tuple[str, dict[str, Any]]:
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


def test_the_console_tells_a_hug_truth_felt_answer_and_release(
    procs: Procs, tmp_path: Path, gesture_model: Path
) -> None:
    runs = tmp_path / "runs"
    sim = start(procs, runs, gesture_model, "--hug", "rub", "--lean-back", "never")
    sim.wait_for_output(RELEASE.pattern, timeout=150, stream="stdout")
    out, summary = interrupt_and_read(sim, runs)
    assert re.search(r"hug \d+: the arms closed around visitor \d+", out), out[-3000:]
    assert re.search(r"hug \d+: truth rub", out), out[-3000:]
    assert re.search(r"hug \d+: felt (hold|rub|pat|squeeze) \(truth (hold|rub|hands off)\)", out)
    assert re.search(r"hug \d+: robot answers \w+ with \w+ \(\w+, p \d\.\d\d\)", out), out[-3000:]
    release = RELEASE.search(out)
    assert release is not None
    reason, took = release.group(2), float(release.group(4))
    assert reason == "contact_off" and release.group(5) == "after", release.group(0)
    assert 0.0 <= took < 5.0, release.group(0)  # hands off, 0.5 s re-grip guard, the arms open
    assert summary["hugs"] >= 1 and summary["arms_closed"] >= 1
    assert summary["detection"]["rub"]["bouts"] >= 1
    assert summary["responses"]["chosen"], summary["responses"]
    times = summary["releases"]["contact_off"]
    assert times["count"] >= 1 and times["median_s"] is not None
    assert times["max_s"] >= took - 0.05  # the line shows tenths, the summary hundredths
    assert re.search(r"releases: contact_off \d+ \(wish to free median \d+\.\d s", out)
    assert re.search(r"== \d+ visitor\(s\), \d+ hug\(s\)", out)


def test_the_chest_alone_is_hugged_and_feels_the_touch(
    procs: Procs, tmp_path: Path, gesture_model: Path
) -> None:
    runs = tmp_path / "runs"
    sim = start(procs, runs, gesture_model, "--quick", "--only-chest", "--hug", "squeeze")
    sim.wait_for_output(r"hug \d+: felt squeeze \(truth squeeze\)", timeout=120, stream="stdout")
    out, summary = interrupt_and_read(sim, runs)
    assert re.search(r"visitor \d+ leaves: the hug is over", out) or summary["hugs"] >= 1
    squeeze = summary["detection"]["squeeze"]
    assert squeeze["bouts"] >= 1 and squeeze["felt"] >= 1, squeeze
    assert summary["arms_closed"] == 0 and summary["releases"] == {}
    assert "felt, per true gesture:" in out and "squeeze " in out
