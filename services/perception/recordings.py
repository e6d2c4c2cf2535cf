"""Reading labelled chest recordings: the corpus format of docs/corpus-format.md.

A directory with ``manifest.json`` and, per hug, ``<user>/Hnn.samples.csv``
(``t_s,pressure_pa,mic,...``) and ``<user>/Hnn.annotations.csv`` (``start_s,end_s,label``,
the hug itself marked ``hug``). Recorded hugs from the robot use the same layout. Only the
columns the classifier needs are read; the rest (a simulator's ground truth) is ignored here.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable
from dataclasses import dataclass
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


@dataclass(frozen=True)
class RecordingSet:
    root: Path
    recordings: tuple[Recording, ...]
    sha256: str  # of every file read: what a model trained on it names

    @property
    def users(self) -> list[str]:
        return sorted({r.user_id for r in self.recordings})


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


def _samples(path: Path) -> NDArray[np.float64]:
    try:
        data = np.loadtxt(path, delimiter=",", skiprows=1, usecols=(0, 1, 2), ndmin=2)
    except (OSError, ValueError) as exc:
        raise RecordingError(f"{path}: {exc}") from None
    if len(data) < 2 or not np.isfinite(data).all():
        raise RecordingError(f"{path}: fewer than 2 samples or non-finite values")
    return data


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
        digest.update(samples_path.read_bytes())
        data = _samples(samples_path)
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
            )
        )
        if progress is not None:
            progress(i + 1, len(entries))
    if not recordings:
        raise RecordingError(f"{manifest_path} lists no hugs")
    return RecordingSet(root, tuple(recordings), digest.hexdigest())
