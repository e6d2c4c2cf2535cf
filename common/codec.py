"""msgpack wire codec with compact numpy arrays.

Arrays travel as a msgpack extension (type 1): a one-byte dtype code, a one-byte rank, the
shape as little-endian uint32s, then the raw little-endian bytes. Decoding never trusts the
payload: every limit is checked before memory is touched, and any failure raises DecodeError.
Encoding is thread-safe: each thread packs with its own ``msgpack.Packer`` (a Packer keeps
its buffer between calls, so one shared by several threads interleaves their messages).
"""

from __future__ import annotations

import struct
import threading
from typing import Any

import msgpack
import numpy as np

ARRAY_EXT = 1

_DTYPE_CODES: dict[int, np.dtype[Any]] = {
    1: np.dtype("<u1"),
    2: np.dtype("<u2"),
    3: np.dtype("<i2"),
    4: np.dtype("<i4"),
    5: np.dtype("<f4"),
    6: np.dtype("<f8"),
}
_CODE_OF = {dt: code for code, dt in _DTYPE_CODES.items()}
_MAX_RANK = 4


class DecodeError(ValueError):
    """A payload that is not a valid message; the only error decoding ever raises."""


def _pack_array(arr: np.ndarray[Any, Any]) -> msgpack.ExtType:
    code = _CODE_OF.get(arr.dtype.newbyteorder("<"))
    if code is None:
        raise TypeError(f"dtype {arr.dtype} cannot go on the wire")
    if arr.ndim > _MAX_RANK:
        raise TypeError(f"arrays of rank {arr.ndim} cannot go on the wire (max {_MAX_RANK})")
    data = np.ascontiguousarray(arr, dtype=_DTYPE_CODES[code]).tobytes()
    header = struct.pack(f"<BB{arr.ndim}I", code, arr.ndim, *arr.shape)
    return msgpack.ExtType(ARRAY_EXT, header + data)


def _unpack_array(code: int, data: bytes) -> np.ndarray[Any, Any]:
    if code != ARRAY_EXT:
        raise DecodeError(f"unknown msgpack extension type {code}")
    if len(data) < 2:
        raise DecodeError("array extension too short")
    dtype_code, rank = data[0], data[1]
    dtype = _DTYPE_CODES.get(dtype_code)
    if dtype is None:
        raise DecodeError(f"unknown array dtype code {dtype_code}")
    if rank > _MAX_RANK:
        raise DecodeError(f"array rank {rank} above {_MAX_RANK}")
    head = 2 + 4 * rank
    if len(data) < head:
        raise DecodeError("array header truncated")
    shape = struct.unpack_from(f"<{rank}I", data, 2)
    count = 1
    for n in shape:
        count *= n
    if len(data) - head != count * dtype.itemsize:
        raise DecodeError(f"array of shape {shape} {dtype} does not match its {len(data)} bytes")
    return np.frombuffer(data, dtype=dtype, offset=head).reshape(shape)


def _default(obj: object) -> object:
    if isinstance(obj, np.ndarray):
        return _pack_array(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.floating):
        return float(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    raise TypeError(f"cannot encode {type(obj).__name__}")


class _ThreadPacker(threading.local):
    """One Packer per thread: reused, it is faster than a fresh one (its buffer stays
    allocated, which matters for depth frames) and, unshared, it cannot mix two messages."""

    def __init__(self) -> None:
        self.packer = msgpack.Packer(default=_default, use_bin_type=True)


_local = _ThreadPacker()


def pack(obj: object) -> bytes:
    """Encode a plain structure (lists, dicts, scalars, numpy arrays) as msgpack; thread-safe."""
    packed: bytes = _local.packer.pack(obj)
    return packed


def unpack(payload: bytes, max_bytes: int) -> Any:
    """Decode msgpack from an untrusted payload, refusing anything above ``max_bytes``."""
    if len(payload) > max_bytes:
        raise DecodeError(f"payload of {len(payload)} bytes exceeds the limit of {max_bytes}")
    try:
        return msgpack.unpackb(
            payload,
            raw=False,
            strict_map_key=True,
            ext_hook=_unpack_array,
            max_str_len=max_bytes,
            max_bin_len=max_bytes,
            max_array_len=max_bytes,
            max_map_len=max_bytes,
            max_ext_len=max_bytes,
        )
    except DecodeError:
        raise
    except Exception as exc:  # msgpack raises many types for garbage; all mean the same
        raise DecodeError(f"not valid msgpack: {type(exc).__name__}: {exc}") from exc
