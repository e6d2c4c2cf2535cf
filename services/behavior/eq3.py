"""Eq. 3 of the paper: which gesture the robot answers a detected user action with.

    p(g|a) = max(r(g|a) - eta, 0)^m / sum_i max(r(i|a) - eta, 0)^m

r(g|a) is the mean rating (0 = hate ... 10 = love) of robot gesture g as a response to user
action a, eta the neutral rating, m how strongly better-rated gestures are favoured.

The two limits the paper names are defined as the limits of the formula, so that a gesture rated
at or below neutral is never performed whatever m is (the paper's promise for below-neutral
ratings):

- m = 0: uniform over the gestures rated above eta (x^m -> 1 for x > 0, and 0^m = 0 for m > 0);
- m = inf: always the best-rated gesture; a tie at the top is split evenly.

Everything here is pure except :func:`load_model`, which reads one file.
"""

from __future__ import annotations

import json
import math
import random
from collections.abc import Collection, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final, TypeGuard

# re-exported: the gestures are Eq. 3's vocabulary, defined once with the messages
from common.messages import GESTURES as GESTURES  # noqa: PLC0414
from common.messages import Gesture as Gesture  # noqa: PLC0414

HOLD: Final = "hold"
SQUEEZE: Final = "squeeze"
RATING_MIN: Final = 0.0
RATING_MAX: Final = 10.0
DEFAULT_RATINGS: Final = Path(__file__).with_name("ratings.json")
_FILE_KEYS: Final = frozenset({"source", "eta", "m", "ratings"})


def is_gesture(value: object) -> TypeGuard[Gesture]:
    return isinstance(value, str) and value in GESTURES


def probabilities(
    ratings: Mapping[Gesture, float],
    eta: float,
    m: float,
    exclude: Collection[str] = (),
) -> dict[Gesture, float]:
    """Eq. 3 over one row, with the gestures in ``exclude`` removed and the rest renormalised.

    Every gesture is a key of the result (excluded ones at 0.0). If no gesture is left with a
    rating above eta the result is all zeros: there is nothing the robot may do.
    """
    margin = {g: max(ratings[g] - eta, 0.0) for g in GESTURES if g not in exclude}
    best = max(margin.values(), default=0.0)
    weights = dict.fromkeys(GESTURES, 0.0)
    if best <= 0.0:
        return weights
    for g, x in margin.items():
        weights[g] = _weight(x / best, m)
    total = math.fsum(weights.values())
    return {g: w / total for g, w in weights.items()}


def _weight(x: float, m: float) -> float:
    """(x)^m for x = margin / best margin in [0, 1], with the m = 0 and m = inf limits."""
    if x <= 0.0:
        return 0.0
    if math.isinf(m):
        return 1.0 if x >= 1.0 else 0.0
    return math.pow(x, m)


@dataclass(frozen=True)
class ResponseModel:
    """The ratings matrix plus eta and m; rows are user actions, columns robot gestures."""

    ratings: tuple[tuple[float, ...], ...]
    eta: float = 5.0
    m: float = 3.0
    source: str = ""

    def __post_init__(self) -> None:
        _check_model(self)

    def rating(self, action: Gesture, gesture: Gesture) -> float:
        return self.ratings[GESTURES.index(action)][GESTURES.index(gesture)]

    def row(self, action: Gesture) -> dict[Gesture, float]:
        return dict(zip(GESTURES, self.ratings[GESTURES.index(action)], strict=True))

    def probabilities(self, action: Gesture, exclude: Collection[str] = ()) -> dict[Gesture, float]:
        return probabilities(self.row(action), self.eta, self.m, exclude)

    def table(self) -> dict[Gesture, dict[Gesture, float]]:
        return {a: self.probabilities(a) for a in GESTURES}

    @classmethod
    def from_mapping(cls, data: object) -> ResponseModel:
        """Build from the parsed JSON of a ratings file; raises ValueError naming the problem."""
        if not isinstance(data, Mapping):
            raise ValueError("ratings file: the top level must be a JSON object")
        unknown = sorted(set(data) - _FILE_KEYS)
        if unknown:
            raise ValueError(
                f"ratings file: unknown key(s) {unknown}; expected {sorted(_FILE_KEYS)}"
            )
        if "ratings" not in data:
            raise ValueError("ratings file: missing key 'ratings'")
        source = data.get("source", "")
        if not isinstance(source, str):
            raise ValueError("ratings file: 'source' must be a string")
        return cls(
            ratings=_parse_matrix(data["ratings"]),
            eta=_number(data.get("eta", 5.0), "'eta'"),
            m=_exponent(data.get("m", 3.0)),
            source=source,
        )


def _parse_matrix(raw: object) -> tuple[tuple[float, ...], ...]:
    if not isinstance(raw, Mapping):
        raise ValueError("ratings: must be an object of rows keyed by user action")
    _check_keys(raw, "ratings", "row for user action")
    return tuple(_parse_row(raw[a], a) for a in GESTURES)


def _parse_row(raw: object, action: str) -> tuple[float, ...]:
    where = f"ratings[{action!r}]"
    if not isinstance(raw, Mapping):
        raise ValueError(f"{where}: must be an object of ratings keyed by robot gesture")
    _check_keys(raw, where, "column for robot gesture")
    return tuple(_number(raw[g], f"{where}[{g!r}]") for g in GESTURES)


def _check_keys(raw: Mapping[Any, Any], where: str, what: str) -> None:
    for g in GESTURES:
        if g not in raw:
            raise ValueError(f"{where}: missing {what} {g!r}")
    extra = sorted(str(k) for k in raw if k not in GESTURES)
    if extra:
        raise ValueError(f"{where}: unknown {what} {extra}; expected {list(GESTURES)}")


def _number(value: object, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{where}: {value!r} is not a number")
    if not math.isfinite(value):
        raise ValueError(f"{where}: {value!r} is not a finite number")
    return float(value)


def _exponent(value: object) -> float:
    """m: a number >= 0, or "inf" / Infinity for pure exploitation."""
    if isinstance(value, str) and value.strip().lower() in {"inf", "infinity"}:
        return math.inf
    if isinstance(value, float) and value == math.inf:
        return value
    return _number(value, "'m'")


def _check_model(model: ResponseModel) -> None:
    if len(model.ratings) != len(GESTURES) or any(len(r) != len(GESTURES) for r in model.ratings):
        raise ValueError(f"ratings: need a {len(GESTURES)}x{len(GESTURES)} matrix {GESTURES}")
    if math.isnan(model.m) or model.m < 0:
        raise ValueError(f"'m': {model.m} is negative; m must be >= 0 (0 uniform, inf argmax)")
    if not RATING_MIN <= model.eta < RATING_MAX:
        raise ValueError(f"'eta': {model.eta} is outside [{RATING_MIN:g}, {RATING_MAX:g})")
    for action, row in zip(GESTURES, model.ratings, strict=True):
        for gesture, r in zip(GESTURES, row, strict=True):
            if not RATING_MIN <= r <= RATING_MAX:
                raise ValueError(
                    f"ratings[{action!r}][{gesture!r}]: {r} is outside "
                    f"[{RATING_MIN:g}, {RATING_MAX:g}]"
                )
        if max(row) <= model.eta:
            raise ValueError(
                f"ratings[{action!r}]: every rating is at or below eta={model.eta:g}, "
                "so no gesture could ever be chosen"
            )


def parse_model(text: str) -> ResponseModel:
    """Parse the JSON text of a ratings file."""
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValueError(f"ratings file: not valid JSON ({exc})") from exc
    return ResponseModel.from_mapping(data)


def load_model(path: str | Path = DEFAULT_RATINGS) -> ResponseModel:
    """Read a ratings file (the package's ratings.json by default)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ValueError(f"ratings file {path}: cannot be read ({exc})") from exc
    try:
        return parse_model(text)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from exc


@dataclass(frozen=True)
class Draw:
    """One decision: enough to log it and to replay it without the generator."""

    action: Gesture
    gesture: Gesture
    probabilities: Mapping[Gesture, float]
    u: float
    excluded: tuple[Gesture, ...]


def choose(probs: Mapping[Gesture, float], u: float) -> Gesture:
    """Stack the probabilities in GESTURES order and pick where ``u`` in [0, 1) falls.

    A zero-probability gesture is never returned; if nothing has mass the answer is hold (no
    motion).
    """
    allowed = [g for g in GESTURES if probs[g] > 0.0]
    if not allowed:
        return HOLD
    edge = 0.0
    for g in allowed:
        edge += probs[g]
        if u < edge:
            return g
    return allowed[-1]  # u at the top edge after rounding


def draw(
    model: ResponseModel,
    action: Gesture,
    rng: random.Random,
    exclude: Collection[str] = (),
) -> Draw:
    """Draw the robot's gesture for ``action``; always consumes exactly one ``rng.random()``."""
    probs = model.probabilities(action, exclude)
    u = rng.random()
    excluded = tuple(g for g in GESTURES if g in exclude)
    return Draw(action, choose(probs, u), probs, u, excluded)


def render_table(model: ResponseModel, decimals: int = 2) -> str:
    """The probability table as aligned text, rows = detected user action."""
    width = max(len(g) for g in GESTURES) + 2
    head = "user action \\ robot".ljust(20) + "".join(g.rjust(width) for g in GESTURES)
    lines = [f"p(robot gesture | detected user action), Eq. 3, eta={model.eta:g}, m={model.m:g}"]
    lines.append(head)
    for action, probs in model.table().items():
        cells = "".join(f"{probs[g]:.{decimals}f}".rjust(width) for g in GESTURES)
        lines.append(action.ljust(20) + cells)
    if model.source:
        lines.append(f"source: {model.source}")
    return "\n".join(lines)
