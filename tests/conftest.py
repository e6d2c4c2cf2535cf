from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.helpers.procs import Procs, free_port, loopback_env, processes


@pytest.fixture
def bus_port() -> int:
    return free_port()


@pytest.fixture
def bus_env(bus_port: int) -> dict[str, str]:
    """An environment whose services meet on their own loopback port, and nowhere else."""
    return loopback_env(bus_port)


@pytest.fixture(scope="session")
def gesture_model(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A small gesture model trained once on a simulated corpus, for the perception tests."""
    from services.perception.dataset import find_hug
    from services.perception.recordings import read_recordings
    from services.perception.train_cli import fit_and_save
    from services.perception.training import Config, FeatureCache
    from sim.touch.corpus import write_corpus

    root = tmp_path_factory.mktemp("model")
    recs = list(read_recordings(write_corpus(root / "corpus", users=8, seed=11)).recordings)
    path = root / "gesture.onnx"
    fit_and_save(
        FeatureCache(recs, [find_hug(r) for r in recs]),
        Config(50, 37, 0.75),
        trees=40,
        seed=0,
        path=path,
        data_sha="test",
        protocol="test",
        notes="",
    )
    return path


@pytest.fixture
def procs(tmp_path: Path, bus_env: dict[str, str]) -> Iterator[Procs]:
    with processes(tmp_path, bus_env) as p:
        yield p
