"""Every message type: round trip, and arbitrary bytes raise only DecodeError."""

from __future__ import annotations

import contextlib
import math
from typing import Any

import msgpack
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from common.codec import DecodeError, pack, unpack
from common.fields import Array, Bool, Check, Int, List, Mapping, Optional, Real, Text, Tuple
from common.messages import ChestSample, DepthFrame, Message, decode_any, message_types

pytestmark = pytest.mark.unit

TYPES = sorted(message_types().items())


def strategy(check: Check) -> st.SearchStrategy[Any]:
    if isinstance(check, Int):
        return st.integers(check.lo, min(check.hi, 2**63 - 1))
    if isinstance(check, Real):
        lo = check.lo if math.isfinite(check.lo) else -1e12
        hi = check.hi if math.isfinite(check.hi) else 1e12
        return st.floats(lo, hi, allow_nan=False, allow_infinity=False)
    if isinstance(check, Bool):
        return st.booleans()
    if isinstance(check, Text):
        if check.choices:
            return st.sampled_from(sorted(check.choices))
        return st.text(max_size=min(check.max_len, 40))
    if isinstance(check, Optional):
        return st.none() | strategy(check.inner)
    if isinstance(check, Tuple):
        return st.tuples(*[strategy(check.item)] * check.length)
    if isinstance(check, List):
        return st.lists(strategy(check.item), max_size=check.max_len).map(tuple)
    if isinstance(check, Mapping):
        scalars = st.none() | st.booleans() | st.integers(-1000, 1000) | st.text(max_size=10)
        return st.dictionaries(st.text(max_size=10), scalars, max_size=5)
    if isinstance(check, Array):
        shape = tuple(n if n is not None else 3 for n in check.shape)
        dtype = np.dtype(check.dtypes[0])
        elements = st.floats(-1e6, 1e6, width=dtype.itemsize * 8) if dtype.kind == "f" else None
        return hnp.arrays(dtype, shape, elements=elements)
    raise TypeError(check)


def message_strategy(cls: type[Message]) -> st.SearchStrategy[Message]:
    return st.builds(cls, **{name: strategy(check) for name, check in cls._checks})


def equal(a: Any, b: Any) -> bool:
    if isinstance(a, np.ndarray):
        return bool(np.array_equal(a, b))
    return bool(a == b)


@pytest.mark.parametrize(("kind", "cls"), TYPES)
@settings(max_examples=40, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_round_trip(kind: str, cls: type[Message], data: st.DataObject) -> None:
    msg = data.draw(message_strategy(cls))
    back = cls.decode(msg.encode())
    assert type(back) is cls
    for name in cls._names:
        assert equal(getattr(back, name), getattr(msg, name)), name


@pytest.mark.parametrize(("kind", "cls"), TYPES)
@settings(max_examples=150)
@given(payload=st.binary(max_size=300))
def test_arbitrary_bytes_raise_only_decode_error(
    kind: str, cls: type[Message], payload: bytes
) -> None:
    with contextlib.suppress(DecodeError):
        cls.decode(payload)


@pytest.mark.parametrize(("kind", "cls"), TYPES)
@settings(max_examples=60, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_corrupted_payloads_raise_only_decode_error(
    kind: str, cls: type[Message], data: st.DataObject
) -> None:
    """Valid messages with bytes flipped, cut or appended: decoded or refused, never a crash."""
    raw = bytearray(data.draw(message_strategy(cls)).encode())
    for _ in range(data.draw(st.integers(1, 4))):
        i = data.draw(st.integers(0, len(raw) - 1))
        raw[i] = data.draw(st.integers(0, 255))
    cut = data.draw(st.integers(0, len(raw)))
    for candidate in (bytes(raw), bytes(raw[:cut]), bytes(raw) + b"\x00"):
        with contextlib.suppress(DecodeError):
            decode_any(candidate)


@given(
    value=st.recursive(
        st.none()
        | st.booleans()
        | st.integers(-(2**63), 2**64 - 1)
        | st.floats()
        | st.text()
        | st.binary(),
        lambda inner: st.lists(inner, max_size=5) | st.dictionaries(st.text(), inner, max_size=5),
        max_leaves=20,
    )
)
def test_well_formed_msgpack_of_any_shape_raises_only_decode_error(value: Any) -> None:
    with contextlib.suppress(DecodeError):
        decode_any(msgpack.packb(value))


def test_wrong_fields_are_named() -> None:
    good = ChestSample(seq=1, t=1.0, pressure_pa=100_000.0, mic=5)
    wire = msgpack.unpackb(good.encode())
    wire[5] = 2000
    with pytest.raises(DecodeError, match="mic"):
        ChestSample.decode(msgpack.packb(wire))
    wire[5] = True
    with pytest.raises(DecodeError, match="integer"):
        ChestSample.decode(msgpack.packb(wire))


def test_unknown_version_and_kind_are_refused() -> None:
    wire = msgpack.unpackb(ChestSample(seq=1, t=1.0, pressure_pa=100_000.0, mic=5).encode())
    wire[1] = 2
    with pytest.raises(DecodeError, match="version"):
        ChestSample.decode(msgpack.packb(wire))
    wire[0] = "no_such_kind"
    with pytest.raises(DecodeError, match="unknown message kind"):
        ChestSample.decode(msgpack.packb(wire))


def test_a_message_of_another_kind_is_refused() -> None:
    from common.messages import Speech

    with pytest.raises(DecodeError, match="expected a chest_sample"):
        ChestSample.decode(Speech(seq=1, t=1.0, text="hi").encode())


def test_oversize_payloads_are_refused_before_decoding() -> None:
    with pytest.raises(DecodeError, match="exceeds"):
        ChestSample.decode(b"\x90" * 1000)
    with pytest.raises(DecodeError, match="exceeds"):
        unpack(pack([1] * 100), max_bytes=50)


def test_nan_is_not_a_value() -> None:
    with pytest.raises(DecodeError):
        ChestSample(seq=1, t=1.0, pressure_pa=float("nan"), mic=5)


def test_depth_frames_travel_as_compact_arrays() -> None:
    depth = np.random.default_rng(0).integers(0, 8000, (720, 1280), dtype=np.uint16)
    frame = DepthFrame(seq=1, t=1.0, depth_mm=depth, fx=651.55, fy=651.55, cx=640.0, cy=360.0)
    wire = frame.encode()
    assert len(wire) < depth.nbytes + 200
    back = DepthFrame.decode(wire)
    assert back.depth_mm.dtype == np.uint16
    assert np.array_equal(back.depth_mm, depth)


def test_array_shape_lies_are_refused() -> None:
    from common.codec import ARRAY_EXT

    lying = msgpack.ExtType(ARRAY_EXT, bytes([2, 2]) + (100).to_bytes(4, "little") * 2 + b"\0" * 8)
    with pytest.raises(DecodeError, match="does not match"):
        unpack(msgpack.packb(lying), 10_000)
