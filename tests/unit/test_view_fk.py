"""Forward kinematics of the JACO arms (common.jaco) against the simulator's MuJoCo model."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from common import jaco
from sim.arms.model import build_mjcf, joint_name

pytestmark = pytest.mark.unit

ARMS = ("left", "right")


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_string(build_mjcf(None))


def _mujoco_pose(model: mujoco.MjModel, arm: str, q_deg: np.ndarray) -> mujoco.MjData:
    data = mujoco.MjData(model)
    for i in range(jaco.JOINTS):
        data.qpos[model.jnt_qposadr[model.joint(joint_name(arm, i)).id]] = math.radians(q_deg[i])
    mujoco.mj_forward(model, data)
    return data


@pytest.mark.parametrize("arm", ARMS)
def test_points_are_the_simulated_arm_s_bodies_and_hand(model: mujoco.MjModel, arm: str) -> None:
    rng = np.random.default_rng(7)
    for _ in range(20):
        q = rng.uniform(0.0, 360.0, jaco.JOINTS)
        data = _mujoco_pose(model, arm, q)
        points = jaco.arm_points(arm, q)
        for i in range(jaco.JOINTS):  # each body sits where the previous link ends
            body = data.body(f"{arm}_link{i + 1}").xpos
            np.testing.assert_allclose(points[2 * i], body, atol=1e-5)
        np.testing.assert_allclose(points[-1], data.site(f"{arm}_hand").xpos, atol=1e-5)


def test_the_candle_points_straight_out_along_the_base_axis() -> None:
    """q2 = q3 = 180°: shoulder and elbow straight out sideways along joint 1's axis (left
    arm: +y), the wrist's 60° joints bending the hand off that line by a few centimetres."""
    points = jaco.arm_points("left", [0.0, 180.0, 180.0, 0.0, 0.0, 0.0])
    base = np.asarray(jaco.MOUNTS["left"].position)
    np.testing.assert_allclose(points[4] - base, [0.0, jaco.D1 + jaco.D2, 0.0], atol=1e-12)
    hand = points[-1]
    assert hand[1] - base[1] > jaco.D1 + jaco.D2 + jaco.D3
    assert math.hypot(hand[0] - base[0], hand[2] - base[2]) < 0.1


def test_a_right_pose_mirrors_the_left_one() -> None:
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = rng.uniform(0.0, 360.0, jaco.JOINTS)
        left = jaco.arm_points("left", q)
        right = jaco.arm_points("right", np.mod(360.0 - q, 360.0))
        np.testing.assert_allclose(right, left * [1.0, -1.0, 1.0], atol=1e-9)


def test_segments_have_the_dh_lengths() -> None:
    q = np.random.default_rng(5).uniform(0.0, 360.0, jaco.JOINTS)
    points = jaco.arm_points("left", q)
    lengths = np.linalg.norm(np.diff(points, axis=0), axis=1)
    expected = [abs(v) for row in jaco.DH for v in (row.d, row.a)]
    np.testing.assert_allclose(lengths, expected, atol=1e-12)
