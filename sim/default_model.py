"""The default gesture model: our pipeline trained on a simulated lab's corpus.

Our pipeline (services/perception/pipeline.py, "robust") on 16 simulated people of the "lab"
population (sim/touch/populations.py: some sessions with construction noise, some light
pressers), as a lab's elicitation study would record them; the tests' small model is the
paper's pipeline on the default population.

``huggiebot sim`` makes it on first use, and ``huggiebot synth model`` on request (a container
fills its model volume with it). It is a stand-in trained on simulated people: a robot with a
real torso should use a model trained on its own recordings (``huggiebot train``).
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

DEFAULT_MODEL = Path("models/gesture.onnx")


def model_problem(path: Path) -> str | None:
    """Why the model file at ``path`` cannot run (older format, tampered, …), or None."""
    from services.perception.classify import load_classifier
    from services.perception.model_file import ModelFileError
    from services.perception.pipeline import PipelineError

    try:
        load_classifier(str(path))
    except (ModelFileError, PipelineError) as exc:
        return (
            f"{exc}. 'huggiebot synth model {path} --force' trains the default model again "
            "over it; a model of your own: train it again with 'huggiebot train'"
        )
    return None


def ensure_model(path: Path, *, force: bool = False) -> bool:
    """Train the default model at ``path`` when there is none (about a minute); True if made."""
    if path.exists() and not force:
        return False
    print(
        f"no gesture model at {path}: training one on a simulated corpus (16 users x 16 "
        "hugs of the 'lab' population, our pipeline); this happens once",
        flush=True,
    )
    started = time.monotonic()
    train_on_simulated_corpus(
        path,
        users=16,
        seed=0,
        trees=60,
        data_sha="simulated corpus, seed 0, population lab",
        protocol="all segments",
        notes="trained by huggiebot sim",
        pipeline="robust",
        population="lab",
    )
    print(f"model ready in {time.monotonic() - started:.0f} s → {path}", flush=True)
    return True


def train_on_simulated_corpus(
    path: Path,
    *,
    users: int,
    seed: int,
    trees: int,
    data_sha: str,
    protocol: str,
    notes: str,
    pipeline: str = "paper",
    population: str = "default",
) -> Path:
    """A pipeline (the paper's W=50 O=37 T=0.75 by default) on a simulated corpus of
    ``users`` x 16 hugs, every segment, saved at ``path`` (the tests train their small model
    the same way)."""
    from services.perception.dataset import find_hug, fitted
    from services.perception.model_build import fit_and_save
    from services.perception.pipeline import pipeline_named
    from services.perception.recordings import read_recordings
    from services.perception.training import Config, FeatureCache
    from sim.touch.corpus import write_corpus

    path.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        corpus = write_corpus(
            Path(tmp) / "corpus", users=users, hugs=16, seed=seed, population=population
        )
        found = read_recordings(corpus)
        recs = list(found.recordings)
        pipe = fitted(pipeline_named(pipeline), recs)
        fit_and_save(
            FeatureCache(recs, [find_hug(r) for r in recs], base=pipe),
            Config(pipe.window, pipe.overlap, pipe.threshold),
            trees=trees,
            seed=0,
            path=path,
            data_sha=data_sha,
            protocol=protocol,
            notes=notes,
            training_users=tuple(found.people),
            pipeline=pipe.to_dict(),
            context=pipe.context,
        )
    return path
