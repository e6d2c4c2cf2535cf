"""Field checks for message validation.

Each check takes an untrusted value and returns it (converted where the wire form differs, e.g.
an int where a float is expected) or raises DecodeError naming what is wrong; no other
exception ever leaves a check (``check_all`` turns any that would into a DecodeError too).
Message classes declare one check per field with ``typing.Annotated``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Final

import numpy as np

from common.codec import DecodeError

Scalar = float | int | str | bool | None

# A plain list is accepted for an array field only up to this many elements (a joint vector
# typed into ``huggiebot bus pub``); larger arrays travel as the codec's array extension.
MAX_LIST_ELEMENTS: Final = 64


class Check:
    def __call__(self, value: Any) -> Any:
        raise NotImplementedError


@dataclass(frozen=True, slots=True)
class Int(Check):
    lo: int = 0
    hi: int = 2**63 - 1

    def __call__(self, value: Any) -> int:
        if type(value) is not int:
            if isinstance(value, bool) or not isinstance(value, int | np.integer):
                raise DecodeError(f"expected an integer, got {type(value).__name__}")
            value = int(value)
        number: int = value
        if not self.lo <= number <= self.hi:
            raise DecodeError(f"{number} is outside [{self.lo}, {self.hi}]")
        return number


@dataclass(frozen=True, slots=True)
class Real(Check):
    lo: float = -math.inf
    hi: float = math.inf

    def __call__(self, value: Any) -> float:
        kind = type(value)
        if kind is not float:
            if kind is bool or not isinstance(value, float | int | np.floating | np.integer):
                raise DecodeError(f"expected a number, got {kind.__name__}")
            try:
                value = float(value)
            except OverflowError:
                raise DecodeError("integer too large for a number") from None
        if not self.lo <= value <= self.hi:  # also rejects NaN
            raise DecodeError(f"{value} is outside [{self.lo}, {self.hi}]")
        return float(value)


@dataclass(frozen=True, slots=True)
class Bool(Check):
    def __call__(self, value: Any) -> bool:
        if type(value) is not bool:
            raise DecodeError(f"expected true/false, got {type(value).__name__}")
        return value


@dataclass(frozen=True, slots=True)
class Text(Check):
    max_len: int = 256
    choices: frozenset[str] | None = None

    def __call__(self, value: Any) -> str:
        if type(value) is not str:
            raise DecodeError(f"expected text, got {type(value).__name__}")
        if len(value) > self.max_len:
            raise DecodeError(f"text of {len(value)} characters exceeds {self.max_len}")
        if self.choices is not None and value not in self.choices:
            raise DecodeError(f"{value!r} is not one of {sorted(self.choices)}")
        return value


def one_of(*choices: str) -> Text:
    return Text(max_len=max(len(c) for c in choices), choices=frozenset(choices))


@dataclass(frozen=True, slots=True)
class Optional(Check):
    inner: Check

    def __call__(self, value: Any) -> Any:
        return None if value is None else self.inner(value)


@dataclass(frozen=True, slots=True)
class Tuple(Check):
    """A fixed-length sequence of one element type (a bounding box, class probabilities)."""

    item: Check
    length: int

    def __call__(self, value: Any) -> tuple[Any, ...]:
        if not isinstance(value, list | tuple):
            raise DecodeError(f"expected a list, got {type(value).__name__}")
        if len(value) != self.length:
            raise DecodeError(f"expected {self.length} items, got {len(value)}")
        return tuple(self.item(v) for v in value)


@dataclass(frozen=True, slots=True)
class List(Check):
    """A variable-length sequence of one element type, up to ``max_len`` items."""

    item: Check
    max_len: int

    def __call__(self, value: Any) -> tuple[Any, ...]:
        if not isinstance(value, list | tuple):
            raise DecodeError(f"expected a list, got {type(value).__name__}")
        if len(value) > self.max_len:
            raise DecodeError(f"list of {len(value)} items exceeds {self.max_len}")
        return tuple(self.item(v) for v in value)


@dataclass(frozen=True, slots=True)
class Mapping(Check):
    """A small str → scalar map (command parameters, fault counts, event details)."""

    max_items: int = 32
    key_len: int = 48
    value_len: int = 256

    def __call__(self, value: Any) -> dict[str, Scalar]:
        if not isinstance(value, dict):
            raise DecodeError(f"expected a map, got {type(value).__name__}")
        if len(value) > self.max_items:
            raise DecodeError(f"map of {len(value)} items exceeds {self.max_items}")
        out: dict[str, Scalar] = {}
        for k, v in value.items():
            if type(k) is not str or len(k) > self.key_len:
                raise DecodeError(f"map key {k!r} is not a short text")
            if isinstance(v, float) and not math.isfinite(v):
                raise DecodeError(f"map value for {k!r} is not finite")
            if isinstance(v, str) and len(v) > self.value_len:
                raise DecodeError(f"map value for {k!r} is too long")
            if v is not None and type(v) not in (int, float, str, bool):
                raise DecodeError(f"map value for {k!r} is a {type(v).__name__}")
            out[k] = v
        return out


@dataclass(frozen=True, slots=True)
class Array(Check):
    """A numpy array with one of the allowed dtypes and a shape; ``None`` dims are free.

    On the wire an array is the codec's array extension. A plain list (nested for rank > 1)
    is taken only for a fully fixed shape of at most MAX_LIST_ELEMENTS, with every element a
    number (never a bool or a string) that fits the first allowed dtype.
    """

    dtypes: tuple[str, ...]
    shape: tuple[int | None, ...]
    max_elements: int = 1 << 22
    finite: bool = True

    def __call__(self, value: Any) -> np.ndarray[Any, Any]:
        if isinstance(value, list | tuple):
            value = self._from_list(value)
        if not isinstance(value, np.ndarray):
            raise DecodeError(f"expected an array, got {type(value).__name__}")
        if value.dtype.str not in self.dtypes and value.dtype.name not in self.dtypes:
            raise DecodeError(f"array dtype {value.dtype} is not one of {self.dtypes}")
        if value.ndim != len(self.shape) or any(
            want is not None and got != want
            for got, want in zip(value.shape, self.shape, strict=True)
        ):
            raise DecodeError(f"array shape {value.shape} does not match {self.shape}")
        if value.size > self.max_elements:
            raise DecodeError(f"array of {value.size} elements exceeds {self.max_elements}")
        if self.finite and value.dtype.kind == "f" and not np.isfinite(value).all():
            raise DecodeError("array holds NaN or infinity")
        return value

    def _from_list(self, value: list[Any] | tuple[Any, ...]) -> np.ndarray[Any, Any]:
        fixed = [n for n in self.shape if n is not None]
        if len(fixed) != len(self.shape) or math.prod(fixed) > MAX_LIST_ELEMENTS:
            raise DecodeError(
                f"an array of shape {self.shape} must travel as an array, not as a list"
            )
        dtype = np.dtype(self.dtypes[0])
        flat: list[float | int] = []
        _flatten(value, tuple(fixed), flat)
        if dtype.kind == "f":
            if not all(_is_number(v) for v in flat):
                raise DecodeError("array list holds a non-number")
        elif dtype.kind in "iu":
            info = np.iinfo(dtype)
            if not all(_is_integer(v) and info.min <= v <= info.max for v in flat):
                raise DecodeError(f"array list holds a value that is not a {dtype.name}")
        else:
            raise DecodeError(f"arrays of {dtype} cannot be given as a list")
        try:
            return np.array(flat, dtype=dtype).reshape(fixed)
        except (ValueError, TypeError, OverflowError) as exc:
            raise DecodeError(f"array list cannot be converted: {exc}") from None


def _is_number(v: Any) -> bool:
    return type(v) is not bool and isinstance(v, int | float | np.integer | np.floating)


def _is_integer(v: Any) -> bool:
    return type(v) is not bool and isinstance(v, int | np.integer)


def _flatten(value: Any, shape: tuple[int, ...], out: list[Any]) -> None:
    """Append the leaves of a nested list of exactly ``shape`` to ``out``, or raise."""
    if not isinstance(value, list | tuple):
        raise DecodeError(f"expected a list of {shape[0]} items, got {type(value).__name__}")
    if len(value) != shape[0]:
        raise DecodeError(f"expected a list of {shape[0]} items, got {len(value)}")
    if len(shape) == 1:
        out.extend(value)
        return
    for item in value:
        _flatten(item, shape[1:], out)


def check_all(checks: Sequence[tuple[str, Check]], values: Sequence[Any]) -> list[Any]:
    """Run each field's check, naming the field in any error; raises only DecodeError."""
    out = []
    for (name, check), value in zip(checks, values, strict=True):
        try:
            out.append(check(value))
        except DecodeError as exc:
            raise DecodeError(f"field {name!r}: {exc}") from None
        except Exception as exc:  # a check with a bug must not let garbage crash a service
            raise DecodeError(f"field {name!r}: {type(exc).__name__}: {exc}") from None
    return out
