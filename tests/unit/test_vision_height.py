"""Eq. 1 on simulated people 1.35-1.95 m tall at 1-3 m, clean and with RealSense-like noise."""

from __future__ import annotations

import numpy as np
import pytest

from services.vision.core import FrameResult, VisionCore
from services.vision.height import HeightAverage, alpha_for, eq1, height_of
from services.vision.segment import Intrinsics
from services.vision.settings import VisionSettings
from sim.camera.camera import CameraSim
from sim.camera.noise import NoiseModel
from sim.camera.render import REALSENSE
from sim.camera.scenario import stand

pytestmark = pytest.mark.unit

HEIGHTS = (1.35, 1.50, 1.65, 1.80, 1.95)
DISTANCES = (1.0, 1.5, 2.0, 2.5, 3.0)
K = Intrinsics(1280, 720, 651.55, 651.55, 640.0, 360.0)
ALPHA = (720 - 0.5 - 360.0) / 651.55  # the bottom edge's row below the principal point, over f


def averaged_height(sim: CameraSim, frames: int = 5) -> float | None:
    """Five successive frames of a person standing still (rendered once, noised each time)."""
    core = VisionCore(VisionSettings())
    clean = sim.depth_m(0.0)
    result = None
    for i in range(frames):
        result = core.process(sim.frame(i / 30, clean=clean))
    assert isinstance(result, FrameResult)
    return result.observation.height_m


def errors(noise: NoiseModel | None) -> dict[tuple[float, float], float]:
    out = {}
    for h in HEIGHTS:
        for d in DISTANCES:
            got = averaged_height(CameraSim(stand(h, d), noise=noise, seed=7))
            assert got is not None, (h, d)
            out[h, d] = got - h
    return out


def test_the_papers_alpha_is_half_the_image_below_the_principal_point_over_f() -> None:
    """α = (720 − ½ − 360)/651.55 = 0.55176: b runs from the crown to the bottom edge."""
    assert alpha_for(K) == pytest.approx(0.5518, abs=5e-5)
    assert alpha_for(K) == pytest.approx(ALPHA, abs=1e-12)


def test_eq1_is_exact_for_a_level_pinhole_camera() -> None:
    for top_m in (1.2, 1.73, 2.1):
        for d in (0.8, 2.0, 4.5):
            crown_row = K.cy - K.fy * (top_m - 1.73) / d + 0.5  # the row below the crown
            b = K.height - crown_row
            assert eq1(d, b, K.fy, ALPHA, 1.73) == pytest.approx(top_m, abs=1e-9)


def test_heights_without_noise_are_within_2_cm() -> None:
    err = errors(None)
    mae = float(np.mean(np.abs(list(err.values()))))
    assert mae <= 0.02, err
    assert max(abs(e) for e in err.values()) <= 0.03, err


def test_heights_with_noise_after_the_5_sample_mean_are_within_4_cm() -> None:
    err = errors(NoiseModel())
    mae = float(np.mean(np.abs(list(err.values()))))
    assert mae <= 0.04, err
    assert max(abs(e) for e in err.values()) <= 0.06, err


@pytest.mark.parametrize("build", [0.8, 1.3])
def test_slim_and_broad_people_measure_the_same(build: float) -> None:
    for d in (1.5, 2.5):
        got = averaged_height(CameraSim(stand(1.72, d, build=build), noise=NoiseModel(), seed=2))
        assert got == pytest.approx(1.72, abs=0.03)


def test_visible_feet_do_not_change_b() -> None:
    """Beyond h_c/α = 3.1 m the feet are in view; b still runs to the bottom edge."""
    s = VisionSettings(max_depth_m=5.5)
    for d in (3.6, 4.2):
        sim = CameraSim(stand(1.70, d, duration_s=1.0), noise=NoiseModel(), seed=3)
        core = VisionCore(s)
        clean = sim.depth_m(0.0)
        for i in range(5):
            result = core.process(sim.frame(i / 30, clean=clean))
        assert isinstance(result, FrameResult)
        assert result.observation.height_m == pytest.approx(1.70, abs=0.04)
        box = result.detections[0].bbox
        assert box[1] + box[3] < 720 - 8  # the box ends above the bottom edge: feet in view
        literal = eq1(d, box[3], K.fy, 0.5518, 1.73)  # Eq. 1 on the literal box height
        assert literal < 1.70 - 0.2


def test_slouching_reads_the_lowered_crown_not_the_standing_height() -> None:
    """The validation study's 1.83 m user who did not stand straight (PAPER §5)."""
    sc = stand(1.83, 2.5, slouch_deg=20.0, head_bow_deg=15.0)
    sim = CameraSim(sc, noise=NoiseModel(), seed=4)
    crown = sim.truth(0.0)[0].crown_m
    got = averaged_height(sim)
    assert got is not None
    assert crown < 1.83 - 0.05  # slouching lowers the head by several centimetres
    assert got == pytest.approx(crown, abs=0.03)  # and Eq. 1 measures what it sees


def test_the_mean_needs_five_estimates_and_skips_missing_ones() -> None:
    avg = HeightAverage(5)
    for v in (1.70, None, 1.72, 1.68, 1.71):
        avg.add(v)
        assert avg.value is None
    avg.add(1.69)
    assert avg.value == pytest.approx(1.70)


def test_a_head_above_the_top_of_the_image_gives_no_height() -> None:
    """A 2.05 m person 0.5 m away: the crown is above the view, so there is no Eq. 1."""
    sim = CameraSim(stand(2.05, 0.5))
    core = VisionCore(VisionSettings())
    core.process(sim.frame(0.0))
    result = core.process(sim.frame(1 / 30))  # a new track counts from its second frame
    assert isinstance(result, FrameResult)
    assert result.observation.present
    assert all(h is None for h in result.heights)
    assert result.observation.height_m is None


def test_height_of_uses_the_settings_alpha_when_pinned() -> None:
    sim = CameraSim(stand(1.70, 2.0))
    result = VisionCore(VisionSettings()).process(sim.frame(0.0))
    assert isinstance(result, FrameResult)
    d = result.detections[0]
    assert d.crown_row is not None and d.head_depth_m is not None
    depth, b = d.head_depth_m + 0.05, 720 - d.crown_row
    auto = height_of(d, K, 1.73, None, 0.05)
    assert auto is not None
    assert auto == pytest.approx(depth * b / 651.55 - ALPHA * depth + 1.73, abs=1e-9)
    assert auto == pytest.approx(1.70, abs=0.03)
    pinned = height_of(d, K, 1.73, 0.45, 0.05)  # another alpha: another height, by Eq. 1
    assert pinned == pytest.approx(auto + (ALPHA - 0.45) * depth, abs=1e-9)
    assert REALSENSE.fy == K.fy
