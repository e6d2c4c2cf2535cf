from __future__ import annotations

import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

from tests.helpers.model_cache import cached_model
from tests.helpers.procs import Procs, free_port, loopback_env, processes

# The Docker stage (tests/docker) needs root and an engine of its own: scripts/docker-test
# runs it; the plain test command leaves it out.
collect_ignore = [] if os.environ.get("HUGGIEBOT_DOCKER_TEST") == "1" else ["docker"]

TIERS = ("unit", "service", "robot", "docker")
"""Every test declares its cost with exactly one of these markers (pyproject.toml says what
each means); ``scripts/check --fast`` runs the first two."""


def untiered(items: list[pytest.Item]) -> list[str]:
    """One line for each test without exactly one tier marker: its id and what it has."""
    wrong = []
    for item in items:
        tiers = sorted({m.name for m in item.iter_markers() if m.name in TIERS})
        if len(tiers) != 1:
            wrong.append(f"  {item.nodeid}: {', '.join(tiers) or 'no tier'}")
    return wrong


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """A test without a tier, or with two, stops the run before anything starts. The rest run
    costliest tier first (robot, service, unit; each in its own order), so that with several
    workers (scripts/check) the long real-time modules start at once and the short tests fill
    in around them, instead of one long module starting last."""
    wrong = untiered(items)
    if wrong:
        more = f"\n  ... and {len(wrong) - 20} more" if len(wrong) > 20 else ""
        shown = "\n".join(wrong[:20]) + more
        raise pytest.UsageError(
            f"{len(wrong)} tests need exactly one tier marker ({', '.join(TIERS)}; "
            f"pyproject.toml's [tool.pytest.ini_options] markers say which):\n{shown}"
        )
    for item in items:
        if item.get_closest_marker("robot") and "integration" in item.path.parts:
            item.add_marker(pytest.mark.realtime)
    first = {"robot": 0, "docker": 0, "service": 1, "unit": 2}
    items.sort(key=lambda item: min(first[m.name] for m in item.iter_markers() if m.name in first))


@pytest.fixture
def bus_port() -> int:
    return free_port()


@pytest.fixture
def bus_env(bus_port: int) -> dict[str, str]:
    """An environment whose services meet on their own loopback port, and nowhere else."""
    return loopback_env(bus_port)


@pytest.fixture(scope="session")
def gesture_model() -> Path:
    """A small gesture model trained on a simulated corpus, for the perception tests: once per
    recipe on this machine, then read from the cache (tests/helpers/model_cache.py)."""
    from sim.default_model import model_problem, train_on_simulated_corpus

    recipe: dict[str, object] = dict(
        users=8, seed=11, trees=40, data_sha="test", protocol="test", notes=""
    )
    return cached_model(
        recipe,
        lambda path: train_on_simulated_corpus(path, **recipe),  # type: ignore[arg-type]
        lambda path: model_problem(path) is None,
    )


@pytest.fixture
def procs(tmp_path: Path, bus_env: dict[str, str]) -> Iterator[Procs]:
    with processes(tmp_path, bus_env) as p:
        yield p


@dataclass(frozen=True)
class SimulatedHug:
    """One ``huggiebot sim --secure --record`` run, shared by the tests that need a real hug:
    its exit code, output, the model it ran, and its recording of the whole bus."""

    code: int
    stdout: str
    stderr: str
    model: Path
    recording: Path
    seed: int


@pytest.fixture(scope="session")
def simulated_hug(tmp_path_factory: pytest.TempPathFactory, gesture_model: Path) -> SimulatedHug:
    """Behavior draws with a known seed, so a replay of the recording can be held to the
    recorded decisions. The ordinary world: the visitor's own rubs, pats and squeezes, and the
    robot's answers to them. 65 s: the first visitor walks in once the behavior is ready (on the
    secure bus 10-20 s after the start), and the recording needs a few of the hug's decisions.

    The suite's one whole-robot run with the real depth camera and vision (the others run
    ``--no-camera``, vision's stand-in): the hug is seen through Eq. 1 and segmentation, and
    the recording and replay tests check the depth frames it holds."""
    workdir = tmp_path_factory.mktemp("simulated-hug")
    model = gesture_model  # the sim's own training when it has none: the fresh-machine test
    recording = workdir / "hug.mcap"
    seed = 7
    env = {**loopback_env(free_port()), "HUGGIEBOT_BEHAVIOR_SEED": str(seed)}
    with processes(workdir, env) as procs:
        sim = procs.huggiebot(
            "sim",
            "--secure",
            "--duration",
            "65",
            "--summary-every",
            "1",
            "--model",
            str(model),
            "--record",
            str(recording),
            "--console",
            name="sim",
        )
        code = sim.wait(timeout=180)
        return SimulatedHug(code, sim.stdout(), sim.stderr(), model, recording, seed)
