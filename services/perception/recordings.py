"""Reading labelled chest recordings: the corpus format of docs/corpus-format.md.

A directory with ``manifest.json`` and, per hug, ``<user>/Hnn.samples.csv``
(``t_s,pressure_pa,mic,...``) and ``<user>/Hnn.annotations.csv`` (``start_s,end_s,label``,
the hug itself marked ``hug``). Recorded hugs from the robot use the same layout. The columns
the classifier needs are read, and a fourth column named ``truth`` (a simulator's per-sample
ground truth) when there is one: evaluation scores against it, training never sees it.
"""

from __future__ import annotations

import hashlib
import json
import sys
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

FORMAT = "huggiebot-touch-corpus"


class RecordingError(ValueError):
    """A corpus or recording that cannot be read; the message names the file."""


@dataclass(frozen=True)
class Interval:
    start_s: float
    end_s: float
    label: str


@dataclass(frozen=True, eq=False)
class Recording:
    hug_id: str
    user_id: str
    instructed: str
    t: NDArray[np.float64]
    pressure_pa: NDArray[np.float64]
    mic: NDArray[np.float64]
    intervals: tuple[Interval, ...]  # gesture intervals (not the 'hug' mark)
    truth: tuple[Interval, ...]  # what the person really did, when the corpus knows
    sample_truth: tuple[str, ...] | None = None  # per-sample truth label, when the corpus has it
    person: str = ""  # who the user is across corpora (RecordingSet.person); "" = user_id


@dataclass(frozen=True)
class RecordingSet:
    root: Path
    recordings: tuple[Recording, ...]
    sha256: str  # of every file read: what a model trained on it names
    seed: int | None = None  # the simulator's seed, when a simulator wrote the corpus

    @property
    def users(self) -> list[str]:
        return sorted({r.user_id for r in self.recordings})

    @property
    def people(self) -> list[str]:
        """Who the users are: a simulated corpus's ids name its seed too (every simulated
        corpus calls its people P01, P02, …; the same seed makes the same people)."""
        return [self.person(u) for u in self.users]

    def person(self, user_id: str) -> str:
        return user_id if self.seed is None else f"{user_id}@sim-seed-{self.seed}"


def _intervals(path: Path) -> tuple[Interval, ...]:
    if not path.exists():
        return ()
    lines = path.read_text().splitlines()
    out = []
    for n, line in enumerate(lines[1:], start=2):
        parts = line.split(",")
        if len(parts) != 3:
            raise RecordingError(f"{path}:{n}: expected start_s,end_s,label")
        try:
            out.append(Interval(float(parts[0]), float(parts[1]), parts[2].strip()))
        except ValueError:
            raise RecordingError(f"{path}:{n}: {line!r} is not start_s,end_s,label") from None
    return tuple(out)


def _samples(path: Path, raw: bytes) -> tuple[NDArray[np.float64], tuple[str, ...] | None]:
    """The numeric columns, and the per-sample truth when the 4th column is ``truth``."""
    lines = raw.decode("utf-8", errors="replace").splitlines()
    try:
        data = np.loadtxt(lines, delimiter=",", skiprows=1, usecols=(0, 1, 2), ndmin=2)
    except ValueError as exc:
        raise RecordingError(f"{path}: {exc}") from None
    if len(data) < 2 or not np.isfinite(data).all():
        raise RecordingError(f"{path}: fewer than 2 samples or non-finite values")
    header = lines[0].split(",") if lines else []
    if len(header) < 4 or header[3].strip() != "truth":
        return data, None
    rows = [line for line in lines[1:] if line.strip()]
    try:
        truth = tuple(sys.intern(line.split(",")[3].strip()) for line in rows)
    except IndexError:
        raise RecordingError(f"{path}: a row has no truth column") from None
    if len(truth) != len(data):
        raise RecordingError(f"{path}: {len(truth)} truth labels for {len(data)} samples")
    if not any(truth):
        return data, None  # the column is there and empty: a recording from the robot
    return data, truth


def read_recordings(
    path: Path | str, progress: Callable[[int, int], None] | None = None
) -> RecordingSet:
    root = Path(path)
    if root.is_file():
        root = root.parent
    manifest_path = root / "manifest.json"
    try:
        manifest = json.loads(manifest_path.read_text())
    except FileNotFoundError:
        raise RecordingError(f"{root} has no manifest.json: not a corpus directory") from None
    except json.JSONDecodeError as exc:
        raise RecordingError(f"{manifest_path} is not valid JSON: {exc}") from None
    if manifest.get("format") != FORMAT:
        raise RecordingError(f"{manifest_path}: format is {manifest.get('format')!r}, not {FORMAT}")
    digest = hashlib.sha256(manifest_path.read_bytes())
    recordings = []
    entries = manifest.get("hugs", [])
    for i, entry in enumerate(entries):
        samples_path = root / entry["samples"]
        try:
            raw = samples_path.read_bytes()
        except OSError as exc:
            raise RecordingError(f"{samples_path}: {exc}") from None
        digest.update(raw)
        data, sample_truth = _samples(samples_path, raw)
        _check_truth(samples_path, sample_truth, manifest.get("labels"))
        marks_path = root / entry["annotations"]
        if marks_path.exists():
            digest.update(marks_path.read_bytes())
        marks = _intervals(marks_path)
        truth = _intervals(root / entry["truth"]) if "truth" in entry else ()
        recordings.append(
            Recording(
                hug_id=entry["hug_id"],
                user_id=entry["user_id"],
                instructed=entry.get("instructed_action", ""),
                t=data[:, 0],
                pressure_pa=data[:, 1],
                mic=data[:, 2],
                intervals=tuple(m for m in marks if m.label != "hug"),
                truth=truth,
                sample_truth=sample_truth,
            )
        )
        if progress is not None:
            progress(i + 1, len(entries))
    if not recordings:
        raise RecordingError(f"{manifest_path} lists no hugs")
    seed = manifest.get("seed") if "generator" in manifest else None
    out = RecordingSet(
        root, tuple(recordings), digest.hexdigest(), seed if isinstance(seed, int) else None
    )
    people = tuple(replace(r, person=out.person(r.user_id)) for r in out.recordings)
    return replace(out, recordings=people)


def _check_truth(path: Path, truth: tuple[str, ...] | None, labels: object) -> None:
    """Every truth label must be one the manifest declares (when it declares them)."""
    if truth is None or not isinstance(labels, list):
        return
    unknown = set(truth) - {str(x) for x in labels}
    if unknown:
        raise RecordingError(f"{path}: truth labels {sorted(unknown)} are not among {labels}")
