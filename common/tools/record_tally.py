"""What the recorder has seen: counts per key and the messages missing by sequence number."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from common.recording import LIVELINESS, UNDECODABLE, Record


@dataclass
class GapsPerKey:
    """Messages missing between consecutive sequence numbers, per key.

    A key can have several publishers (sim/truth has three); their numbers are told apart as
    separate streams: each message continues the stream whose last number is the highest
    below its own (within ``reach``), or starts a new one. A number at or below a stream's
    last is a restart or a reordering, counted apart.
    """

    reach: int = 1_000
    streams: dict[str, list[int]] = field(default_factory=dict)
    missing: dict[str, int] = field(default_factory=dict)
    restarts: dict[str, int] = field(default_factory=dict)

    def see(self, key: str, seq: int) -> int:
        """Record ``seq`` on ``key``; returns how many numbers were skipped before it."""
        lasts = self.streams.setdefault(key, [])
        below = [i for i, last in enumerate(lasts) if last < seq <= last + self.reach]
        if not below:
            if lasts and seq <= max(lasts):
                self.restarts[key] = self.restarts.get(key, 0) + 1
            if len(lasts) < 16:
                lasts.append(seq)
            else:
                lasts[lasts.index(min(lasts))] = seq
            return 0
        i = max(below, key=lambda j: lasts[j])
        skipped = seq - lasts[i] - 1
        lasts[i] = seq
        if skipped:
            self.missing[key] = self.missing.get(key, 0) + skipped
        return skipped

    @property
    def total(self) -> int:
        return sum(self.missing.values())


@dataclass
class Tally:
    """What the recorder has seen, for the progress line and the end report."""

    records: int = 0
    undecodable: int = 0
    dropped: int = 0
    bytes_in: int = 0
    per_key: dict[str, int] = field(default_factory=dict)
    gaps: GapsPerKey = field(default_factory=GapsPerKey)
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

    def progress_line(self, elapsed: float) -> str:
        return (
            f"recording: {elapsed:6.0f} s, {self.records} messages, {self.bytes_in / 1e6:.1f} MB, "
            f"{len(self.per_key)} keys, {self.gaps.total} missing by seq, {self.dropped} dropped"
        )

    def report(self) -> list[str]:
        """The end report's lines."""
        files = ", ".join(str(p) for p in self.files)
        lines = [
            f"recorded {self.records} messages ({self.bytes_in / 1e6:.1f} MB) on "
            f"{len(self.per_key)} keys to {files}"
        ]
        if self.gaps.missing:
            lines.append("missing by sequence number (lost before they reached us):")
            lines += [f"  {key}: {n}" for key, n in sorted(self.gaps.missing.items())]
        else:
            lines.append("no message missing by sequence number")
        if self.undecodable:
            lines.append(f"{self.undecodable} undecodable payload(s) kept as 'undecodable'")
        if self.dropped:
            lines.append(f"{self.dropped} message(s) DROPPED: the disk could not keep up")
        return lines
