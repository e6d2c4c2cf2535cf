"""`huggiebot sim --only-chest` tells what happened: the chest alone (--quick) is hugged by
visitors on their own, and the console says the truth next to what perception felt; the end
summary and summary.json after Ctrl-C. The whole robot's console (hugs, answers, releases) is
checked on the end-to-end run, tests/integration/test_e2e_hugs.py.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from tests.helpers.procs import Proc, Procs
from tests.helpers.sim_console import interrupt_and_read

pytestmark = [pytest.mark.robot, pytest.mark.timeout(240)]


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
