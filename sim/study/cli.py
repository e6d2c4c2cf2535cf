"""``huggiebot study``: the paper's two studies in simulation, seeded and faster than real time.

huggiebot study elicitation [--users 32] [--seed 0] [-o OUT] [--model FILE]
huggiebot study validation  [--users 16] [--seed 0] [-o OUT] [--model FILE]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

from common.config import Source
from sim.default_model import DEFAULT_MODEL, ensure_model, model_problem


def configure(parser: argparse.ArgumentParser) -> None:
    parser.description = (
        "Run the paper's studies against the robot in lockstep: the services' own cores "
        "(perception, behavior, the arm controller, vision's tracker) with the MuJoCo arms and "
        "the touch model's people on one simulated clock, no bus. Seeded: the same seed and "
        "model give the same results. 'elicitation' is the v2.0 Wizard-of-Oz study recorded "
        "as a training corpus; 'validation' the v3.0 study with its report (docs/study.md)."
    )
    sub = parser.add_subparsers(dest="action", metavar="STUDY", required=True)
    eli = sub.add_parser(
        "elicitation",
        help="the Wizard-of-Oz study (16 hugs a user), written as a corpus for 'train'",
        description="Each user does 4 instructed actions x 4 robot responses in balanced "
        "Latin-square order; a scripted operator sends the response shortly after each "
        "instructed gesture starts. OUT is a corpus (docs/corpus-format.md): "
        "'huggiebot train OUT' trains on it.",
    )
    eli.add_argument(
        "--users", type=int, default=32, help="simulated users, 16 hugs each (default 32)"
    )
    eli.add_argument(
        "-o",
        "--out",
        type=Path,
        default=Path("out/elicitation"),
        help="the corpus folder to write (default out/elicitation)",
    )
    val = sub.add_parser(
        "validation",
        help="the autonomous robot's three-phase study, with its report",
        description="Phase 1 natural hugs, phase 2 one instructed gesture a hug (Latin "
        "square), phase 3 natural hugs; OUT gets report.md, report.json and the figures.",
    )
    val.add_argument(
        "--users", type=int, default=16, help="simulated participants (default 16, the paper's)"
    )
    val.add_argument(
        "-o",
        "--out",
        type=Path,
        default=Path("out/validation"),
        help="the report's folder: report.md, report.json, figures (default out/validation)",
    )
    for p in (eli, val):
        p.add_argument(
            "--seed", type=int, default=0, help="seed of the people and the draws (default 0)"
        )
        p.add_argument(
            "--model",
            type=Path,
            default=DEFAULT_MODEL,
            help=f"gesture model file (default {DEFAULT_MODEL}; trained first if missing)",
        )


def _bar(total: int) -> Any:
    from tqdm import tqdm

    return tqdm(
        total=total, desc="hugs", unit="hug", file=sys.stderr, disable=not sys.stderr.isatty()
    )


def run(args: argparse.Namespace, source: Source) -> int:
    del source  # the studies take no settings beyond their options
    if args.users < 1:
        print("huggiebot study: --users must be at least 1", file=sys.stderr)
        return 2
    if args.model == DEFAULT_MODEL:
        ensure_model(args.model)
    elif not args.model.exists():
        print(f"huggiebot study: no model file {args.model}", file=sys.stderr)
        return 2
    problem = model_problem(args.model)
    if problem is not None:
        print(f"huggiebot study: {args.model}: {problem}", file=sys.stderr)
        return 2
    from services.perception.classify import load_classifier

    classifier = load_classifier(str(args.model))
    if args.action == "elicitation":
        return _elicitation(args, classifier)
    return _validation(args, classifier)


def _elicitation(args: argparse.Namespace, classifier: Any) -> int:
    from sim.study.elicitation import HUGS, run_elicitation

    bar = _bar(args.users * HUGS)
    started = time.monotonic()
    users = run_elicitation(args.users, args.seed, classifier, args.out, lambda _h: bar.update())
    bar.close()
    wall = time.monotonic() - started
    hugs = sum(u.hugs for u in users)
    written = sum(u.written for u in users)
    refused = sum(u.answers.get("refused", 0) for u in users)
    done = sum(u.answers.get("carried out", 0) for u in users)
    sim_s = sum(u.sim_s for u in users)
    for u in users:
        for note in u.notes:
            print(f"note: {note}", file=sys.stderr)
    print(
        f"Elicitation study, {args.users} simulated users, seed {args.seed}: {hugs} hugs "
        f"played, {written} written as a corpus to {args.out / 'manifest.json'}. The scripted "
        f"operator's requests: {done} carried out, {refused} refused by the behavior (a gesture "
        f"still running, the baseline not yet taken, or the hands off). {sim_s:.0f} s of "
        f"message time in {wall:.0f} s ({sim_s / max(wall, 1e-9):.1f}x real time). Train on "
        f"it with 'huggiebot train {args.out}'."
    )
    return 0 if written else 1


def _validation(args: argparse.Namespace, classifier: Any) -> int:
    from sim.study.report import write_report
    from sim.study.validation import plan_size, run_validation, summarize

    bar = _bar(plan_size(args.users, args.seed))
    started = time.monotonic()
    result = run_validation(
        args.users, args.seed, classifier, args.model.name, lambda _h: bar.update()
    )
    bar.close()
    wall = time.monotonic() - started
    summary = summarize(result)
    paths = write_report(summary, args.out)
    print(paragraph(summary, wall))
    for path in paths:
        print(path)
    return 0


def paragraph(s: dict[str, Any], wall_s: float) -> str:
    """The console's one-paragraph summary."""
    a, p, r = s["accuracy"], s["phases"], s["releases"]
    lenient, strict = a["lenient"], a["strict"]
    reasons = ", ".join(f"{k} {v}" for k, v in sorted(r["reasons"].items(), key=lambda x: -x[1]))
    onsets = ", ".join(
        f"{g} {o['onset_to_arms_s']['median']:.2f}/{o['onset_to_arms_s']['p90']:.2f} s"
        for g, o in s["onsets"].items()
        if o["onset_to_arms_s"]["n"]
    )

    def mean(x: dict[str, Any]) -> str:
        return "–" if x["mean"] is None else f"{x['mean']:.1f}"

    return (
        f"Validation study, {s['users']} simulated users, seed {s['seed']}, {s['hugs']} hugs: "
        f"phase-2 detection accuracy lenient (the paper's measure) {mean(lenient)} ± "
        f"{(lenient['sd'] or 0):.1f} % (paper 85.9 ± 12.5 %; always-hold scores 100 % on it), "
        f"strict balanced {mean(strict)} ± {(strict['sd'] or 0):.1f} %. Hug length phase 1 "
        f"{mean(p['1']['duration_s'])} s, phase 3 {mean(p['3']['duration_s'])} s (paper 22.7, "
        f"25.3 s); true gestures per hug {mean(p['1']['true_gestures_per_hug'])} → "
        f"{mean(p['3']['true_gestures_per_hug'])} (paper 1.41 → 4.03). Releases: {reasons}; "
        f"wish → free median {r['all_wish_to_free_s']['median'] or 0:.2f} s, p90 "
        f"{r['all_wish_to_free_s']['p90'] or 0:.2f} s. Onset → arms answer median/p90: "
        f"{onsets or '–'}. {s['simulated_s']:.0f} s of message time in {wall_s:.0f} s "
        f"({s['simulated_s'] / max(wall_s, 1e-9):.1f}x real time)."
    )
