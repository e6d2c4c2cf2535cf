"""MJCF of HuggieBot's two JACO2 arms and a person's torso, generated from the DH table.

Robot frame: x forward (toward the person), y to the robot's left, z up, origin on the floor
under the shoulders. Each arm is mounted horizontally, as on HuggieBot: its base axis (joint 1)
points sideways out of the robot's frame, so joint 1 lifts the whole arm (the paper's "shoulder
lift"), joint 2 swings the upper arm toward the body's midline (shoulder flexion) and joint 3
bends the elbow. The right arm's base is the left one mirrored in the x-z plane and made
right-handed again, so a pose q of the left arm mirrors the right arm's pose 360° - q.

Every DH link i becomes one MuJoCo body: it is placed at frame i-1 turned by the row's angle
offset, rotates about its own z axis (the sign of the row), and carries capsules along the row's
d (its z) and a (its x) segments; the next body sits at (a, 0, d) turned by alpha about x.
Joint positions are Kinova's joint angles in radians, so a qpos read is what the driver says.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from common import jaco
from common.jaco import MOUNTS, SHOULDER_Z_M
from sim.arms.torso import Torso

ARMS = ("left", "right")
CHEST_FRONT_X_M = 0.10
"""Front face of the robot's inflated chest (the HuggieChest) ahead of the shoulder axes."""
TIMESTEP_S = 0.002

LINK_RADIUS_M = (0.045, 0.055, 0.05, 0.05, 0.04, 0.045)
"""Capsule radius per link: the upper arm and forearm carry HuggieBot's foam padding."""
ARMATURE = (0.25, 0.25, 0.2, 0.05, 0.05, 0.05)
"""Reflected rotor inertia (kg m^2): the JACO's harmonic drives gear down about 100:1."""
GEAR_FRICTION_NM = (8.0, 12.0, 12.0, 1.5, 1.5, 1.5)
"""Holding friction of each joint's gearbox. The motor peaks at 30.5 Nm; a joint that a
person overpowers reads motor plus friction, which is how the JACO reports the > 40 Nm that
the paper's gesture release threshold assumes."""
SERVO_GAIN = (150.0, 150.0, 150.0, 20.0, 20.0, 20.0)
"""Proportional gain of each joint's firmware velocity loop (Nm per rad/s); the force limit is
the motor's peak torque."""
SERVO_INTEGRAL_HZ = 3.0
"""The firmware loop's integral action (Nm per rad, as SERVO_GAIN times this): the joint
tracks its commanded speed despite gear friction, and a joint stalled against the body keeps
pushing harder, up to the motor's peak, so a stall always passes the stop thresholds."""

SKIN_SOLREF = (0.1, 0.5)
SKIN_SOLIMP = (0.02, 0.9, 0.1, 0.5, 2.0)
"""Soft contact of foam-padded arms on a clothed person: the impedance grows over 10 cm of
penetration, so a hug presses about 3 cm in and first touch does not spike the torques."""
ARM_ARM_SOLREF = (0.02, 1.0)
ARM_ARM_SOLIMP = (0.9, 0.95, 0.01, 0.5, 2.0)
"""Contact between the two arms: the wrists and hands are bare metal and the foam on the upper
arms and forearms is thin where they meet, so this contact is stiffer than the skin's and
critically damped; a joint pushing an arm into the other stalls within a few millimetres."""
ARM_ARM_EXCLUDED = frozenset({(1, 1)})
"""(left link, right link) pairs that never collide: the two first links sit side by side on
the robot's frame, 8 cm apart, and their capsules' round ends overlap there by construction."""
TORSO_MASS_KG = 25.0
TORSO_SWAY_STIFFNESS = 300.0
"""N/m: how strongly the person stands at their place front-to-back (leaning is a force)."""
TORSO_SWAY_DAMPING = 150.0


ARM_CONTYPE, ARM_CONAFFINITY = 1, 2
"""Arms touch the person and nothing else through these bits: an arm's own links never collide
with each other (its joints are what keep them apart). Arm-arm contact is explicit pairs."""
BODY_CONTYPE, BODY_CONAFFINITY = 2, 1 | 4
CHEST_CONTYPE, CHEST_CONAFFINITY = 4, 2


def joint_name(arm: str, index: int) -> str:
    """``left_j1`` ... ``right_j6`` (1-based, as Kinova numbers them)."""
    return f"{arm}_j{index + 1}"


def _quat_from_matrix(m: np.ndarray) -> np.ndarray:
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(m, dtype=float).ravel())
    return quat


def _quat_z(angle: float) -> np.ndarray:
    return np.array([math.cos(angle / 2), 0.0, 0.0, math.sin(angle / 2)])


def _quat_x(angle: float) -> np.ndarray:
    return np.array([math.cos(angle / 2), math.sin(angle / 2), 0.0, 0.0])


def _quat_mul(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    w1, x1, y1, z1 = p
    w2, x2, y2, z2 = q
    return np.array(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ]
    )


def _f(values: np.ndarray | tuple[float, ...]) -> str:
    return " ".join(f"{v:.6g}" for v in values)


def _segments(row: jaco.DHRow) -> list[tuple[tuple[float, float, float], ...]]:
    """A link's segments in its body frame: along the row's d (body z), then its a (body x)."""
    segments: list[tuple[tuple[float, float, float], ...]] = []
    if abs(row.d) > 1e-6:
        segments.append(((0.0, 0.0, 0.0), (0.0, 0.0, row.d)))
    if abs(row.a) > 1e-6:
        segments.append(((0.0, 0.0, row.d), (row.a, 0.0, row.d)))
    return segments


def geom_name(arm: str, link: int, segment: int) -> str:
    """``left_link1_0``: the capsule of one segment of a (1-based) link."""
    return f"{arm}_link{link}_{segment}"


def _link_geoms(arm: str, i: int, row: jaco.DHRow) -> list[str]:
    """Capsules along the row's d segment (body z) then its a segment (body x)."""
    radius = LINK_RADIUS_M[i]
    mass = jaco.LINK_MASS_KG[i]
    segments = _segments(row)
    total = sum(math.dist(start, end) for start, end in segments)
    geoms = []
    for k, (start, end) in enumerate(segments):
        length = math.dist(start, end)
        geoms.append(
            f'<geom name="{geom_name(arm, i + 1, k)}" type="capsule" size="{radius:.4g}" '
            f'fromto="{_f(start)} {_f(end)}" mass="{mass * length / total:.4g}" '
            f'contype="{ARM_CONTYPE}" conaffinity="{ARM_CONAFFINITY}" '
            f'solref="{_f(SKIN_SOLREF)}" solimp="{_f(SKIN_SOLIMP)}" friction="0.6 0.005 0.0001"/>'
        )
    return geoms


def _arm_xml(arm: str) -> str:
    mount = MOUNTS[arm]
    base_quat = _quat_from_matrix(mount.rotation())
    parts = [f'<body name="{arm}_base" pos="{_f(mount.position)}" quat="{_f(base_quat)}">']
    closes = ["</body>"]
    pos = np.zeros(3)
    quat = np.array([1.0, 0.0, 0.0, 0.0])
    for i, row in enumerate(jaco.DH):
        body_quat = _quat_mul(quat, _quat_z(math.radians(row.offset_deg)))
        parts.append(
            f'<body name="{arm}_link{i + 1}" pos="{_f(pos)}" quat="{_f(body_quat)}" gravcomp="1">'
        )
        limits = jaco.POSITION_LIMITS_DEG[i]
        limit = (
            f'limited="true" range="{math.radians(limits[0]):.6g} {math.radians(limits[1]):.6g}"'
            if limits
            else 'limited="false"'
        )
        parts.append(
            f'<joint name="{joint_name(arm, i)}" type="hinge" axis="0 0 {row.sign}" {limit} '
            f'armature="{ARMATURE[i]}" frictionloss="{GEAR_FRICTION_NM[i]}" damping="0.5"/>'
        )
        parts.extend(_link_geoms(arm, i, row))
        closes.append("</body>")
        pos = np.array([row.a, 0.0, row.d])
        quat = _quat_x(row.alpha)
    parts.append(f'<site name="{arm}_hand" pos="{_f(pos)}" quat="{_f(quat)}" size="0.01"/>')
    return "\n".join(parts + closes[::-1])


def _actuators_xml() -> str:
    lines = []
    for arm in ARMS:
        for i in range(jaco.JOINTS):
            peak = jaco.PEAK_TORQUE_NM[i]
            lines.append(
                f'<velocity name="{joint_name(arm, i)}_servo" joint="{joint_name(arm, i)}" '
                f'kv="{SERVO_GAIN[i]}" forcelimited="true" forcerange="{-peak} {peak}"/>'
            )
    return "\n".join(lines)


def _arm_arm_pairs_xml() -> str:
    """Every capsule of the left arm against every capsule of the right (but the excluded)."""
    per_link = [(i + 1, k) for i, row in enumerate(jaco.DH) for k in range(len(_segments(row)))]
    lines = []
    for left_link, left_k in per_link:
        for right_link, right_k in per_link:
            if (left_link, right_link) in ARM_ARM_EXCLUDED:
                continue
            lines.append(
                f'<pair geom1="{geom_name("left", left_link, left_k)}" '
                f'geom2="{geom_name("right", right_link, right_k)}" condim="3" '
                f'solref="{_f(ARM_ARM_SOLREF)}" solimp="{_f(ARM_ARM_SOLIMP)}" '
                'friction="0.3 0.3 0.005 0.0001 0.0001"/>'
            )
    return "\n".join(lines)


def _torso_xml(torso: Torso) -> str:
    x = CHEST_FRONT_X_M + torso.gap_m + torso.half_depth_m
    size = (torso.half_depth_m, torso.half_width_m, torso.half_length_m)
    return f"""
<body name="torso" pos="{x:.5g} 0 {torso.center_z_m:.5g}">
  <joint name="torso_x" type="slide" axis="1 0 0" stiffness="{TORSO_SWAY_STIFFNESS}"
         damping="{TORSO_SWAY_DAMPING}" limited="true" range="-0.05 1.5"/>
  <geom name="torso" type="ellipsoid" size="{_f(size)}" mass="{TORSO_MASS_KG}"
        contype="{BODY_CONTYPE}" conaffinity="{BODY_CONAFFINITY}"
        solref="{_f(SKIN_SOLREF)}" solimp="{_f(SKIN_SOLIMP)}" friction="0.6 0.005 0.0001"/>
</body>"""


def build_mjcf(torso: Torso | None, arm_contact: bool = True) -> str:
    """The whole world: frame, chest, both arms, and (if someone is there) their torso.

    ``arm_contact`` False lets the arms pass through each other, as the model did before their
    contact was modelled (kept to measure what that hid)."""
    chest_half = (CHEST_FRONT_X_M / 2 + 0.05, 0.2, 0.3)
    chest_pos = (CHEST_FRONT_X_M - chest_half[0], 0.0, SHOULDER_Z_M - 0.2)
    return f"""
<mujoco model="huggiebot_arms">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{TIMESTEP_S}" integrator="implicitfast" gravity="0 0 -9.81"/>
  <worldbody>
    <geom name="chest" type="box" pos="{_f(chest_pos)}" size="{_f(chest_half)}"
          contype="{CHEST_CONTYPE}" conaffinity="{CHEST_CONAFFINITY}"
          solref="{_f(SKIN_SOLREF)}" solimp="{_f(SKIN_SOLIMP)}"/>
    {_arm_xml("left")}
    {_arm_xml("right")}
    {_torso_xml(torso) if torso is not None else ""}
  </worldbody>
  <contact>
    {_arm_arm_pairs_xml() if arm_contact else ""}
  </contact>
  <actuator>
    {_actuators_xml()}
  </actuator>
</mujoco>
"""
