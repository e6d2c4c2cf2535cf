"""The default gesture model: the paper's pipeline trained on a simulated corpus.

``huggiebot sim`` makes it on first use, and ``huggiebot synth model`` on request (a container
fills its model volume with it). It is a stand-in trained on simulated people: a robot with a
real torso should use a model trained on its own recordings (``huggiebot train``).
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

DEFAULT_MODEL = Path("models/gesture.onnx")


def ensure_model(path: Path, *, force: bool = False) -> bool:
    """Train the default model at ``path`` when there is none (about a minute); True if made."""
    if path.exists() and not force:
        return False
    print(
        f"no gesture model at {path}: training one on a simulated corpus (16 users x 16 "
        "hugs, the paper's W=50 O=37 T=0.75); this happens once",
        flush=True,
    )
    started = time.monotonic()
    train_on_simulated_corpus(
        path,
        users=16,
        seed=0,
        trees=60,
        data_sha="simulated corpus, seed 0",
        protocol="all segments",
        notes="trained by huggiebot sim",
    )
    print(f"model ready in {time.monotonic() - started:.0f} s → {path}", flush=True)
    return True


def train_on_simulated_corpus(
    path: Path, *, users: int, seed: int, trees: int, data_sha: str, protocol: str, notes: str
) -> Path:
    """The paper's pipeline (W=50 O=37 T=0.75) on a simulated corpus of ``users`` x 16 hugs,
    every segment, saved at ``path`` (the tests train their small model the same way)."""
    from services.perception.dataset import find_hug
    from services.perception.recordings import read_recordings
    from services.perception.train_cli import fit_and_save
    from services.perception.training import PAPER_CHOICE, Config, FeatureCache
    from sim.touch.corpus import write_corpus

    path.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        corpus = write_corpus(Path(tmp) / "corpus", users=users, hugs=16, seed=seed)
        recs = list(read_recordings(corpus).recordings)
        fit_and_save(
            FeatureCache(recs, [find_hug(r) for r in recs]),
            Config(*PAPER_CHOICE),
            trees=trees,
            seed=0,
            path=path,
            data_sha=data_sha,
            protocol=protocol,
            notes=notes,
        )
    return path
