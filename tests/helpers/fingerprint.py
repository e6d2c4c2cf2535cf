"""A fingerprint of generated data that a code change moves but a CPU does not.

A SHA-256 of raw float bytes differs between machines: numpy picks its SIMD kernels by CPU
(AVX-512 on one, AVX2 on another), and their last bits differ. So the fingerprint has two
parts: everything discrete (labels, flags, names, shapes) hashed exactly, and the numbers
folded into one weighted sum per field, each value weighted by its place so that a reordering
shows. Two runs of the same code agree on the discrete part and on the sums to about 1e-12;
any change to what is generated moves the sums far beyond ``RTOL``.
"""

from __future__ import annotations

import enum
import hashlib
import json
from collections import defaultdict
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, fields, is_dataclass
from pathlib import Path
from typing import Any

import numpy as np

RTOL = 1e-7


@dataclass(frozen=True)
class Fingerprint:
    exact: str
    sums: dict[str, float]

    def matches(self, exact: str, sums: Mapping[str, float]) -> bool:
        return (
            self.exact == exact
            and set(self.sums) == set(sums)
            and all(np.isclose(self.sums[k], sums[k], rtol=RTOL, atol=1e-9) for k in sums)
        )


def fingerprint(items: Iterable[tuple[str, object]]) -> Fingerprint:
    """Each item is (field name, value): nested dicts, dataclasses, named tuples, sequences
    and arrays are walked; numbers go to the field's sum, everything else to the hash."""
    h = hashlib.sha256()
    sums: defaultdict[str, float] = defaultdict(float)
    place = [0]

    def walk(name: str, value: object) -> None:
        if isinstance(value, np.ndarray) and value.dtype.kind in "fiu":
            weights = 1.0 + np.arange(place[0], place[0] + value.size) % 97
            sums[name] += float(np.dot(value.ravel().astype(np.float64), weights))
            place[0] += value.size
            h.update(f"{name}:{value.shape}".encode())
        elif isinstance(value, np.ndarray):
            h.update(np.ascontiguousarray(value).tobytes())
        elif isinstance(value, bool | enum.Enum | str) or value is None:
            h.update(f"{name}={value!r};".encode())
        elif isinstance(value, int | float | np.integer | np.floating):
            place[0] += 1
            sums[name] += float(value) * (1.0 + place[0] % 97)
        elif isinstance(value, Mapping):
            for key in sorted(value):
                walk(f"{name}.{key}", value[key])
        elif is_dataclass(value) and not isinstance(value, type):
            for f in fields(value):
                walk(f"{name}.{f.name}", getattr(value, f.name))
        elif isinstance(value, tuple) and hasattr(value, "_fields"):
            for key in value._fields:
                walk(f"{name}.{key}", getattr(value, key))
        elif isinstance(value, list | tuple):
            for item in value:
                walk(name, item)
        else:
            raise TypeError(f"{name}: cannot fingerprint a {type(value).__name__}")

    for name, value in items:
        walk(name, value)
    return Fingerprint(h.hexdigest(), {k: round(v, 6) for k, v in sorted(sums.items())})


def golden(name: str) -> dict[str, Any]:
    """A file of tests/golden/: figures taken once, to hold later code to."""
    return json.loads((Path(__file__).parents[1] / "golden" / name).read_text())  # type: ignore[no-any-return]
