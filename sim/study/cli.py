"""``huggiebot study``: the paper's two studies in simulation, seeded and faster than real time.

huggiebot study elicitation [--users 32] [--seed 0] [-o OUT] [--model FILE]
huggiebot study validation  [--users 16] [--seed 0] [-o OUT] [--model FILE]
huggiebot study scenarios   [FILE|FOLDER] [--seed 0] [--paper-mode] [--summary FILE] [--model FILE]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

from common.config import Source
from sim.default_model import DEFAULT_MODEL, ensure_model, model_problem
from sim.scenario import ScenarioError, load_all


def configure(parser: argparse.ArgumentParser) -> None:
    parser.description = (
        "Run the paper's studies against the robot in lockstep: the services' own cores "
        "(perception, behavior, the arm controller, vision's tracker) with the MuJoCo arms and "
        "the touch model's people on one simulated clock, no bus. Seeded: the same seed and "
        "model give the same results. 'elicitation' is the v2.0 Wizard-of-Oz study recorded "
        "as a training corpus; 'validation' the v3.0 study with its report (docs/study.md); "
        "'scenarios' the scenario files of 'huggiebot sim --scenario' (docs/scenarios.md)."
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
    sce = sub.add_parser(
        "scenarios",
        help="scenario files in lockstep, each expectation checked as 'sim --scenario' does",
        description="Play scenario files (docs/scenarios.md) one after another against the "
        "robot in lockstep, with vision's whole core on rendered depth frames: the world's own "
        "story, the live run's checks, each verdict told as it is known (expected, got), then "
        "the end summary. Exit status 1 when an expectation failed, as 'huggiebot sim "
        "--scenario'. No bus and no start-up, so no bus latency either: the live run is the "
        "end-to-end test.",
    )
    sce.add_argument(
        "path",
        nargs="?",
        type=Path,
        default=Path("scenarios"),
        metavar="FILE|FOLDER",
        help="a scenario file, or a folder: each *.toml in name order (default scenarios)",
    )
    sce.add_argument(
        "--paper-mode",
        action="store_true",
        help="v3.0's rules in vision and behavior (HUGGIEBOT_*_PAPER_MODE), for comparison",
    )
    sce.add_argument(
        "--summary",
        type=Path,
        metavar="FILE",
        help="write the end summary with every verdict as JSON, as the live summary.json",
    )
    people = "the people and the draws"
    robot = "the robot's draws: its responses, the camera's and the chest's noise"
    for p, seeded in ((eli, people), (val, people), (sce, robot)):
        p.add_argument("--seed", type=int, default=0, help=f"seed of {seeded} (default 0)")
        p.add_argument(
            "--model",
            type=Path,
            default=DEFAULT_MODEL,
            help=f"gesture model file (default {DEFAULT_MODEL}; trained first if missing)",
        )


def _bar(total: int, unit: str = "hug") -> Any:
    from tqdm import tqdm

    return tqdm(
        total=total, desc=f"{unit}s", unit=unit, file=sys.stderr, disable=not sys.stderr.isatty()
    )


def run(args: argparse.Namespace, source: Source) -> int:
    del source  # the studies take no settings beyond their options
    if args.action == "scenarios":
        return _scenarios(args)
    if args.users < 1:
        print("huggiebot study: --users must be at least 1", file=sys.stderr)
        return 2
    classifier = _classifier(args.model)
    if classifier is None:
        return 2
    if args.action == "elicitation":
        return _elicitation(args, classifier)
    return _validation(args, classifier)


def _classifier(model: Path) -> Any:
    """The gesture model's classifier, None (told) when it cannot be used."""
    if model == DEFAULT_MODEL:
        ensure_model(model)
    elif not model.exists():
        print(f"huggiebot study: no model file {model}", file=sys.stderr)
        return None
    problem = model_problem(model)
    if problem is not None:
        print(f"huggiebot study: {model}: {problem}", file=sys.stderr)
        return None
    from services.perception.classify import load_classifier

    return load_classifier(str(model))


def _scenarios(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from sim.narration import summary_lines
    from sim.scenario.outcome import Verdict, tally
    from sim.study.scenarios import play

    try:
        specs = load_all(args.path)
    except ScenarioError as exc:
        print(f"huggiebot study: {exc}", file=sys.stderr)
        return 2
    classifier = _classifier(args.model)
    if classifier is None:
        return 2
    bar = _bar(len(specs), "scenario")

    def told(verdict: Verdict) -> None:
        for line in verdict.lines():
            tqdm.write(line, file=sys.stdout)
        bar.update()

    started = time.monotonic()
    done = play(specs, classifier, seed=args.seed, paper_mode=args.paper_mode, on_verdict=told)
    bar.close()
    wall = time.monotonic() - started
    summary = {**done.summary, "scenarios": [v.to_dict() for v in done.verdicts]}
    if args.summary is not None:
        args.summary.write_text(json.dumps(summary, indent=2) + "\n")
    for line in summary_lines(summary):
        print(line)
    rules = "v3.0's rules (paper mode)" if args.paper_mode else "these rules"
    print(
        f"{tally(done.verdicts)}; in lockstep with {rules}, seed {args.seed}: "
        f"{done.simulated_s:.0f} s of message time in {wall:.0f} s "
        f"({done.simulated_s / max(wall, 1e-9):.1f}x real time)"
    )
    return 0 if done.passed else 1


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
