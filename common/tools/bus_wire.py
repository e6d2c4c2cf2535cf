"""What a payload on the bus is, read from its head alone: kind, version, seq, and sender."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

import msgpack

from common.codec import DecodeError
from common.display import encoding_kind
from common.messages import decode_any, message_types

_SENDER_FIELDS: Final = ("sender", "service")


@dataclass(frozen=True)
class Header:
    """The head of a message on the wire: ``[kind, version, seq, ...]``."""

    kind: str
    version: int
    seq: int | None


def peek(payload: bytes) -> Header | None:
    """Kind, version and seq of a payload without decoding the rest (a depth frame's pixels
    are never touched); None when the payload is not shaped like a message."""
    unpacker = msgpack.Unpacker(raw=False, max_buffer_size=max(len(payload), 1))
    try:
        unpacker.feed(payload)
        size = unpacker.read_array_header()
        if size < 2:
            return None
        kind, version = unpacker.unpack(), unpacker.unpack()
        seq = unpacker.unpack() if size > 2 else None
    except (msgpack.UnpackException, ValueError):
        return None
    if not isinstance(kind, str) or type(version) is not int:
        return None
    return Header(kind, version, seq if type(seq) is int else None)


def kind_text(header: Header | None) -> str:
    if header is None or header.kind not in message_types():
        return "?"
    return f"{header.kind} v{header.version}"


def encoding_text(encoding: str) -> str:
    ours = encoding_kind(encoding)
    return f"{ours[0]} v{ours[1]}" if ours else encoding


def senders_of(header: Header | None, payload: bytes) -> list[str]:
    """The ``sender``/``service`` field of the kinds that carry one (decoded only for them)."""
    cls = message_types().get(header.kind) if header else None
    if cls is None or not any(f in cls._names for f in _SENDER_FIELDS):
        return []
    try:
        msg = decode_any(payload)
    except DecodeError:
        return []
    return [str(getattr(msg, f)) for f in _SENDER_FIELDS if f in cls._names]
