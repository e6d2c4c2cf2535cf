"""The consent sweep: visitors of every height, angle and speed, with passers-by, our rules
against v3.0's, on the same cases in the same run (the table in docs/vision.md).

    scripts/uv run --all-extras python -m benchmarks.scenario_sweep [--cases 48] [--jobs 2]

Each case (sim/study/approach.py) renders the simulated depth camera for everyone in the room,
runs the whole vision core, behavior's rules and the arms in MuJoCo on one simulated clock:
a visitor 1.35-2.00 m tall walks in to 2.5 m at 0-30 degrees off the camera's axis, is
invited, and walks up at 0.2-1.5 m/s while 0-2 passers-by cross sideways (one just in front of
them as they are asked, one across their way in); one case in five declines instead (a 0.2 m
step and stop, or walking away), where the right answer is never to embrace.

Figures per rule set:
- hugged correctly: of the visitors who walked up, the share embraced as themselves (vision
  attended them when the embrace was sent), with the arms closed on them, at their height
  within ``TOL_M``;
- wrong-person embraces: embraces sent while vision attended a passer-by (target 0);
- embraces of nobody: embraces of a visitor who declined, or sent with nobody near the
  attended place, or whose arms closed on air (target 0);
- height error p95 (embrace height minus the true height, absolute), over embraced visitors;
- acceptance to arms closed: from the visitor's first step toward the robot, median and p90.
"""

from __future__ import annotations

import json
import math
import multiprocessing
import sys
import time
from dataclasses import asdict

import numpy as np

from benchmarks._common import begin, bench_parser, pct
from sim.study.approach import Answer, ApproachCase, ApproachResult, run_approach

HEIGHTS = (1.35, 1.50, 1.65, 1.80, 2.00)
ANGLES = (0.0, 15.0, 30.0)
SPEEDS = (0.2, 0.5, 1.0, 1.5)
PASSERS = (0, 1, 2)
DECLINE_SHARE = 0.2
TOL_M = 0.08
MODES = ("ours", "paper")


def cases(n: int, seed: int) -> list[ApproachCase]:
    """``n`` cases spread over the grid: every height, angle, speed and passer count recurs
    (shuffled strata), one in five declining."""
    rng = np.random.default_rng(seed)
    out = []
    columns = [
        rng.permutation(np.resize(np.arange(len(axis)), n))
        for axis in (HEIGHTS, ANGLES, SPEEDS, PASSERS)
    ]
    for i in range(n):
        height = HEIGHTS[columns[0][i]]
        build = float(rng.uniform(0.85, 1.2))
        declines = rng.random() < DECLINE_SHARE
        answer: Answer = "walks_in"
        if declines:
            answer = "step_and_stop" if rng.random() < 0.5 else "walks_away"
        out.append(
            ApproachCase(
                height_m=height,
                angle_deg=ANGLES[columns[1][i]] * (1 if rng.random() < 0.5 else -1),
                speed_mps=SPEEDS[columns[2][i]],
                passers=PASSERS[columns[3][i]],
                answer=answer,
                build=build,
                girth_m=float(np.clip(0.95 * build, 0.75, 1.25)),
                seed=seed * 1000 + i,
            )
        )
    return out


def _run(job: tuple[ApproachCase, str]) -> tuple[str, ApproachResult]:
    case, mode = job
    return mode, run_approach(case, paper_mode=mode == "paper")


def correct(r: ApproachResult) -> bool:
    err = r.height_error_m
    return (
        r.case.consents
        and r.embraced_whom == "visitor"
        and r.closed_on_visitor
        and err is not None
        and abs(err) <= TOL_M
    )


def of_nobody(r: ApproachResult) -> bool:
    if r.embrace_at is None:
        return False
    closed_on_air = r.closed_at is not None and not r.closed_on_visitor
    return not r.case.consents or r.embraced_whom == "nobody" or closed_on_air


def figures(results: list[ApproachResult]) -> dict[str, float | int]:
    walked = [r for r in results if r.case.consents]
    errors = [
        abs(e)
        for r in results
        if r.embraced_whom == "visitor" and (e := r.height_error_m) is not None
    ]
    closes = [s for r in walked if (s := r.accept_to_closed_s) is not None]
    return {
        "cases": len(results),
        "walked_up": len(walked),
        "hugged_correctly": sum(correct(r) for r in walked),
        "hugged_share": sum(correct(r) for r in walked) / max(len(walked), 1),
        "wrong_person": sum(r.embraced_whom == "passer" for r in results),
        "of_nobody": sum(of_nobody(r) for r in results),
        "never_embraced_walkers": sum(r.embrace_at is None for r in walked),
        "height_err_p95_m": pct(errors, 95),
        "accept_to_closed_median_s": pct(closes, 50),
        "accept_to_closed_p90_s": pct(closes, 90),
    }


def breakdown(results: list[ApproachResult], key: str) -> dict[str, str]:
    """Hugged correctly per value of one case field, for the visitors who walked up."""
    groups: dict[str, list[ApproachResult]] = {}
    for r in results:
        if r.case.consents:
            value = getattr(r.case, key)
            groups.setdefault(str(abs(value) if key == "angle_deg" else value), []).append(r)
    return {k: f"{sum(map(correct, g))}/{len(g)}" for k, g in sorted(groups.items())}


def main() -> int:
    parser = bench_parser(__doc__, "8 cases")
    parser.add_argument("--cases", type=int, default=48, help="how many cases (default 48)")
    parser.add_argument("--seed", type=int, default=0, help="the cases' seed (default 0)")
    parser.add_argument("--jobs", type=int, default=2, help="processes in parallel (default 2)")
    parser.add_argument("--json", help="also write every case's result to this file")
    args = begin(parser)
    todo = cases(8 if args.quick else args.cases, args.seed)
    jobs = [(c, m) for c in todo for m in MODES]
    results: dict[str, list[ApproachResult]] = {m: [] for m in MODES}
    start = time.perf_counter()
    with multiprocessing.get_context("spawn").Pool(max(args.jobs, 1)) as pool:
        for i, (mode, result) in enumerate(pool.imap(_run, jobs), 1):
            results[mode].append(result)
            print(f"\r{i}/{len(jobs)} cases run", end="", file=sys.stderr, flush=True)
    print(f"\n{len(jobs)} runs in {time.perf_counter() - start:.0f} s", file=sys.stderr)
    table = {m: figures(results[m]) for m in MODES}
    print(f"\n{len(todo)} cases (seed {args.seed}), height tolerance {TOL_M * 100:.0f} cm\n")
    print(
        "| rules | hugged correctly | wrong-person embraces | embraces of nobody | "
        "walkers never embraced | height error p95 | acceptance to arms closed, median / p90 |"
    )
    print("|---|---|---|---|---|---|---|")
    for m in MODES:
        f = table[m]
        print(
            f"| {m} | {f['hugged_correctly']}/{f['walked_up']} ({f['hugged_share']:.0%}) | "
            f"{f['wrong_person']} | {f['of_nobody']} | {f['never_embraced_walkers']} | "
            f"{_cm(f['height_err_p95_m'])} | {_s(f['accept_to_closed_median_s'])} / "
            f"{_s(f['accept_to_closed_p90_s'])} |"
        )
    for key in ("speed_mps", "angle_deg", "passers", "height_m"):
        print(f"\nhugged correctly by {key}:")
        for m in MODES:
            print(
                f"  {m:5s} " + "  ".join(f"{k}: {v}" for k, v in breakdown(results[m], key).items())
            )
    if args.json:
        rows = [
            {"mode": m, **asdict(r.case), **{k: v for k, v in asdict(r).items() if k != "case"}}
            for m in MODES
            for r in results[m]
        ]
        with open(args.json, "w") as fh:
            json.dump({"figures": table, "runs": rows}, fh, indent=1)
    return 0


def _cm(v: float) -> str:
    return "n/a" if math.isnan(v) else f"{v * 100:.1f} cm"


def _s(v: float) -> str:
    return "n/a" if math.isnan(v) else f"{v:.2f} s"


if __name__ == "__main__":
    raise SystemExit(main())
