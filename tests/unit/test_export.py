"""`huggiebot export`: a synthetic recording (touch-model hugs, contact events, the sim's touch
truth) written with RecordingWriter, exported, and read back the way `huggiebot train` reads."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

from common import corpus_export, export_files
from common.cli import main
from common.keys import Keys
from common.messages import ChestSample, ContactEvent, Message, SimTruth
from common.recording import NS, RecordingWriter, classify
from services.perception.dataset import find_hug
from services.perception.recordings import read_recordings
from sim.touch import corpus as sim_corpus
from sim.touch.labels import LABEL_NAMES, Action
from sim.touch.model import HugTrace, simulate_hug
from sim.touch.person import sample_person
from sim.touch.script import natural_hug_script

pytestmark = pytest.mark.unit

KEYS = Keys("huggie")
T0 = 1_700_000_000.0
RATE = 45.0
REST_PA = 100_800.0
LATENCY_S = 0.002  # the recorder receives each message this long after its t


@dataclass
class Hug:
    start: float  # Unix time of the trace's first sample
    trace: HugTrace
    visitor: int

    def gestures(self) -> list[tuple[float, float, str]]:
        """The truth's gesture segments on Unix time, consecutive ones of a label joined."""
        out: list[tuple[float, float, str]] = []
        for seg in self.trace.segments:
            if seg.action.value not in corpus_export.GESTURES:
                continue
            a, b = self.start + seg.start_s, self.start + seg.end_s
            if out and out[-1][2] == seg.action.value and abs(out[-1][1] - a) < 1e-9:
                out[-1] = (out[-1][0], b, seg.action.value)
            else:
                out.append((a, b, seg.action.value))
        return out


@dataclass
class Session:
    """Chest samples of a few hugs with rest between them, and what the bus said about them."""

    hugs: list[Hug] = field(default_factory=list)
    samples: list[ChestSample] = field(default_factory=list)
    drop: set[int] = field(default_factory=set)  # sample numbers lost on the way

    def rest(self, seconds: float, rng: np.random.Generator) -> None:
        for _ in range(round(seconds * RATE)):
            self._sample(REST_PA + float(rng.normal(0, 3)), int(rng.integers(3, 9)))

    def hug(self, trace: HugTrace, visitor: int) -> None:
        self.hugs.append(Hug(self._next_t(), trace, visitor))
        for p, m in zip(trace.pressure_pa, trace.mic, strict=True):
            self._sample(REST_PA + float(p - trace.pressure_pa[0]), int(m))

    def _next_t(self) -> float:
        return T0 + len(self.samples) / RATE

    def _sample(self, pressure: float, mic: int) -> None:
        n = len(self.samples) + 1
        self.samples.append(ChestSample(seq=n, t=self._next_t(), pressure_pa=pressure, mic=mic))

    def touch_truth(self) -> list[SimTruth]:
        """Each change, then a refresh a second later (same ``since``), like the launcher."""
        out: list[SimTruth] = []
        for number, hug in enumerate(self.hugs, 1):
            segs = [(hug.start + s.start_s, s.action) for s in hug.trace.segments]
            segs.append((hug.start + len(hug.trace) / RATE, Action.IDLE))
            for at, action in segs:
                fields = {
                    "action": action.value,
                    "contact": action.has_contact,
                    "visitor": hug.visitor,
                    "hug": number,
                    "since": at,
                }
                out.append(SimTruth(seq=0, t=at, label="touch", fields=dict(fields)))
                out.append(SimTruth(seq=0, t=at + 0.4, label="touch", fields=dict(fields)))
        return sorted(out, key=lambda m: m.t)

    def contact_events(self) -> list[ContactEvent]:
        """What perception would say: on 3 samples after the hands land, off 9 after."""
        out = []
        for hug in self.hugs:
            on = np.flatnonzero(hug.trace.contact)
            begin = hug.start + (on[0] + 2) / RATE
            end = hug.start + (on[-1] + 9) / RATE
            out.append(ContactEvent(seq=0, t=begin, on=True, baseline_pa=None, baseline_mic=None))
            out.append(
                ContactEvent(
                    seq=0, t=begin + 3.3, on=True, baseline_pa=REST_PA + 40, baseline_mic=20.0
                )
            )
            out.append(ContactEvent(seq=0, t=end, on=False, baseline_pa=None, baseline_mic=None))
        return out


def make_session(visitors: int = 2, seed: int = 4) -> Session:
    rng = np.random.default_rng(seed)
    session = Session()
    session.rest(3.0, rng)
    for visitor in range(1, visitors + 1):
        person = sample_person(rng, person_id=f"V{visitor:02d}")
        script = natural_hug_script(person, rng, bouts=3)
        session.hug(simulate_hug(person, script, rng), visitor)
        session.rest(5.0, rng)
    return session


def write_mcap(path: Path, messages: Iterator[tuple[str, Message]]) -> Path:
    writer = RecordingWriter(path, {"robot": "huggie"}, chunk_size=64 * 1024)
    ordered = sorted(messages, key=lambda km: km[1].t)
    for seq, (key, made) in enumerate(ordered, 1):
        msg = made if made.seq else type(made)(**{**made.to_dict(), "seq": seq})
        writer.write(classify(key, msg.encode(), round((msg.t + LATENCY_S) * NS)))
    writer.close()
    return path


def recorded(session: Session, path: Path, *, truth: bool = True, contact: bool = True) -> Path:
    def messages() -> Iterator[tuple[str, Message]]:
        for sample in session.samples:
            if sample.seq not in session.drop:
                yield KEYS.chest_sample, sample
        if contact:
            for event in session.contact_events():
                yield KEYS.perception_contact, event
        if truth:
            for msg in session.touch_truth():
                yield KEYS.sim_truth, msg

    return write_mcap(path, messages())


def export(capsys: pytest.CaptureFixture[str], *argv: str | Path) -> tuple[int, str, str]:
    code = main(["export", *map(str, argv)])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def session() -> Session:
    return make_session()


def close_intervals(
    got: list[tuple[float, float, str]], want: list[tuple[float, float, str]]
) -> None:
    assert [g[2] for g in got] == [w[2] for w in want], (got, want)
    for g, w in zip(got, want, strict=True):
        assert abs(g[0] - w[0]) < 0.0011 and abs(g[1] - w[1]) < 0.0011, (g, w)


def test_the_vocabulary_is_the_corpus_format() -> None:
    assert export_files.FORMAT == sim_corpus.FORMAT
    assert export_files.FORMAT_VERSION == sim_corpus.FORMAT_VERSION
    assert export_files.LABELS == LABEL_NAMES
    assert tuple(a.value for a in Action) == corpus_export.ACTIONS
    assert export_files.SAMPLES_HEADER == sim_corpus.SAMPLES_HEADER
    assert export_files.ANNOTATIONS_HEADER == sim_corpus.ANNOTATIONS_HEADER
    assert export_files.TRUTH_HEADER == sim_corpus.TRUTH_HEADER


def origin(session: Session, contact_on: float) -> float:
    """The exported hug's clock origin: its first sample, a margin before contact."""
    lo = contact_on - corpus_export.MARGIN_S - 1e-9
    return next(s.t for s in session.samples if s.t >= lo and s.seq not in session.drop)


def test_a_sim_recording_exports_per_visitor_with_the_truths_gestures(
    session: Session, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    mcap = recorded(session, tmp_path / "sim.mcap")
    code, out, err = export(capsys, mcap, tmp_path / "out")
    assert code == 0, err
    recs = read_recordings(tmp_path / "out")
    assert [r.user_id for r in recs.recordings] == ["V01", "V02"]
    assert "2 hugs of 2 users" in out and "contact from perception" in out
    assert "gestures from the simulator's truth" in out
    events = [e for e in session.contact_events() if e.baseline_pa is None]
    for n, (rec, hug) in enumerate(zip(recs.recordings, session.hugs, strict=True)):
        first = origin(session, events[2 * n].t)
        want = [(a - first, b - first, label) for a, b, label in hug.gestures()]
        assert want, "the script has gestures"
        close_intervals([(iv.start_s, iv.end_s, iv.label) for iv in rec.intervals], want)
        assert rec.t[0] == 0.0 and np.all(np.diff(rec.t) > 0)
        assert rec.truth and rec.truth[0].start_s == 0.0
        span = find_hug(rec)  # what the trainer finds: the whole hug, rest on either side
        assert span is not None and span.start > 0 and span.end < len(rec.t)


def test_the_samples_truth_column_is_the_truth_at_each_sample(
    session: Session, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    mcap = recorded(session, tmp_path / "sim.mcap", contact=False)
    code, out, _ = export(capsys, mcap, tmp_path / "out")
    assert code == 0 and "contact from truth" in out
    rows = (tmp_path / "out" / "V01" / "H01.samples.csv").read_text().splitlines()
    assert rows[0] == export_files.SAMPLES_HEADER
    hug = session.hugs[0]
    landing = next(s for s in hug.trace.segments if s.action.has_contact).start_s
    k = round((hug.start - origin(session, hug.start + landing)) * RATE)
    truth = [r.split(",")[3] for r in rows[1:]]
    contact = [r.split(",")[4] == "1" for r in rows[1:]]
    labels = [LABEL_NAMES[c] for c in hug.trace.label.tolist()]
    assert truth[k : k + len(labels)] == labels
    assert contact[k : k + len(labels)] == hug.trace.contact.tolist()
    assert set(truth[:k]) == {"none"} and not any(contact[:k])
    assert set(truth[k + len(labels) :]) == {"none"}


def test_annotations_from_a_file_relative_or_absolute_and_a_bad_row_refused(
    session: Session, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    mcap = recorded(session, tmp_path / "plain.mcap", truth=False)
    hug = session.hugs[1]
    a, b, label = hug.gestures()[0]
    start = T0 + LATENCY_S  # the first message's log time: the recording's start
    relative = tmp_path / "rel.csv"
    relative.write_text(f"start_s,end_s,label\n# a comment\n{a - start},{b - start},{label}\n")
    absolute = tmp_path / "abs.csv"
    far = T0 + 5000  # after the recording: in no hug
    absolute.write_text(
        f"start_unix,end_unix,label\n{a},{b},{label}\n1,2,hold\n{far},{far + 1},pat\n"
    )
    for name, marks in (("rel", relative), ("abs", absolute)):
        code, out, err = export(
            capsys, mcap, tmp_path / name, "--annotations", marks, "--user", "R1"
        )
        assert code == 0, err
        assert "gestures from the file" in out
        assert ("1 of 2 annotated intervals fall in no hug" in err) == (name == "abs"), err
        recs = read_recordings(tmp_path / name).recordings
        assert [r.user_id for r in recs] == ["R1", "R1"]
        first = origin(session, session.contact_events()[3].t)
        got = [(i.start_s, i.end_s, i.label) for i in recs[1].intervals]
        close_intervals(got, [(a - first, b - first, label)])
        assert recs[0].intervals == ()
    bad = tmp_path / "bad.csv"
    bad.write_text("start_s,end_s,label\n1.0,2.0,rub\n3.0,x,pat\n")
    code, _, err = export(capsys, mcap, tmp_path / "bad", "--annotations", bad)
    assert code == 2 and f"{bad}:3:" in err and "numbers" in err
    bad.write_text("start_s,end_s,label\n1.0,2.0,tickle\n")
    code, _, err = export(capsys, mcap, tmp_path / "bad", "--annotations", bad)
    assert code == 2 and f"{bad}:2:" in err and "tickle" in err
    bad.write_text("from,to,what\n")
    code, _, err = export(capsys, mcap, tmp_path / "bad", "--annotations", bad)
    assert code == 2 and f"{bad}:1:" in err
    assert not (tmp_path / "bad" / "manifest.json").exists()


def test_no_truth_and_no_annotations_is_said_and_gaps_are_warned(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    session = make_session(visitors=1, seed=9)
    session.drop = {100, 101, 102, 400}
    mcap = recorded(session, tmp_path / "plain.mcap", truth=False, contact=False)
    code, out, err = export(capsys, mcap, tmp_path / "out")
    assert code == 0, err
    assert "contact from pressure" in out
    assert "no annotations" in out and "only hold" in out
    assert "4 chest samples missing" in err
    recs = read_recordings(tmp_path / "out").recordings
    assert len(recs) == 1 and recs[0].user_id == "U01" and recs[0].intervals == ()
    marks = (tmp_path / "out" / "U01" / "H01.annotations.csv").read_text().splitlines()
    assert marks[0] == "start_s,end_s,label" and len(marks) == 2 and marks[1].endswith(",hug")
    assert not (tmp_path / "out" / "U01" / "H01.truth.csv").exists()


def test_bad_recordings_are_refused_naming_the_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    text = tmp_path / "notes.mcap"
    text.write_text("not a recording\n")
    code, _, err = export(capsys, text, tmp_path / "out")
    assert code == 2 and f"{text}: not an MCAP file" in err
    code, _, err = export(capsys, tmp_path / "missing.mcap", tmp_path / "out")
    assert code == 2 and "no such file" in err
    empty = write_mcap(
        tmp_path / "empty.mcap",
        iter([(KEYS.sim_truth, SimTruth(seq=1, t=T0, label="visitor", fields={"visitor": 0}))]),
    )
    code, _, err = export(capsys, empty, tmp_path / "out")
    assert code == 2 and f"{empty}: no chest samples" in err
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "x").write_text("")
    code, _, err = export(capsys, empty, tmp_path / "full")
    assert code == 2 and "not empty" in err


def test_spans_merge_across_a_regrip_and_margins_stop_half_way() -> None:
    spans = corpus_export.merge(
        [corpus_export.Span(10, 20), corpus_export.Span(20.5, 30), corpus_export.Span(33, 40)]
    )
    assert spans == [corpus_export.Span(10, 30), corpus_export.Span(33, 40)]
    wins = corpus_export.windows(spans, 2.0)
    assert wins == [corpus_export.Span(8, 31.5), corpus_export.Span(31.5, 42)]


def test_the_truths_hug_numbers_keep_a_regrip_inside_one_hug() -> None:
    touch = corpus_export.Touch
    line = corpus_export.timeline(
        [
            touch(0.0, "idle", False, 0, 0),
            touch(1.0, "hold", True, 1, 1),
            touch(3.0, "rub", True, 1, 1),
            touch(4.0, "squeeze-rub", True, 1, 1),
            touch(4.5, "rub", True, 1, 1),
            touch(5.0, "regrip", False, 1, 1),
            touch(5.5, "squeeze", True, 1, 1),
            touch(5.5, "squeeze", True, 1, 1),  # a refresh of the same state
            touch(7.0, "shift", True, 1, 1),
            touch(10.0, "idle", False, 1, 1),
            touch(21.0, "hold", True, 2, 2),
        ]
    )
    assert len(line) == 10
    spans = corpus_export.spans_from_touch(line, end=30.0)
    assert spans == [corpus_export.Span(1.0, 10.0), corpus_export.Span(21.0, 30.0)]
    marks = corpus_export.marks_from_touch(line, end=30.0)
    assert [(m.start, m.end, m.label) for m in marks] == [
        (3.0, 4.0, "rub"),
        (4.0, 4.5, "squeeze-rub"),
        (4.5, 5.0, "rub"),
        (5.5, 7.0, "squeeze"),
    ]
