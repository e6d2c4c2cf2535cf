"""``huggiebot record``: the bus to MCAP files (like ``ros2 bag record``); ``record info FILE``.

The recorder subscribes to a key expression (the robot's whole tree by default) and to the
robot's liveliness tokens, and writes every sample as it came (``common.recording``). Zenoh
holds the samples in a ring (no Python on its thread); a reader thread takes and stamps them;
the main thread takes the reader's queue every ``DRAIN_S``, reads each message's kind, ``t``
and ``seq``, counts sequence gaps per key and writes. SIGINT,
SIGTERM and ``--duration`` finalise the file; a recorder killed outright leaves a file
readable up to its last chunk, and chunks are closed at least every ``--flush`` seconds.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
import time
from collections import deque
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import zenoh

from common import logs
from common.bus import open_session
from common.config import Source
from common.keys import ROOT, Keys
from common.recording import (
    LIVELINESS,
    NS,
    UNDECODABLE,
    Record,
    RecordingError,
    RecordingWriter,
    SeqGaps,
    classify,
    liveliness_payload,
    read_info,
    run_metadata,
)
from common.replay_plan import KeyFilter, ReplayOptions
from common.runtime import ServiceSettings

MAX_PENDING_BYTES = 512 * 1024 * 1024  # queued and not yet written; beyond it, drop and count
DRAIN_S = 0.02  # the writer takes what has come in batches: waking per message costs more
RING_SAMPLES = 20_000  # what Zenoh holds for the reader thread (a few seconds of the robot)
POLL_S = 0.0005  # the reader's nap when the ring is empty: its stamps are this exact
SWITCH_S = 0.001  # the GIL passes this often, so the reader never waits long for the writer


def configure(parser: argparse.ArgumentParser) -> None:
    parser.description = (
        "Record the bus to MCAP: 'huggiebot record [KEYEXPR] -o FILE.mcap' (KEYEXPR relative "
        "to huggiebot/<robot>/ unless it starts with 'huggiebot/'; default: the robot's whole "
        "tree), or 'huggiebot record info FILE.mcap' to see what a recording holds. Ctrl-C, "
        "SIGTERM or --duration end it cleanly; gaps in the messages' sequence numbers are "
        "counted per key and reported at the end."
    )
    parser.add_argument(
        "what",
        nargs="*",
        metavar="KEYEXPR | info FILE",
        help="what to record, or 'info' and a recording",
    )
    parser.add_argument(
        "-o", "--output", type=Path, help="file to write (default huggiebot-<robot>-<time>.mcap)"
    )
    parser.add_argument(
        "--duration", type=float, default=0.0, help="stop after S seconds (0: until Ctrl-C)"
    )
    parser.add_argument(
        "--split-size", type=float, default=0.0, help="start a new file after MB megabytes (0: off)"
    )
    parser.add_argument(
        "--split-duration",
        type=float,
        default=0.0,
        help="start a new file after S seconds (0: off); files are named <output>_0, _1, ...",
    )
    parser.add_argument(
        "--flush", type=float, default=1.0, help="close a chunk at least every S seconds"
    )
    parser.add_argument(
        "--chunk-kb", type=int, default=256, help="chunk size before compression, in KiB"
    )
    parser.add_argument(
        "--compression",
        choices=("lz4", "zstd", "none"),
        default="lz4",
        help="chunk compression: lz4 (default: a third of zstd's CPU beside a live robot), "
        "zstd (files about 40%% smaller), none",
    )
    parser.add_argument(
        "--exclude",
        action="append",
        default=[],
        metavar="KEYEXPR",
        help="leave out keys matching (repeatable; relative to the robot like KEYEXPR), e.g. "
        "camera/depth: the simulated camera alone is about 16 MB/s",
    )
    parser.add_argument(
        "--no-liveliness", action="store_true", help="do not record liveliness changes"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress line")


def run(args: argparse.Namespace, source: Source) -> int:
    settings = ServiceSettings.load(source)
    logs.setup("record", settings.log)
    if args.what[:1] == ["info"]:
        if len(args.what) != 2:
            print("huggiebot record info: give one FILE.mcap", file=sys.stderr)
            return 2
        return _info(Path(args.what[1]))
    if len(args.what) > 1:
        print("huggiebot record: give at most one KEYEXPR", file=sys.stderr)
        return 2
    keys = Keys(settings.bus.robot)
    keyexpr = args.what[0] if args.what else keys.all
    if not keyexpr.startswith(ROOT + "/"):
        keyexpr = f"{ROOT}/{keys.robot}/{keyexpr}"
    try:
        zenoh.KeyExpr(keyexpr)
    except zenoh.ZError as exc:
        print(f"huggiebot record: {keyexpr!r} is not a key expression: {exc}", file=sys.stderr)
        return 2
    output = args.output or Path(f"huggiebot-{keys.robot}-{time.strftime('%Y%m%d-%H%M%S')}.mcap")
    if output.suffix != ".mcap":
        output = output.with_name(output.name + ".mcap")
    recorder = Recorder(
        settings,
        keys,
        keyexpr,
        output,
        split_bytes=int(args.split_size * 1e6),
        split_s=args.split_duration,
        flush_s=args.flush,
        chunk_size=args.chunk_kb * 1024,
        compression=args.compression,
        liveliness=not args.no_liveliness,
        progress=not args.quiet,
        exclude=tuple(args.exclude),
    )
    return recorder.run(args.duration)


@dataclass
class Tally:
    """What the recorder has seen, for the progress line and the end report."""

    records: int = 0
    undecodable: int = 0
    dropped: int = 0
    bytes_in: int = 0
    per_key: dict[str, int] = field(default_factory=dict)
    gaps: SeqGaps = field(default_factory=SeqGaps)
    files: list[Path] = field(default_factory=list)

    def add(self, record: Record) -> None:
        self.records += 1
        self.bytes_in += len(record.payload)
        self.per_key[record.key] = self.per_key.get(record.key, 0) + 1
        if record.kind == UNDECODABLE:
            self.undecodable += 1
        elif record.kind != LIVELINESS:
            self.gaps.see(record.key, record.sequence)

    def summary(self) -> dict[str, str]:
        """For the file's end metadata (text to text)."""
        return {
            "records": str(self.records),
            "undecodable": str(self.undecodable),
            "dropped_by_recorder": str(self.dropped),
            "missing_by_seq": str(self.gaps.total),
            "missing_per_key": ";".join(f"{k}={v}" for k, v in sorted(self.gaps.missing.items())),
        }


class Recorder:
    def __init__(
        self,
        settings: ServiceSettings,
        keys: Keys,
        keyexpr: str,
        output: Path,
        *,
        split_bytes: int = 0,
        split_s: float = 0.0,
        flush_s: float = 1.0,
        chunk_size: int = 256 * 1024,
        compression: str = "lz4",
        liveliness: bool = True,
        progress: bool = True,
        exclude: tuple[str, ...] = (),
    ) -> None:
        self.settings = settings
        self.keys = keys
        self.keyexpr = keyexpr
        self.output = output
        self.split_bytes = split_bytes
        self.split_s = split_s
        self.flush_s = flush_s
        self.chunk_size = chunk_size
        self.compression = compression
        self.liveliness = liveliness
        self.progress = progress
        self.exclude = exclude
        self._keep = KeyFilter(ReplayOptions(exclude=exclude)) if exclude else None
        self.tally = Tally()
        self._pending: deque[tuple[str, bytes, int, str | None]] = deque()
        self._pending_bytes = 0
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._writer: RecordingWriter | None = None
        self._file_started = 0.0

    # taking samples in -----------------------------------------------------------------
    def _pull(self, subscriber: Any) -> None:
        """The reader thread: takes samples from Zenoh's ring as they come and stamps them.

        Zenoh's own thread only pushes into the ring (in Rust, never waiting for Python), so
        a recorder busy writing can never hold up the router or a publisher: a slow listener
        there would delay everyone's traffic, the arms' feedback included. The ring's
        overflow (the oldest dropped) shows as missing sequence numbers.
        """
        while not self._stop.is_set():
            sample = subscriber.try_recv()
            if sample is None:
                time.sleep(POLL_S)
                continue
            now = time.time_ns()
            key = str(sample.key_expr)
            if self._keep is not None and not self._keep(key):
                continue
            payload = sample.payload.to_bytes()
            with self._lock:
                if self._pending_bytes + len(payload) > MAX_PENDING_BYTES:
                    self.tally.dropped += 1
                    continue
                self._pending.append((key, payload, now, str(sample.encoding)))
                self._pending_bytes += len(payload)

    def _on_alive(self, sample: zenoh.Sample) -> None:
        alive = sample.kind == zenoh.SampleKind.PUT
        with self._lock:
            self._pending.append(
                (str(sample.key_expr), liveliness_payload(alive), time.time_ns(), LIVELINESS)
            )

    # the writer -------------------------------------------------------------------------
    def _path(self) -> Path:
        if not (self.split_bytes or self.split_s):
            return self.output
        n = len(self.tally.files)
        return self.output.with_name(f"{self.output.stem}_{n}{self.output.suffix}")

    def _open(self) -> RecordingWriter:
        s = self.settings
        config = {"bus": asdict(s.bus), "runtime": asdict(s.runtime), "log": asdict(s.log)}
        path = self._path()
        path.parent.mkdir(parents=True, exist_ok=True)
        writer = RecordingWriter(
            path,
            run_metadata(self.keys.robot, config, self.keyexpr, self.exclude),
            chunk_size=self.chunk_size,
            compression=self.compression,
        )
        self.tally.files.append(path)
        self._file_started = time.monotonic()
        return writer

    def _drain(self) -> None:
        with self._lock:
            batch = list(self._pending)
            self._pending.clear()
            self._pending_bytes = 0
        for key, payload, log_ns, encoding in batch:
            if encoding == LIVELINESS:
                record = Record(key, LIVELINESS, log_ns, log_ns, 0, payload)
            else:
                record = classify(key, payload, log_ns)
            self._maybe_split()
            assert self._writer is not None
            self._writer.write(record, encoding if encoding != LIVELINESS else None)
            self.tally.add(record)

    def _maybe_split(self) -> None:
        assert self._writer is not None
        too_big = self.split_bytes and self._writer.bytes_written >= self.split_bytes
        too_long = self.split_s and time.monotonic() - self._file_started >= self.split_s
        if too_big or too_long:
            self._writer.close(self.tally.summary())
            self._writer = self._open()

    def run(self, duration_s: float = 0.0) -> int:
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, lambda *_: self.stop())
        sys.setswitchinterval(SWITCH_S)
        session = open_session(self.settings.bus, self._stop)
        declared: list[Any] = []
        reader: threading.Thread | None = None
        try:
            self._writer = self._open()
            subscriber = session.declare_subscriber(
                self.keyexpr, zenoh.handlers.RingChannel(RING_SAMPLES)
            )
            declared.append(subscriber)
            reader = threading.Thread(target=self._pull, args=(subscriber,), daemon=True)
            reader.start()
            if self.liveliness:
                declared.append(
                    session.liveliness().declare_subscriber(
                        self.keys.alive("*"), self._on_alive, history=True
                    )
                )
            print(f"recording {self.keyexpr} to {self._writer.path}", file=sys.stderr, flush=True)
            self._loop(duration_s)
        finally:
            self._stop.set()
            if reader is not None:
                reader.join(timeout=2.0)
            for entity in declared:
                entity.undeclare()
            session.close()
            self._drain_last()
        self._report()
        return 0

    def stop(self) -> None:
        self._stop.set()

    def _loop(self, duration_s: float) -> None:
        started = time.monotonic()
        last_flush = last_progress = started
        while not self._stop.wait(DRAIN_S):
            self._drain()
            now = time.monotonic()
            if now - last_flush >= self.flush_s:
                assert self._writer is not None
                self._writer.flush()
                last_flush = now
            if self.progress and now - last_progress >= 5.0:
                last_progress = now
                print(self._progress_line(now - started), file=sys.stderr, flush=True)
            if duration_s and now - started >= duration_s:
                break

    def _drain_last(self) -> None:
        if self._writer is None:
            return
        self._drain()
        self._writer.close(self.tally.summary())

    def _progress_line(self, elapsed: float) -> str:
        t = self.tally
        return (
            f"recording: {elapsed:6.0f} s, {t.records} messages, {t.bytes_in / 1e6:.1f} MB, "
            f"{len(t.per_key)} keys, {t.gaps.total} missing by seq, {t.dropped} dropped"
        )

    def _report(self) -> None:
        t = self.tally
        files = ", ".join(str(p) for p in t.files)
        print(
            f"recorded {t.records} messages ({t.bytes_in / 1e6:.1f} MB) on {len(t.per_key)} keys "
            f"to {files}",
            file=sys.stderr,
        )
        if t.gaps.missing:
            print("missing by sequence number (lost before they reached us):", file=sys.stderr)
            for key, n in sorted(t.gaps.missing.items()):
                print(f"  {key}: {n}", file=sys.stderr)
        else:
            print("no message missing by sequence number", file=sys.stderr)
        if t.undecodable:
            print(f"{t.undecodable} undecodable payload(s) kept as 'undecodable'", file=sys.stderr)
        if t.dropped:
            print(f"{t.dropped} message(s) DROPPED: the disk could not keep up", file=sys.stderr)


def _info(path: Path) -> int:
    try:
        info = read_info(path)
    except RecordingError as exc:
        print(f"huggiebot record info: {exc}", file=sys.stderr)
        return 2
    run_meta = info.metadata.get("huggiebot.recording", {})
    end = info.metadata.get("huggiebot.summary", {})
    print(f"file:      {info.path} ({info.size / 1e6:.2f} MB)")
    if not info.complete:
        print("complete:  no: the recorder did not finish; read up to its last whole chunk")
    robot, version = run_meta.get("robot", "?"), run_meta.get("huggiebot_version", "?")
    print(f"robot:     {robot} (huggiebot {version}, host {run_meta.get('host', '?')})")
    if run_meta.get("exclude"):
        print(f"left out:  {run_meta['exclude']} (on purpose, not lost)")
    if info.count:
        start = time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(info.first_ns / NS))
        print(f"start:     {start}")
    print(f"duration:  {info.duration_s:.1f} s")
    print(f"messages:  {info.count}")
    if end:
        print(
            f"missing:   {end.get('missing_by_seq', '?')} by sequence number, "
            f"{end.get('dropped_by_recorder', '?')} dropped by the recorder, "
            f"{end.get('undecodable', '?')} undecodable"
        )
    width = max((len(c.key) for c in info.channels), default=10)
    print(f"\n{'key':<{width}}  {'kind':<18} {'count':>8} {'rate':>9}")
    for c in info.channels:
        print(f"{c.key:<{width}}  {c.kind:<18} {c.count:>8} {c.rate_hz:>7.1f} Hz")
    return 0
