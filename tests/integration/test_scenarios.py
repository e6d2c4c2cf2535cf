"""The paper's ordinary visitor (scenarios/01_ordinary.toml) end to end: ``huggiebot sim
--scenario scenarios/01_ordinary.toml`` (every service a real process on a real bus on
127.0.0.1, the chest board on a pty, the JACO arms in MuJoCo) plays it and checks its expected
outcome; the test reads its verdict from the run's summary.json and fails with what the
launcher told (every check: expected, got).

Every shipped scenario runs in lockstep (tests/unit/test_scenario_lockstep.py: the same story
and checks on the services' cores, faster than real time); this one file through every real
process shows the verdicts hold over the bus too. The run takes about 40-70 s after a start-up
of 20-40 s. The launcher's exit status says whether the expectation held, which is what the
last test checks.
"""

from __future__ import annotations

import json
import re
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from sim.scenario import load_all
from tests.helpers.procs import free_port, loopback_env, processes

ORDINARY = Path(__file__).parents[2] / "scenarios" / "01_ordinary.toml"
SPECS = load_all(ORDINARY)
START_UP_S = 120.0  # every service ready, on a loaded machine
PER_SCENARIO_S = 150.0  # a scenario's limit is at most this (the files say 60-100 s)
pytestmark = [
    pytest.mark.robot,
    pytest.mark.timeout(START_UP_S + PER_SCENARIO_S * len(SPECS) + 120),
]


@dataclass
class Run:
    code: int
    out: str
    summary: dict[str, Any]

    def verdict(self, name: str) -> dict[str, Any]:
        found = [v for v in self.summary.get("scenarios", []) if v["name"] == name]
        assert found, f"no verdict for {name!r}:\n{self.out[-3000:]}"
        return found[0]


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory, gesture_model: Path) -> Iterator[Run]:
    workdir = tmp_path_factory.mktemp("scenarios")
    runs = workdir / "runs"
    with processes(workdir, loopback_env(free_port())) as procs:
        sim = procs.huggiebot(
            "sim",
            "--scenario",
            str(ORDINARY),
            "--model",
            str(gesture_model),
            "--no-face",
            "--summary-every",
            "10",
            "--runs-dir",
            str(runs),
            name="sim",
        )
        code = sim.wait(timeout=START_UP_S + PER_SCENARIO_S * len(SPECS))
        out = sim.stdout()
        assert "Traceback" not in sim.stderr(), sim.stderr()[-3000:]
        folder = re.search(r"run folder: (\S+) \(logs, summary.json\)", out)
        assert folder, out[-3000:]
        summary = json.loads((Path(folder.group(1)) / "summary.json").read_text())
        yield Run(code, out, summary)


@pytest.mark.parametrize("name", [s.name for s in SPECS])
def test_scenario_meets_its_expectation(run: Run, name: str) -> None:
    verdict = run.verdict(name)
    told = "\n".join(
        f"{'ok  ' if c['ok'] else 'FAIL'} {c['what']}: expected {c['expected']}, got {c['got']}"
        for c in verdict["checks"]
    )
    assert verdict["passed"], f"{verdict['file']}:\n{told}\nfigures: {verdict['figures']}"


def test_the_exit_status_says_whether_every_expectation_held(run: Run) -> None:
    verdicts = run.summary["scenarios"]
    assert len(verdicts) == len(SPECS)
    held = all(v["passed"] for v in verdicts)
    assert run.code == (0 if held else 1), run.out[-2000:]
    assert f"== scenarios: {sum(v['passed'] for v in verdicts)} of {len(SPECS)}" in run.out
