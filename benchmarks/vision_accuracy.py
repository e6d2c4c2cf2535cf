"""Vision accuracy on the simulated camera: the tables in docs/vision.md.

    uv run --all-extras python -m benchmarks.vision_accuracy

Height by Eq. 1 for people 1.35-1.95 m tall at 1-3 m (5-frame mean, clean and noisy), the
same with the torso's depth as D (the paper's "user distance"), slouching users, and how soon
a 1 m/s walk-in is flagged at 15 and 30 fps over several noise seeds.
"""

from __future__ import annotations

import numpy as np

from services.vision.core import FrameResult, VisionCore, intrinsics_of
from services.vision.height import alpha_for, eq1
from services.vision.settings import VisionSettings
from sim.camera.camera import CameraSim
from sim.camera.noise import NoiseModel
from sim.camera.scenario import pass_by, stand, walk_in
from tests.helpers.vision_runs import first_approach, run_scenario

HEIGHTS = (1.35, 1.50, 1.65, 1.80, 1.95)
DISTANCES = (1.0, 1.5, 2.0, 2.5, 3.0)


def measure(sim: CameraSim) -> tuple[float | None, float | None]:
    """(5-frame mean height, 5-frame mean with D = torso depth) of a person standing still."""
    core = VisionCore(VisionSettings())
    clean = sim.depth_m(0.0)
    torso: list[float] = []
    result = None
    for i in range(5):
        frame = sim.frame(i / 30, clean=clean)
        result = core.process(frame)
        assert isinstance(result, FrameResult)
        k = intrinsics_of(frame)
        for d in result.detections[:1]:
            if d.crown_row is not None:
                torso.append(eq1(d.distance_m, k.height - d.crown_row, k.fy, alpha_for(k), 1.73))
    assert isinstance(result, FrameResult)
    return result.observation.height_m, float(np.mean(torso)) if torso else None


def height_table(noise: NoiseModel | None, label: str) -> None:
    print(f"\nheight error (cm), {label}, 5-frame mean; rows: height, columns: distance")
    print("        " + "".join(f"{d:>8.1f} m" for d in DISTANCES))
    ours, torso = [], []
    for h in HEIGHTS:
        row = []
        for d in DISTANCES:
            got, by_torso = measure(CameraSim(stand(h, d), noise=noise, seed=7))
            err = (got - h) * 100 if got is not None else float("nan")
            row.append(err)
            ours.append(abs(err))
            if by_torso is not None:
                torso.append(abs(by_torso - h) * 100)
        print(f"{h:.2f} m " + "".join(f"{e:>+10.1f}" for e in row))
    print(f"mean absolute error {np.nanmean(ours):.2f} cm, worst {np.nanmax(ours):.2f} cm")
    print(f"with D = torso depth instead: mean {np.mean(torso):.2f}, worst {np.max(torso):.2f} cm")


def slouch_table() -> None:
    print("\nslouching 1.83 m user at 2.5 m, noisy, 5-frame mean")
    print("trunk lean, head bow | crown (truth) | Eq. 1 | error vs standing height")
    for lean, bow in ((0, 0), (10, 10), (20, 15), (30, 20)):
        scenario = stand(1.83, 2.5, slouch_deg=lean, head_bow_deg=bow)
        sim = CameraSim(scenario, noise=NoiseModel(), seed=4)
        got, _ = measure(sim)
        crown = sim.truth(0.0)[0].crown_m
        assert got is not None
        print(f"{lean:>6}°, {bow:>3}°       | {crown:.3f} m      | {got:.3f} | {got - 1.83:+.3f} m")


def approach_table() -> None:
    print("\napproach latency after a 1 m/s walk-in starts (noisy, 5 seeds)")
    for fps in (15, 30):
        lat = []
        for seed in range(5):
            steps = run_scenario(walk_in(wait_s=1.0), fps, NoiseModel(), seed, until_s=1.8)
            fired = first_approach(steps)
            lat.append(np.nan if fired is None else fired - 1.0)
        print(f"{fps} fps: " + ", ".join(f"{x:.3f}" for x in lat) + " s")
    for z in (1.5, 2.5):
        steps = run_scenario(pass_by(z=z), 15, NoiseModel())
        top = max(abs(s.obs.speed_mps) for s in steps if s.obs.present)
        print(f"pass-by at {z} m: approaching {sum(s.obs.approaching for s in steps)} frames, "
              f"largest |speed| {top:.3f} m/s")  # fmt: skip


def main() -> None:
    height_table(None, "no noise")
    height_table(NoiseModel(), "RealSense-like noise")
    slouch_table()
    approach_table()


if __name__ == "__main__":
    main()
