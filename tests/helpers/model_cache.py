"""The tests' gesture model, trained once per recipe and kept on disk.

Every pytest process (a plain run, each xdist worker, the fresh-machine test, a developer's
inner loop) needs the same small model; training it costs about half a minute. The model file
is kept under ``HUGGIEBOT_TEST_CACHE`` (default ``~/.cache/huggiebot/test-models``), named by
the SHA-256 of its recipe: the training arguments and the source of everything that makes the
model (the simulated touch, the perception pipeline, the trainer). Change any of them and the
next run trains a new one. A file lock makes concurrent processes train it once: the first one
trains while the others wait, then they all read the same file. A model that does not load (a
run killed mid-write, a disk error) is trained again, never used.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import IO

REPO = Path(__file__).resolve().parents[2]
RECIPE_SOURCES = ("sim/touch", "sim/default_model.py", "services/perception")
LOCK_WAIT_S = 600.0
LOCK_WAIT_NOTE = "waiting for another test process to finish training the model"


def cache_folder() -> Path:
    default = Path.home() / ".cache" / "huggiebot" / "test-models"
    return Path(os.environ.get("HUGGIEBOT_TEST_CACHE", default))


def recipe_key(recipe: dict[str, object]) -> str:
    """The SHA-256 of the arguments and of every source file that shapes the model."""
    digest = hashlib.sha256(json.dumps(recipe, sort_keys=True).encode())
    for root in RECIPE_SOURCES:
        base = REPO / root
        files = sorted(base.rglob("*.py")) if base.is_dir() else [base]
        for path in files:
            digest.update(str(path.relative_to(REPO)).encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()[:24]


def cached_model(
    recipe: dict[str, object],
    train: Callable[[Path], object],
    usable: Callable[[Path], bool],
    folder: Path | None = None,
) -> Path:
    """The model of ``recipe``: from the cache if a usable one is there, else trained by
    ``train(path)`` (which must write ``path``) under the lock, then renamed into place."""
    where = folder or cache_folder()
    where.mkdir(parents=True, exist_ok=True)
    key = recipe_key(recipe)
    path = where / f"gesture-{key}.onnx"
    with open(where / f"gesture-{key}.lock", "w") as lock:
        _take(lock)
        if path.exists() and usable(path):
            return path
        partial = where / f"gesture-{key}.{os.getpid()}.partial.onnx"
        try:
            train(partial)
            if not usable(partial):
                raise RuntimeError(f"the freshly trained model {partial} does not load")
            partial.replace(path)
        finally:
            partial.unlink(missing_ok=True)
    return path


def _take(lock: IO[str]) -> None:
    """The lock, waiting at most LOCK_WAIT_S for another process's training."""
    deadline = time.monotonic() + LOCK_WAIT_S
    told = False
    while True:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return
        except BlockingIOError:
            if time.monotonic() > deadline:
                raise TimeoutError(f"{lock.name} was held for {LOCK_WAIT_S:.0f} s") from None
            if not told:
                print(LOCK_WAIT_NOTE, flush=True)
                told = True
            time.sleep(0.2)
