"""The recorder behind ``huggiebot record``: the bus, as it came, into MCAP files.

Zenoh holds the samples in a ring (no Python on its thread); a reader thread takes and stamps
them; the main thread takes the reader's queue every ``DRAIN_S``, reads each message's kind,
``t`` and ``seq`` (``common.recording.classify``), counts sequence gaps per key and writes.
Chunks are closed at least every ``flush_s``, so a recorder killed outright leaves a file
readable up to its last chunk; ``stop()`` (SIGINT, SIGTERM) or the duration finalise it.
"""

from __future__ import annotations

import signal
import sys
import threading
import time
from collections import deque
from dataclasses import asdict
from pathlib import Path
from typing import Any

import zenoh

from common.bus import open_session
from common.keys import Keys
from common.recording import (
    LIVELINESS,
    Record,
    RecordingWriter,
    classify,
    liveliness_payload,
    run_metadata,
)
from common.replay_plan import KeyFilter, ReplayOptions
from common.runtime import ServiceSettings
from common.tools.record_tally import Tally

MAX_PENDING_BYTES = 512 * 1024 * 1024  # queued and not yet written; beyond it, drop and count
DRAIN_S = 0.02  # the writer takes what has come in batches: waking per message costs more
RING_SAMPLES = 20_000  # what Zenoh holds for the reader thread (a few seconds of the robot)
POLL_S = 0.0005  # the reader's nap when the ring is empty: its stamps are this exact
SWITCH_S = 0.001  # the GIL passes this often, so the reader never waits long for the writer


class Recorder:
    """Records one key expression, and the robot's liveliness, until stopped."""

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
                print(self.tally.progress_line(now - started), file=sys.stderr, flush=True)
            if duration_s and now - started >= duration_s:
                break

    def _drain_last(self) -> None:
        if self._writer is None:
            return
        self._drain()
        self._writer.close(self.tally.summary())

    def _report(self) -> None:
        for line in self.tally.report():
            print(line, file=sys.stderr)
