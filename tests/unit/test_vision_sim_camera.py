"""The simulated RealSense: geometry, paths, people, noise and determinism."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.vision.core import FrameResult, VisionCore
from services.vision.settings import VisionSettings
from sim.camera.body import Body, Ellipsoid, Gait, crown_height, pose
from sim.camera.camera import CameraSim
from sim.camera.noise import NoiseModel, add_noise
from sim.camera.render import REALSENSE, Renderer, Room
from sim.camera.scenario import SCENARIOS, Path, Scenario, stand, walk_in
from sim.camera.visitor import Visitor

pytestmark = pytest.mark.unit


def test_a_sphere_renders_at_its_analytic_depth() -> None:
    r = Renderer(REALSENSE, Room(floor=False, wall_m=None))
    sphere = Ellipsoid(np.array([0.0, 0.0, 2.0]), np.eye(3) * 0.2)
    depth = r.render([sphere])
    assert depth[360, 640] == pytest.approx(1.8, abs=1e-5)
    rows = np.flatnonzero(np.isfinite(depth[:, 640]))
    half_angle = math.asin(0.2 / 2.0)  # the silhouette of a sphere seen from 2 m
    assert (rows[-1] - rows[0]) / 2 == pytest.approx(651.55 * math.tan(half_angle), abs=1.0)
    assert not np.isfinite(depth[0, 0])


def test_the_floor_is_level_at_the_camera_height() -> None:
    r = Renderer(REALSENSE, Room(camera_height_m=1.73, floor=True, wall_m=None))
    depth = r.render([])
    v = 700
    assert depth[v, 0] == depth[v, 1279] == pytest.approx(1.73 * 651.55 / (v - 360), rel=1e-5)
    assert not np.isfinite(depth[300, 640])


def test_bodies_are_as_tall_as_asked_and_slouching_lowers_the_crown() -> None:
    for h in (1.35, 1.7, 1.95):
        assert crown_height(pose(Body(h))) == pytest.approx(h, abs=1e-6)
    assert crown_height(pose(Body(1.83, slouch_deg=20, head_bow_deg=15))) < 1.83 - 0.05
    mid_stride = crown_height(pose(Body(1.7), Gait(phase=math.pi / 2, amount=1.0)))
    assert 1.7 - 0.05 < mid_stride < 1.7


def test_a_walk_starts_at_its_waypoint_and_reaches_full_speed_after_the_ease() -> None:
    path = Path(((0.0, 0.0, 2.5), (1.0, 0.0, 2.5), (3.0, 0.0, 0.5)), ease_s=0.2)
    assert path.position(1.0) == pytest.approx((0.0, 2.5))
    assert path.velocity(0.99) == pytest.approx((0.0, 0.0))
    assert path.velocity(1.1)[1] == pytest.approx(-0.5, abs=1e-9)
    assert path.velocity(1.25)[1] == pytest.approx(-1.0, abs=1e-9)
    assert path.position(5.0) == pytest.approx((0.0, 0.5))


def test_noise_grows_with_depth_squared_and_leaves_holes() -> None:
    flat = np.full((720, 1280), 2.0, np.float32)
    mm = add_noise(flat, 651.55, NoiseModel(patches_per_frame=0), np.random.default_rng(1))
    readings = mm[mm > 0].astype(float)
    assert 0.005 < (mm == 0).mean() < 0.02  # about the 1 % dropout
    sigma = readings.std() / 1000
    expected = 2.0**2 * 0.08 / (651.55 * 0.05)
    assert sigma == pytest.approx(expected, rel=0.35)
    assert abs(readings.mean() / 1000 - 2.0) < 0.01


def test_the_same_time_gives_the_same_frame() -> None:
    sim = CameraSim(walk_in(), noise=NoiseModel(), seed=3)
    a, b = sim.frame(2.2), sim.frame(2.2)
    assert np.array_equal(a.depth_mm, b.depth_mm)
    assert not np.array_equal(a.depth_mm, sim.frame(2.2 + 1 / 30).depth_mm)
    assert a.depth_mm.shape == (720, 1280) and a.fx == 651.55 and a.cx == 640.0


def test_every_named_scenario_renders_and_reports_truth() -> None:
    for name, make in SCENARIOS.items():
        sc: Scenario = make()
        sim = CameraSim(sc, noise=NoiseModel())
        frame = sim.frame(sc.duration_s / 2)
        assert (frame.depth_mm > 0).mean() > 0.3, name
        truth = sim.truth_message(sc.duration_s / 2, 1)
        assert truth.fields["people"] == len(sc.people)


def test_a_noisy_far_wall_is_not_mistaken_for_garbage() -> None:
    sc = Scenario("far", stand(1.7, 2.5).people, 1.0, Room(wall_m=9.0))
    result = VisionCore(VisionSettings()).process(CameraSim(sc, noise=NoiseModel()).frame(0))
    assert isinstance(result, FrameResult)


def test_a_visitor_answers_the_robot_and_vision_sees_it() -> None:
    visitor = Visitor(Body(1.72))
    stopped = visitor.arrive(0.0, z=2.5, speed_mps=1.5)
    assert visitor.position(stopped + 1) == pytest.approx((0.0, 2.5))
    walk_at = stopped + 0.5
    visitor.walk_in(walk_at, stop_z=0.6)
    sim = CameraSim(visitor.scenario(), rate_hz=15)
    core = VisionCore(VisionSettings())
    fired = None
    for i in range(int((walk_at + 0.8) * 15)):
        result = core.process(sim.frame(i / 15))
        assert isinstance(result, FrameResult)
        if fired is None and result.observation.approaching:
            fired = i / 15
    assert fired is not None and walk_at < fired <= walk_at + 0.5
    visitor.leave(walk_at + 1.0)
    assert visitor.position(walk_at + 20)[0] > 4
