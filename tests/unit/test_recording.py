"""MCAP recordings: written, read back exactly, readable after a cut, gaps counted."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from common.messages import ArmState, ChestSample, DepthFrame, message_types
from common.recording import (
    LIVELINESS,
    NS,
    UNDECODABLE,
    Record,
    RecordingWriter,
    classify,
    liveliness_payload,
    read_info,
    read_records,
    run_metadata,
)
from common.schemas import message_schema
from common.tools.record_tally import GapsPerKey, Tally

pytestmark = pytest.mark.unit

T0 = 1_800_000_000.0
CHEST = "huggiebot/huggie/chest/sample"


def _chest(i: int) -> bytes:
    return ChestSample(seq=i + 1, t=T0 + i / 45, pressure_pa=100_800.0 + i, mic=i % 1024).encode()


def _write(path: Path, n: int = 500, flush_every: int = 0) -> list[Record]:
    written = []
    w = RecordingWriter(path, run_metadata("huggie", {"bus": {"port": 1}}, "huggiebot/huggie/**"))
    start = round(T0 * NS)
    w.write(
        Record(
            "huggiebot/huggie/alive/sensor", LIVELINESS, start, start, 0, liveliness_payload(True)
        )
    )
    for i in range(n):
        r = classify(CHEST, _chest(i), round((T0 + i / 45 + 0.003) * NS))
        w.write(r, "application/msgpack;huggiebot.chest_sample.v1")
        written.append(r)
        if flush_every and (i + 1) % flush_every == 0:
            w.flush()
    depth = DepthFrame(
        seq=1, t=T0, depth_mm=np.full((48, 64), 1500, np.uint16), fx=60, fy=60, cx=32, cy=24
    )
    arms = ArmState(
        seq=1, t=T0, phase="rest", angles_deg=np.zeros((2, 6)), torques_nm=np.ones((2, 6))
    )
    for key, payload in (("camera/depth", depth.encode()), ("arms/state", arms.encode())):
        r = classify(f"huggiebot/huggie/{key}", payload, round((T0 + n / 45) * NS))
        w.write(r)
        written.append(r)
    bad = classify(CHEST, b"\xc1 not msgpack", round((T0 + n / 45 + 1) * NS))
    w.write(bad)
    written.append(bad)
    w.close({"missing_by_seq": "0"})
    return written


def test_every_payload_comes_back_byte_for_byte_in_order(tmp_path: Path) -> None:
    path = tmp_path / "a.mcap"
    written = _write(path)
    back = [r for r in read_records(path) if r.kind != LIVELINESS]
    assert [(r.key, r.kind, r.payload, r.log_ns) for r in back] == [
        (r.key, r.kind, r.payload, r.log_ns) for r in written
    ]
    chest = back[10]
    assert chest.kind == "chest_sample" and chest.sequence == 11
    assert chest.publish_ns == round((T0 + 10 / 45) * NS)  # the message's own t
    assert back[-1].kind == UNDECODABLE and back[-1].message() is None
    msg = back[-2].message()
    assert isinstance(msg, ArmState) and msg.torques_nm.shape == (2, 6)


def test_the_standard_reader_sees_channels_schemas_and_metadata(tmp_path: Path) -> None:
    path = tmp_path / "a.mcap"
    _write(path, n=50)
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
    topics = {(c.topic, c.message_encoding) for c in summary.channels.values()}
    assert (CHEST, "msgpack") in topics
    names = {s.name: s for s in summary.schemas.values()}
    schema = json.loads(names["huggiebot.chest_sample"].data)
    assert schema["prefixItems"][4]["title"] == "pressure_pa"
    assert names["huggiebot.chest_sample"].encoding == "jsonschema"
    assert meta["huggiebot.recording"]["robot"] == "huggie"
    assert json.loads(meta["huggiebot.recording"]["configuration"])["bus"]["port"] == 1
    assert meta["huggiebot.summary"]["missing_by_seq"] == "0"


def test_a_cut_file_reads_up_to_its_last_whole_chunk(tmp_path: Path) -> None:
    path = tmp_path / "a.mcap"
    _write(path, n=3000, flush_every=100)
    cut = tmp_path / "cut.mcap"
    data = path.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    notes: list[str] = []
    back = [r for r in read_records(cut, note=notes.append) if r.kind == "chest_sample"]
    assert 1000 <= len(back) < 3000 and len(back) % 100 == 0
    assert [r.sequence for r in back] == list(range(1, len(back) + 1))
    assert notes and "ends early" in notes[0]
    info = read_info(cut)
    assert not info.complete and info.count == len(back) + 1  # + the liveliness record


def test_info_counts_per_channel(tmp_path: Path) -> None:
    path = tmp_path / "a.mcap"
    _write(path, n=451)
    info = read_info(path)
    chest = next(c for c in info.channels if c.key == CHEST and c.kind == "chest_sample")
    assert info.complete and chest.count == 451
    assert chest.rate_hz == pytest.approx(45.0, rel=0.01)
    assert info.duration_s == pytest.approx(451 / 45 + 1, abs=0.05)


def test_every_message_kind_has_a_schema_naming_all_its_fields() -> None:
    for kind, cls in message_types().items():
        schema = message_schema(cls)
        titles = [item["title"] for item in schema["prefixItems"]]
        assert titles == ["kind", "version", *cls._names], kind
        assert all(len(item) > 1 for item in schema["prefixItems"]), kind


def test_gaps_are_counted_per_publisher_stream() -> None:
    gaps = GapsPerKey()
    for seq in (1, 2, 3, 5, 6):  # one publisher, 4 lost
        gaps.see("a", seq)
    for a, b in zip(range(1, 50), range(2, 200, 4), strict=False):  # two interleaved
        gaps.see("b", a)
        gaps.see("b", b)
    assert gaps.missing == {"a": 1, "b": 3 * 48}
    gaps.see("a", 1)  # a restart
    assert gaps.restarts["a"] == 1 and gaps.missing["a"] == 1


def test_the_recorders_tally_reports_losses_per_key_and_for_the_file() -> None:
    tally = Tally()
    for seq in (1, 2, 5):
        tally.add(classify(CHEST, _chest(seq - 1), 0))
    tally.add(Record("huggiebot/huggie/alive/arms", LIVELINESS, 0, 0, 0, liveliness_payload(True)))
    tally.add(classify(CHEST, b"junk", 0))
    assert tally.summary()["missing_per_key"] == f"{CHEST}=2"
    assert tally.report()[1:] == [
        "missing by sequence number (lost before they reached us):",
        f"  {CHEST}: 2",
        "1 undecodable payload(s) kept as 'undecodable'",
    ]
    assert "5 messages" in tally.progress_line(1.0) and "2 missing by seq" in tally.progress_line(
        1.0
    )
