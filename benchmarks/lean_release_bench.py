"""A lean-back in every phase: the force that releases, and the time until no arm touches.

The real controller drives the MuJoCo arms in-process at 100 Hz (the physics of ``huggiebot
arms-sim``, no bus), around torsos of 0.8, 1.0 and 1.2 m at 1.5 and 1.9 m. In each phase the
person leans back as the simulated visitors do (200 N/s up to 400 N) and keeps pushing until no
arm touches them, whatever the arms report. Phases: a plain hug, each of the robot's gestures
(rub, pat, the fixed squeeze) with the lean begun 0.2, 0.7 and 1.2 s into it, a held squeeze
once settled, and an e-stop pressed while the person leans with a steady 150 N. For each:
the lean at the release (median, max), the time from the lean's start to the release and to
free (median, max). Beside it, in the same run, the paper's flat 40 Nm during a gesture's
motion (the baseline): its releasing lean.

    uv run --frozen python -m benchmarks.lean_release_bench [--quick]
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass

from benchmarks._common import begin, bench_parser, pct
from services.arms import release
from services.arms.settings import ArmsSettings
from sim.arms.torso import Torso
from tests.helpers.arms_rig import sim_rig, world_of
from tests.helpers.fake_arms import Rig

RAMP_N_PER_S = 200.0
MAX_N = 400.0
STEADY_N = 150.0
LIMIT_S = 6.0
S = ArmsSettings()


@dataclass(frozen=True)
class Trial:
    lean_n: float
    release_s: float
    free_s: float | None


def embraced(girth: float, height: float) -> Rig:
    rig = sim_rig(Torso(girth, height))
    rig.send("invite", "i")
    rig.run_until("invite_reached", 15)
    rig.send("embrace", "e", height_m=height)
    rig.run_until("closed", 30)
    rig.run(1.0)
    return rig


def lean_until_free(rig: Rig, force: Callable[[float], float], pressed: bool = False) -> Trial:
    """Lean with ``force(t)`` until no arm touches; ``pressed``: the release came already."""
    world, start = world_of(rig), len(rig.events)
    t, released, lean_then = 0.0, 0.0 if pressed else None, force(0.0)
    while t < LIMIT_S:
        world.lean(force(t))
        rig.step()
        t += 0.01
        if released is None and any(e.kind == "released" for e in rig.events[start:]):
            released, lean_then = t, force(t)
        if released is not None and not world.touches():
            return Trial(lean_then, released, t)
    return Trial(lean_then, released if released is not None else float("nan"), None)


def ramp(t: float) -> float:
    return min(MAX_N, RAMP_N_PER_S * t)


def phase_trials(phase: str, girth: float, height: float, into_s: float) -> Trial:
    rig = embraced(girth, height)
    if phase in ("rub", "pat", "squeeze"):
        rig.send("gesture", "g", gesture=phase)
        rig.run(into_s)
    elif phase == "held squeeze":
        rig.send("squeeze_start", "s")
        rig.run(S.squeeze_ramp_s + S.squeeze_settle_s + 0.5)
    elif phase == "e-stop":
        world_of(rig).lean(STEADY_N)
        rig.run(0.3)
        rig.send("estop", "x")
        return lean_until_free(rig, lambda _t: STEADY_N, pressed=True)
    return lean_until_free(rig, ramp)


@contextmanager
def flat_40_nm() -> Iterator[None]:
    """The paper's rule: the whole 40 Nm for as long as a gesture's motion lasts."""
    real = release.Window.raised_by

    def flat(self: release.Window, now: float) -> float:
        full = S.release_gesture_nm - S.release_nm
        return full if self.start_s <= now < self.end_s else 0.0

    release.Window.raised_by = flat  # type: ignore[method-assign]
    try:
        yield
    finally:
        release.Window.raised_by = real  # type: ignore[method-assign]


def row(name: str, trials: list[Trial]) -> str:
    leans = [x.lean_n for x in trials]
    to_release = [x.release_s for x in trials]
    freed = [x.free_s for x in trials if x.free_s is not None]
    stuck = len(trials) - len(freed)
    return (
        f"| {name} | {len(trials)} | {pct(leans, 50):.0f} | {max(leans):.0f} | "
        f"{pct(to_release, 50):.2f} | {pct(freed, 50):.2f} | {max(freed, default=float('nan')):.2f}"
        + (f" ({stuck} never free)" if stuck else "")
        + " |"
    )


def main() -> None:
    args = begin(bench_parser(__doc__, "one torso, one start in each gesture"))
    table(args.quick)


def table(quick: bool = False) -> None:
    """Print the table (also benchmarks/fail_open_bench.py's last one)."""
    torsos = [(1.0, 1.66)] if quick else [(g, h) for g in (0.8, 1.0, 1.2) for h in (1.5, 1.9)]
    starts = [0.7] if quick else [0.2, 0.7, 1.2]
    phases: dict[str, list[float]] = {
        "plain hug": [0.0],
        "rub": starts,
        "pat": starts,
        "squeeze": starts,
        "held squeeze": [0.0],
        "e-stop (steady 150 N)": [0.0],
    }
    print(
        f"lean {RAMP_N_PER_S:.0f} N/s up to {MAX_N:.0f} N, kept on until no arm touches; "
        f"times from the lean's start (the e-stop: from the press)"
    )
    print(
        "| phase | trials | lean at release, median N | max N | to release s | free, median s "
        "| max s |"
    )
    print("|---|---|---|---|---|---|---|")
    for name, into in phases.items():
        phase = "e-stop" if name.startswith("e-stop") else name
        trials = [phase_trials(phase, g, h, s) for g, h in torsos for s in into]
        print(row(name, trials), flush=True)
    with flat_40_nm():
        for gesture in ("rub", "pat", "squeeze"):
            trials = [phase_trials(gesture, g, h, s) for g, h in torsos for s in starts]
            print(row(f"{gesture}, the paper's flat 40 Nm (baseline)", trials), flush=True)
    print(
        f"threshold: plain {S.release_nm:g} Nm; raises rub {S.raise_rub_nm:g}, pat "
        f"{S.raise_pat_nm:g}, squeeze {S.raise_squeeze_nm:g} Nm at the height of the swing"
    )


if __name__ == "__main__":
    main()
