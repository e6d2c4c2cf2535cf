"""Recordings of the bus: MCAP files written and read back.

One MCAP channel per (key, message kind), message encoding ``msgpack`` (MCAP's registered
name), and a JSON Schema per kind generated from ``common.messages`` (``common.schemas``).
A message's log time is when the recorder received it, its publish time the message's own
``t``, its sequence the message's ``seq``; the payload is kept byte for byte, so a replay puts
exactly what was on the bus. Liveliness changes are recorded too, on the token's key with the
kind ``liveliness`` (payload ``{"alive": bool}``); a payload whose head ``[kind, version, seq, t]``
is not a known message's is kept with the kind ``undecodable``, counted, and never passed off
as a message.

Chunks are compressed (lz4 by default, zstd on request) and the recorder closes a chunk at
least every second, so a recorder killed without warning leaves a file readable up to its last
complete chunk (``read_records`` falls back to a linear scan when the summary is missing).
Writing and reading stay in one module, because they must agree on every channel, field and
metadata name of the file.
"""

from __future__ import annotations

import json
import math
import platform
import struct
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any, Final

import msgpack
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from common import codec, schemas
from common.codec import DecodeError
from common.messages import Message, decode_any, message_types

PROFILE: Final = "huggiebot"
MESSAGE_ENCODING: Final = "msgpack"
LIVELINESS: Final = "liveliness"
UNDECODABLE: Final = "undecodable"
METADATA_RUN: Final = "huggiebot.recording"
METADATA_END: Final = "huggiebot.summary"
NS: Final = 1_000_000_000


class RecordingError(ValueError):
    """A file that is not a readable recording; the message names the file."""


@dataclass(frozen=True, slots=True)
class Record:
    """One recorded sample: where it was, what kind, when, and its exact bytes."""

    key: str
    kind: str
    log_ns: int  # when the recorder received it (Unix time, ns)
    publish_ns: int  # the message's own t (ns); the log time for liveliness and undecodable
    sequence: int  # the message's seq (0 when it has none)
    payload: bytes

    def message(self) -> Message | None:
        """The decoded message, or None for liveliness and undecodable records."""
        if self.kind in (LIVELINESS, UNDECODABLE):
            return None
        try:
            return decode_any(self.payload)
        except DecodeError:
            return None

    @property
    def alive(self) -> bool | None:
        """For a liveliness record: whether the token appeared (True) or vanished."""
        if self.kind != LIVELINESS:
            return None
        return bool(codec.unpack(self.payload, 64).get("alive"))


def liveliness_payload(alive: bool) -> bytes:
    return codec.pack({"alive": alive})


def classify(key: str, payload: bytes, log_ns: int) -> Record:
    """A received payload as a record: its kind, seq and t read from the message's head.

    Only the head ``[kind, version, seq, t]`` is read (a depth frame's pixels are never
    unpacked): a recorder keeps what was on the bus, and the services that read it validate
    every field. A payload whose head is not that of a known kind is ``undecodable``.
    """
    head = _head(payload)
    if head is None:
        return Record(key, UNDECODABLE, log_ns, log_ns, 0, payload)
    kind, seq, t = head
    return Record(key, kind, log_ns, round(t * NS), seq, payload)


_KINDS = frozenset(message_types())


def _head(payload: bytes) -> tuple[str, int, float] | None:
    unpacker = msgpack.Unpacker(raw=False, max_buffer_size=len(payload) + 1)
    try:
        unpacker.feed(payload)
        if unpacker.read_array_header() < 4:
            return None
        kind, _version, seq, t = (unpacker.unpack() for _ in range(4))
    except Exception:  # msgpack raises many types for garbage; all mean the same
        return None
    ok = (
        isinstance(kind, str)
        and kind in _KINDS
        and type(seq) is int
        and seq >= 0
        and isinstance(t, float | int)
        and not isinstance(t, bool)
        and math.isfinite(t)
        and 0 <= t < 1e11
    )
    return (kind, seq, float(t)) if ok else None


def run_metadata(
    robot: str, config: dict[str, Any], keyexpr: str, exclude: tuple[str, ...] = ()
) -> dict[str, str]:
    """What a recording says about where it came from (MCAP metadata is text to text)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        ours = version("huggiebot")
    except PackageNotFoundError:
        ours = "unknown"
    return {
        "robot": robot,
        "keyexpr": keyexpr,
        "exclude": ",".join(exclude),  # keys left out on purpose: absent, not lost
        "huggiebot_version": ours,
        "host": platform.node(),
        "python": platform.python_version(),
        "configuration": json.dumps(config, sort_keys=True, default=str),
    }


class RecordingWriter:
    """Writes records to one MCAP file; ``close()`` adds the summary and the end metadata."""

    def __init__(
        self,
        path: Path,
        metadata: dict[str, str],
        *,
        chunk_size: int = 256 * 1024,
        compression: str = "lz4",
    ) -> None:
        self.path = path
        self._out: IO[bytes] = open(path, "wb")  # noqa: SIM115 (closed in close())
        kinds = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4}
        self._writer = Writer(
            self._out,
            chunk_size=chunk_size,
            compression=kinds.get(compression, CompressionType.NONE),
        )
        self._writer.start(profile=PROFILE, library="huggiebot")
        self._writer.add_metadata(METADATA_RUN, metadata)
        self._schemas: dict[str, int] = {}
        self._channels: dict[tuple[str, str], int] = {}
        self.count = 0
        self.first_ns: int | None = None
        self.last_ns: int | None = None
        self.closed = False

    @property
    def bytes_written(self) -> int:
        return self._out.tell()

    def _schema(self, kind: str) -> int:
        found = self._schemas.get(kind)
        if found is not None:
            return found
        cls = message_types().get(kind)
        if cls is None:  # liveliness, undecodable: self-describing msgpack, no schema
            sid = 0
        else:
            sid = self._writer.register_schema(
                f"huggiebot.{kind}", schemas.ENCODING, schemas.schema_bytes(cls)
            )
        self._schemas[kind] = sid
        return sid

    def _channel(self, key: str, kind: str, encoding: str | None) -> int:
        found = self._channels.get((key, kind))
        if found is not None:
            return found
        meta = {"kind": kind, "zenoh.key_expr": key}
        if encoding:
            meta["zenoh.encoding"] = encoding
        cid = self._writer.register_channel(key, MESSAGE_ENCODING, self._schema(kind), meta)
        self._channels[(key, kind)] = cid
        return cid

    def write(self, record: Record, encoding: str | None = None) -> None:
        cid = self._channel(record.key, record.kind, encoding)
        self._writer.add_message(
            cid, record.log_ns, record.payload, record.publish_ns, record.sequence & 0xFFFFFFFF
        )
        self.count += 1
        if self.first_ns is None:
            self.first_ns = record.log_ns
        self.last_ns = record.log_ns

    def flush(self) -> None:
        """End the chunk in progress and hand everything to the OS (survives a SIGKILL)."""
        self._writer.flush()

    def close(self, summary: dict[str, str] | None = None) -> None:
        if self.closed:
            return
        self.closed = True
        if summary:
            self._writer.add_metadata(METADATA_END, summary)
        self._writer.finish()
        self._out.close()


def _records_from(channels: dict[int, Any], message: Any) -> Record:
    channel = channels[message.channel_id]
    kind = channel.metadata.get("kind", "")
    return Record(
        channel.topic,
        kind,
        message.log_time,
        message.publish_time,
        message.sequence,
        bytes(message.data),
    )


def read_records(
    path: Path, *, keep: Callable[[str], bool] | None = None, note: Callable[[str], None] = print
) -> Iterator[Record]:
    """Every record of a file in log-time order (a cut file: up to its last whole chunk).

    ``keep(key)`` selects channels; ``note`` hears about a file that ends early.
    """
    try:
        with open(path, "rb") as stream:
            reader = make_reader(stream)
            summary = reader.get_summary()
            if summary is None:
                raise McapError("no summary")
            wanted = [c.topic for c in summary.channels.values() if keep is None or keep(c.topic)]
            for _schema, channel, message in reader.iter_messages(topics=wanted):
                yield _records_from({channel.id: channel}, message)
            return
    except (McapError, struct.error, EOFError, ValueError, OSError) as exc:
        if isinstance(exc, FileNotFoundError):
            raise RecordingError(f"{path}: no such file") from None
        yield from _scan(path, keep, note)


def _scan(
    path: Path, keep: Callable[[str], bool] | None, note: Callable[[str], None]
) -> Iterator[Record]:
    """A linear scan for a file without a usable summary (the recorder was killed)."""
    from mcap.records import Channel
    from mcap.records import Message as McapMessage
    from mcap.stream_reader import StreamReader

    channels: dict[int, Channel] = {}
    count = 0
    with open(path, "rb") as stream:
        try:
            for item in StreamReader(stream, skip_magic=False).records:
                if isinstance(item, Channel):
                    channels[item.id] = item
                elif isinstance(item, McapMessage):
                    ch = channels.get(item.channel_id)
                    if ch is not None and (keep is None or keep(ch.topic)):
                        count += 1
                        yield _records_from(channels, item)
        except (McapError, struct.error, EOFError, ValueError) as exc:
            note(f"{path}: the file ends early ({type(exc).__name__}); {count} records read")
            return
    note(f"{path}: no summary at the end (the recorder did not finish); {count} records read")


def recorded_channels(path: Path) -> list[tuple[str, str]]:
    """Every (key, kind) a file has a channel for: from its summary, without reading the
    messages; by a scan when the summary is missing (a killed recorder)."""
    try:
        with open(path, "rb") as stream:
            summary = make_reader(stream).get_summary()
    except FileNotFoundError:
        raise RecordingError(f"{path}: no such file") from None
    except (McapError, struct.error, EOFError, ValueError, OSError):
        summary = None
    if summary is not None:
        return [(c.topic, c.metadata.get("kind", "")) for c in summary.channels.values()]
    return list(dict.fromkeys((r.key, r.kind) for r in read_records(path, note=lambda _m: None)))


@dataclass(frozen=True)
class ChannelInfo:
    key: str
    kind: str
    count: int
    first_ns: int
    last_ns: int

    @property
    def rate_hz(self) -> float:
        span = (self.last_ns - self.first_ns) / NS
        return (self.count - 1) / span if self.count > 1 and span > 0 else 0.0


@dataclass(frozen=True)
class RecordingInfo:
    path: Path
    size: int
    complete: bool  # False: the summary was missing (read by scanning)
    count: int
    first_ns: int
    last_ns: int
    channels: tuple[ChannelInfo, ...]
    metadata: dict[str, dict[str, str]]

    @property
    def duration_s(self) -> float:
        return (self.last_ns - self.first_ns) / NS if self.count else 0.0


def read_info(path: Path) -> RecordingInfo:
    """What a recording holds, from its summary, or by reading it all when that is missing."""
    if not path.is_file():
        raise RecordingError(f"{path}: no such file")
    metadata: dict[str, dict[str, str]] = {}
    with open(path, "rb") as stream:
        try:
            reader = make_reader(stream)
            summary = reader.get_summary()
            for item in reader.iter_metadata():
                metadata[item.name] = dict(item.metadata)
        except (McapError, struct.error, EOFError, ValueError):
            summary = None
    if summary is not None and summary.statistics is not None:
        stats = summary.statistics
        # per-channel first/last times are not in the summary: one pass over the indexes
        spans: dict[int, list[int]] = {}
        with open(path, "rb") as stream:
            for _s, channel, message in make_reader(stream).iter_messages(log_time_order=False):
                span = spans.setdefault(channel.id, [message.log_time, message.log_time])
                span[0] = min(span[0], message.log_time)
                span[1] = max(span[1], message.log_time)
        channels = tuple(
            ChannelInfo(
                ch.topic,
                ch.metadata.get("kind", ""),
                stats.channel_message_counts.get(cid, 0),
                *spans.get(cid, [0, 0]),
            )
            for cid, ch in sorted(summary.channels.items(), key=lambda kv: kv[1].topic)
        )
        return RecordingInfo(
            path,
            path.stat().st_size,
            True,
            stats.message_count,
            stats.message_start_time,
            stats.message_end_time,
            channels,
            metadata,
        )
    return _info_by_scan(path, metadata)


def _info_by_scan(path: Path, metadata: dict[str, dict[str, str]]) -> RecordingInfo:
    counts: dict[tuple[str, str], list[int]] = {}
    for r in read_records(path, note=lambda _m: None):
        c = counts.setdefault((r.key, r.kind), [0, r.log_ns, r.log_ns])
        c[0] += 1
        c[1] = min(c[1], r.log_ns)
        c[2] = max(c[2], r.log_ns)
    channels = tuple(ChannelInfo(k, kind, *v) for (k, kind), v in sorted(counts.items()))
    total = sum(c.count for c in channels)
    first = min((c.first_ns for c in channels), default=0)
    last = max((c.last_ns for c in channels), default=0)
    return RecordingInfo(path, path.stat().st_size, False, total, first, last, channels, metadata)
