"""``huggiebot synth``: simulated chest data sets and their pictures.

huggiebot synth corpus OUT [--users 32] [--hugs 16] [--seed 0] [--population NAME]
                           [--overlap 0.3 ...]
huggiebot synth populations
huggiebot synth plot [CORPUS] [--out docs/figures] [--users P08 P13]
huggiebot synth model [OUT] [--force]
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path
from typing import Any

from common.config import Source
from sim.default_model import DEFAULT_MODEL, ensure_model
from sim.touch.person import NoiseTiming, Variability


def configure(parser: argparse.ArgumentParser) -> None:
    parser.description = (
        "Make a labelled corpus shaped like the paper's elicitation study (32 users x 16 hugs: "
        "4 instructed actions x 4 robot responses in balanced Latin-square order), "
        "deterministic from a seed, in the format of docs/corpus-format.md; or draw figures "
        "like the paper's P8/P13 plots."
    )
    sub = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    corpus = sub.add_parser("corpus", help="generate a labelled corpus")
    corpus.add_argument("out", type=Path, help="output directory (manifest.json inside)")
    corpus.add_argument("--users", type=int, default=32)
    corpus.add_argument("--hugs", type=int, default=16, help="hugs per user (16 in the paper)")
    corpus.add_argument("--seed", type=int, default=0)
    corpus.add_argument(
        "--population",
        default=None,
        metavar="NAME",
        help="start from a named population's knobs (huggiebot synth populations); "
        "knob options override its values",
    )
    knobs = corpus.add_argument_group("variability knobs (docs/touch-model.md)")
    for f in dataclasses.fields(Variability):
        timing = f.name == "noise_timing"
        knobs.add_argument(
            f"--{f.name.replace('_', '-')}",
            dest=f"knob_{f.name}",
            type=str if timing else float,
            choices=[t.value for t in NoiseTiming] if timing else None,
            help=f"default {f.default}",
        )
    sub.add_parser("populations", help="list the named populations and their knobs")
    cal = sub.add_parser(
        "calibrate",
        help="sweep the difficulty knobs: the paper's pipeline accuracy at each setting",
        description="Generate the 32 x 16 corpus at each overlap setting and run the paper's "
        "pipeline (W=50 O=37 T=0.75, random split) and the user-independent one on it. "
        "Calibrates the simulator to the paper's 88 %; says nothing about real people.",
    )
    cal.add_argument(
        "--points",
        nargs="*",
        default=None,
        metavar="O:N:J",
        help="settings as overlap:label_noise:annotation_jitter_s (default: the table of "
        "docs/perception.md)",
    )
    cal.add_argument("--seed", type=int, default=0)
    plot = sub.add_parser("plot", help="figures of pressure and mic for the four gestures")
    plot.add_argument("corpus", nargs="?", type=Path, help="corpus (default: generate seed 0)")
    plot.add_argument("--out", type=Path, default=Path("docs/figures"))
    plot.add_argument("--users", nargs="*", default=None, help="user ids (default P08 P13)")
    model = sub.add_parser(
        "model",
        help="the default gesture model, trained on a simulated corpus (what sim uses)",
        description="Train the gesture model 'huggiebot sim' uses when it has none: the paper's "
        "pipeline (W=50 O=37 T=0.75, 60 trees) on a simulated corpus of 16 users x 16 hugs, "
        "seed 0, about a minute. An existing file is kept unless --force. A stand-in for "
        "simulation and replays: a robot should run a model trained on its own torso's data "
        "(huggiebot train).",
    )
    model.add_argument("out", nargs="?", type=Path, default=DEFAULT_MODEL, help="model file")
    model.add_argument("--force", action="store_true", help="train again over an existing file")


def _progress(total: int) -> Any:
    from tqdm import tqdm

    return tqdm(
        total=total, desc="hugs", unit="hug", file=sys.stderr, disable=not sys.stderr.isatty()
    )


def run(args: argparse.Namespace, source: Source) -> int:
    if args.action == "calibrate":
        from sim.calibrate import DEFAULT_POINTS, Knobs, run_sweep

        try:
            points = [Knobs.parse(p) for p in args.points] if args.points else DEFAULT_POINTS
        except ValueError as exc:
            print(f"huggiebot synth calibrate: {exc}", file=sys.stderr)
            return 2
        return run_sweep(points, args.seed)
    if args.action == "model":
        if not ensure_model(args.out, force=args.force):
            print(f"{args.out}: a model is there already (kept; --force trains again)")
        return 0
    if args.action == "plot":
        from sim.touch.plot import DEFAULT_USERS, plot_corpus_figures

        users = args.users or list(DEFAULT_USERS)
        for path in plot_corpus_figures(args.corpus, args.out, users):
            print(path)
        return 0
    if args.action == "populations":
        print(populations_text())
        return 0
    from sim.touch.corpus import write_corpus

    try:
        variability = _variability(args)
    except ValueError as exc:
        print(f"huggiebot synth corpus: {exc}", file=sys.stderr)
        return 2
    if args.users < 1 or args.hugs < 1:
        print("huggiebot synth corpus: --users and --hugs must be at least 1", file=sys.stderr)
        return 2
    bar = _progress(args.users * args.hugs)
    started = time.monotonic()
    root = write_corpus(
        args.out,
        users=args.users,
        hugs=args.hugs,
        seed=args.seed,
        variability=variability,
        progress=lambda done, _total: bar.update(done - bar.n),
        population=args.population,
    )
    bar.close()
    print(
        f"{args.users * args.hugs} hugs of {args.users} users in "
        f"{time.monotonic() - started:.1f} s → {root / 'manifest.json'}"
    )
    return 0


def _variability(args: argparse.Namespace) -> Variability:
    """The population's knobs (default: Variability()), then the options given."""
    from sim.touch.populations import population

    base = population(args.population) if args.population is not None else Variability()
    knobs = {
        f.name: getattr(args, f"knob_{f.name}")
        for f in dataclasses.fields(Variability)
        if getattr(args, f"knob_{f.name}") is not None
    }
    return dataclasses.replace(base, **knobs)


def populations_text() -> str:
    """One paragraph per population: name, description, the knobs it changes."""
    from sim.touch.populations import POPULATIONS

    default = Variability().to_dict()
    blocks = []
    for name, (description, variability) in POPULATIONS.items():
        changed = {k: v for k, v in variability.to_dict().items() if v != default[k]}
        knobs = " ".join(f"--{k.replace('_', '-')} {v}" for k, v in changed.items())
        blocks.append(f"{name}: {description}\n    {knobs or '(the defaults)'}")
    return "\n".join(blocks)
