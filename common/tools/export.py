"""``huggiebot export FILE.mcap OUT/``: a recording's chest data as a training corpus.

Reads chest/sample, perception/contact and sim/truth from the recording, cuts the hugs
(``common.corpus_export``), and writes the corpus format of docs/corpus-format.md
(``common.export_files``), which ``huggiebot train --base CORPUS --add OUT`` takes as a new
torso's recordings.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from common.config import Source
from common.corpus_export import (
    MARGIN_S,
    ExportError,
    Inputs,
    Mark,
    Plan,
    Samples,
    Touch,
    check_user,
    parse_annotations,
    plan,
    timeline,
)
from common.export_files import annotations_csv, manifest, samples_csv, summary, truth_csv
from common.keys import InvalidKeyError, robot_of
from common.messages import ChestSample, ContactEvent, SimTruth
from common.recording import NS, Record, RecordingError, read_records

MCAP_MAGIC = b"\x89MCAP0\r\n"
WANTED = ("/chest/sample", "/perception/contact", "/sim/truth")
PROGRESS_S = 2.0


def configure(parser: argparse.ArgumentParser) -> None:
    parser.description = (
        "Write a recording's chest data as a training corpus (docs/corpus-format.md) for "
        "'huggiebot train --base CORPUS --add OUT'. Hugs are cut by contact (perception's "
        "events, else the simulator's touch truth, else perception's pressure rule); gestures "
        "come from the simulator's truth, or --annotations, or nowhere (then only hold)."
    )
    parser.add_argument("recording", type=Path, help="an MCAP file from 'huggiebot record'")
    parser.add_argument("out", type=Path, help="the corpus directory to write")
    parser.add_argument(
        "--annotations",
        type=Path,
        help="gesture intervals: CSV with a header start_s,end_s,label (seconds from the "
        "recording's start, as 'huggiebot record info' shows it) or start_unix,end_unix,label",
    )
    parser.add_argument(
        "--user",
        help="one user id for every hug (default: V01, V02... per simulated visitor, else U01)",
    )
    parser.add_argument(
        "--margin",
        type=float,
        default=MARGIN_S,
        help="seconds of untouched samples kept before and after each hug",
    )
    parser.add_argument(
        "--force", action="store_true", help="write into OUT even if it is not empty"
    )


def run(args: argparse.Namespace, source: Source) -> int:
    try:
        return _export(args)
    except (ExportError, RecordingError) as exc:
        print(f"huggiebot export: {exc}", file=sys.stderr)
        return 2


@dataclass
class _Reading:
    """What one robot's keys in the recording hold."""

    samples: list[tuple[float, int, float, int]] = field(default_factory=list)
    edges: list[tuple[float, bool]] = field(default_factory=list)
    touches: list[Touch] = field(default_factory=list)
    visitors: list[tuple[float, int]] = field(default_factory=list)


def _export(args: argparse.Namespace) -> int:
    path: Path = args.recording
    _check_mcap(path)
    user = check_user(args.user) if args.user else None
    if not args.margin >= 0:
        raise ExportError(f"--margin {args.margin}: give seconds, 0 or more")
    _check_out(args.out, args.force)
    robot, reading, start_s = _read(path, getattr(args, "robot", None))
    if not reading.samples:
        raise ExportError(f"{path}: no chest samples (chest/sample) for robot {robot!r}")
    marks = _annotations(args.annotations, start_s) if args.annotations else None
    inputs = Inputs(Samples.of(reading.samples), reading.edges, reading.touches, reading.visitors)
    result = plan(inputs, marks, user, args.margin)
    if not result.hugs:
        raise ExportError(f"{path}: no hug found in {len(inputs.samples)} chest samples")
    origin = {"recording": str(path), "robot": robot, "annotations_file": _name(args)}
    _write(args.out, result, inputs, origin)
    _report(args.out, result, inputs, path, start_s)
    return 0


def _name(args: argparse.Namespace) -> str | None:
    return str(args.annotations) if args.annotations else None


def _check_mcap(path: Path) -> None:
    try:
        with open(path, "rb") as stream:
            head = stream.read(len(MCAP_MAGIC))
    except FileNotFoundError:
        raise ExportError(f"{path}: no such file") from None
    except OSError as exc:
        raise ExportError(f"{path}: {exc.strerror or exc}") from None
    if head != MCAP_MAGIC:
        raise ExportError(f"{path}: not an MCAP file (it does not start with the MCAP magic)")


def _check_out(out: Path, force: bool) -> None:
    if out.exists() and not out.is_dir():
        raise ExportError(f"{out}: exists and is not a directory")
    if out.is_dir() and any(out.iterdir()) and not force:
        raise ExportError(f"{out}: not empty (--force writes into it anyway)")


def _read(path: Path, robot: str | None) -> tuple[str, _Reading, float]:
    """One robot's records (the only one, or ``robot``) and the recording's start (s)."""
    by_robot: dict[str, _Reading] = {}
    first_ns: int | None = None
    last_note = time.monotonic()
    records = read_records(path, keep=lambda key: key.endswith(WANTED), note=_note)
    for count, record in enumerate(records, 1):
        first_ns = record.log_ns if first_ns is None else min(first_ns, record.log_ns)
        _take(by_robot, record)
        if time.monotonic() - last_note >= PROGRESS_S:
            last_note = time.monotonic()
            print(f"reading {path}: {count} records", file=sys.stderr, flush=True)
    start_ns = _start_ns(path)
    return (*_choose(path, by_robot, robot), (start_ns or first_ns or 0) / NS)


def _start_ns(path: Path) -> int | None:
    """The first message's log time from the summary ('huggiebot record info' start); None
    for a file without one (a killed recorder's): then the first record read stands in."""
    from mcap.exceptions import McapError
    from mcap.reader import make_reader

    try:
        with open(path, "rb") as stream:
            summary = make_reader(stream).get_summary()
    except (McapError, OSError, ValueError, EOFError):
        return None
    if summary is None or summary.statistics is None:
        return None
    return int(summary.statistics.message_start_time)


def _note(text: str) -> None:
    print(f"huggiebot export: {text}", file=sys.stderr)


def _choose(path: Path, by_robot: dict[str, _Reading], robot: str | None) -> tuple[str, _Reading]:
    with_samples = sorted(r for r, got in by_robot.items() if got.samples)
    if robot is not None:
        return robot, by_robot.get(robot, _Reading())
    if len(with_samples) > 1:
        raise ExportError(
            f"{path}: chest samples of several robots ({', '.join(with_samples)}): choose one "
            "with --robot"
        )
    name = with_samples[0] if with_samples else "huggie"
    return name, by_robot.get(name, _Reading())


def _take(by_robot: dict[str, _Reading], record: Record) -> None:
    try:
        got = by_robot.setdefault(robot_of(record.key), _Reading())
    except InvalidKeyError:
        return
    msg = record.message()
    if isinstance(msg, ChestSample):
        got.samples.append((msg.t, msg.seq, msg.pressure_pa, msg.mic))
    elif isinstance(msg, ContactEvent):
        got.edges.append((msg.t, msg.on))
    elif isinstance(msg, SimTruth):
        _take_truth(got, msg)


def _take_truth(got: _Reading, msg: SimTruth) -> None:
    f = msg.fields
    if msg.label == "visitor" and isinstance(f.get("visitor"), int):
        got.visitors.append((msg.t, int(f["visitor"] or 0)))
    elif msg.label == "touch" and isinstance(f.get("action"), str):
        since = f.get("since")
        got.touches.append(
            Touch(
                since=float(since) if isinstance(since, int | float) else msg.t,
                action=str(f["action"]),
                contact=bool(f.get("contact")),
                visitor=int(f.get("visitor") or 0),
                hug=int(f.get("hug") or 0),
            )
        )


def _annotations(path: Path, start_s: float) -> list[Mark]:
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise ExportError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ExportError(f"{path}: cannot be read: {exc}") from None
    return parse_annotations(text, str(path), start_s)


def _versions() -> dict[str, str]:
    from importlib.metadata import PackageNotFoundError, version

    try:
        ours = version("huggiebot")
    except PackageNotFoundError:
        ours = "unknown"
    return {"huggiebot": ours, "python": platform.python_version(), "numpy": np.__version__}


def _write(out: Path, result: Plan, inputs: Inputs, origin: dict[str, Any]) -> None:
    """Every hug's files, then the manifest (a directory without one is no corpus)."""
    line = timeline(inputs.touches)
    samples = inputs.samples
    last_note = time.monotonic()
    for n, hug in enumerate(result.hugs, 1):
        (out / hug.user_id).mkdir(parents=True, exist_ok=True)
        stem = out / hug.stem
        Path(f"{stem}.samples.csv").write_text(samples_csv(hug, samples, line))
        Path(f"{stem}.annotations.csv").write_text(annotations_csv(hug, samples))
        if line:
            Path(f"{stem}.truth.csv").write_text(truth_csv(hug, samples, line))
        if time.monotonic() - last_note >= PROGRESS_S:
            last_note = time.monotonic()
            print(f"writing {out}: {n} of {len(result.hugs)} hugs", file=sys.stderr, flush=True)
    doc = manifest(result, samples, bool(line), origin, _versions())
    (out / "manifest.json").write_text(json.dumps(doc, indent=1) + "\n")


def _count(n: int, thing: str) -> str:
    return f"{n} {thing}{'' if n == 1 else 's'}"


def _report(out: Path, result: Plan, inputs: Inputs, path: Path, start_s: float) -> None:
    s = summary(result, inputs.samples)
    print(
        f"{out}: {_count(s['hugs'], 'hug')} of {_count(s['users'], 'user')}, {s['samples']} of "
        f"the recording's {s['recording_samples']} chest samples; contact from "
        f"{result.contact_source}"
    )
    if result.annotation_source == "none":
        print(
            "no annotations: the recording has no simulator truth and no --annotations file was "
            "given, so the hugs carry only their 'hug' mark and a training on them learns only "
            "hold (give --annotations A.csv to mark the gestures)"
        )
    else:
        where = "the simulator's truth" if result.annotation_source == "truth" else "the file"
        gestures = ", ".join(f"{k} {n} ({secs} s)" for k, (n, secs) in s["gestures"].items())
        print(f"gestures from {where}: {gestures or 'none in any hug (all hold)'}")
    if s["missing"] or s["restarts"]:
        big = s["largest_gap"]
        print(
            f"warning: {path}: {s['missing']} chest samples missing in {s['gaps']} gap(s) "
            f"(sequence numbers jumped; the largest, {big.missing} samples, "
            f"{big.t - start_s:.1f} s into the recording), {s['restarts']} restart(s) of "
            "the numbering",
            file=sys.stderr,
        )
    for note in result.notes:
        print(f"warning: {note}", file=sys.stderr)
