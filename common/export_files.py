"""The files of an exported corpus (docs/corpus-format.md) as text, from a ``corpus_export``
plan, without any I/O: each hug's samples, annotations and truth, and the manifest."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from common.corpus_export import Hug, Mark, Plan, Samples, Touch, segments

FORMAT = "huggiebot-touch-corpus"
FORMAT_VERSION = 1
LABELS = ("none", "hold", "rub", "pat", "squeeze", "squeeze-rub", "squeeze-pat")
TRUTH_LABEL = {"idle": "none", "shift": "hold", "regrip": "hold"}  # else the action itself
SAMPLES_HEADER = "t_s,pressure_pa,mic,truth,contact"
ANNOTATIONS_HEADER = "start_s,end_s,label"
TRUTH_HEADER = "start_s,end_s,action"


def _ms(x: float) -> str:
    return repr(round(x, 3) + 0.0)  # + 0.0: never "-0.0"


def samples_csv(hug: Hug, samples: Samples, line: Sequence[Touch]) -> str:
    """The hug's rows; truth and contact from the touch truth, else no truth and contact from
    the hug's contact span."""
    t = samples.t[hug.first : hug.stop]
    t0 = float(t[0])
    since = np.array([x.since for x in line])
    which = np.searchsorted(since, t, side="right") - 1 if line else np.full(len(t), -1)
    rows = [SAMPLES_HEADER]
    for k, ts in enumerate(t.tolist()):
        i = hug.first + k
        touch = line[int(which[k])] if which[k] >= 0 else None
        if line:
            action = touch.action if touch else "idle"
            truth, on = TRUTH_LABEL.get(action, action), bool(touch and touch.contact)
        else:
            truth, on = "", hug.contact.start <= ts <= hug.contact.end
        pressure, mic = float(samples.pressure_pa[i]), int(samples.mic[i])
        rows.append(f"{_ms(ts - t0)},{pressure!r},{mic},{truth},{int(on)}")
    return "\n".join(rows) + "\n"


def annotations_csv(hug: Hug, samples: Samples) -> str:
    t0 = float(samples.t[hug.first])
    marks = [Mark(hug.contact.start, hug.contact.end, "hug"), *hug.gestures]
    rows = [f"{_ms(m.start - t0)},{_ms(m.end - t0)},{m.label}" for m in marks]
    return "\n".join([ANNOTATIONS_HEADER, *rows]) + "\n"


def truth_csv(hug: Hug, samples: Samples, line: Sequence[Touch]) -> str:
    """The truth's segments over the hug, contiguous from 0 to its last sample (idle before
    the truth's first message)."""
    t0, t1 = float(samples.t[hug.first]), float(samples.t[hug.stop - 1])
    if not line or line[0].since > t0:
        line = [Touch(t0, "idle", False, 0, 0), *line]
    parts: list[Mark] = []
    for start, stop, touch in segments(line, t1):
        lo, hi = max(start, t0), min(stop, t1)
        if hi <= lo:
            continue
        if parts and parts[-1].label == touch.action:  # idle from one hug into the next
            parts[-1] = Mark(parts[-1].start, hi, touch.action)
        else:
            parts.append(Mark(lo, hi, touch.action))
    rows = [f"{_ms(m.start - t0)},{_ms(m.end - t0)},{m.label}" for m in parts]
    return "\n".join([TRUTH_HEADER, *rows]) + "\n"


def manifest(
    plan_: Plan,
    samples: Samples,
    has_truth: bool,
    source: dict[str, Any],
    versions: dict[str, str],
) -> dict[str, Any]:
    """manifest.json: the corpus header, where it came from, its participants and hugs."""
    rate = 1.0 / float(np.median(np.diff(samples.t))) if len(samples) > 1 else 0.0
    users = sorted({h.user_id for h in plan_.hugs})
    visitor = {h.user_id: h.visitor for h in plan_.hugs}
    return {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "generator": {"package": "common.tools.export", **versions},
        "source": {
            **source,
            "contact": plan_.contact_source,
            "annotations": plan_.annotation_source,
        },
        "sample_rate_hz": round(rate, 2),
        "labels": list(LABELS),
        "participants": [{"user_id": u, "visitor": visitor[u]} for u in users],
        "hugs": [_entry(h, samples, has_truth) for h in plan_.hugs],
    }


def _entry(hug: Hug, samples: Samples, has_truth: bool) -> dict[str, Any]:
    t0, t1 = float(samples.t[hug.first]), float(samples.t[hug.stop - 1])
    paths = {"samples": f"{hug.stem}.samples.csv", "annotations": f"{hug.stem}.annotations.csv"}
    if has_truth:
        paths["truth"] = f"{hug.stem}.truth.csv"
    return {
        "hug_id": hug.hug_id,
        "user_id": hug.user_id,
        "index": hug.index,
        "instructed_action": "free",
        "robot_response": "live",
        "n_samples": hug.stop - hug.first,
        "duration_s": round(t1 - t0, 3),
        "start_unix": round(t0, 3),
        "missing_samples": hug.missing,
        **paths,
    }


def summary(plan_: Plan, samples: Samples) -> dict[str, Any]:
    """What was written, for the report: counts, and gesture intervals and seconds per label."""
    per_label: dict[str, list[float]] = {}
    for hug in plan_.hugs:
        for m in hug.gestures:
            per_label.setdefault(m.label, []).append(m.end - m.start)
    return {
        "hugs": len(plan_.hugs),
        "users": len({h.user_id for h in plan_.hugs}),
        "samples": sum(h.stop - h.first for h in plan_.hugs),
        "recording_samples": len(samples),
        "gestures": {k: (len(v), round(sum(v), 1)) for k, v in sorted(per_label.items())},
        "missing": sum(g.missing for g in plan_.gaps),
        "gaps": sum(1 for g in plan_.gaps if g.missing),
        "largest_gap": max(plan_.gaps, key=lambda g: g.missing, default=None),
        "restarts": sum(1 for g in plan_.gaps if g.missing == 0),
    }
