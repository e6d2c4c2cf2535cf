"""Two JACO arms and a person's torso in MuJoCo, stepped in-process.

This is what stands where the arms stand: it takes joint velocity commands (deg/s, clamped to
the JACO's firmware limits) and reports joint angles (deg), velocities (deg/s) and torques (Nm)
as the vendor's driver does. The torque is what a joint torque sensor reads: the motor's torque
plus the gearbox friction holding the joint, with gravity compensated (the driver's
"gravity-free" torques), plus a little sensor noise. The person is an upright soft ellipsoid on
a front-back slider; leaning back is a force on it, away from the robot.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from common import jaco
from sim.arms.model import (
    ARM_ARM_EXCLUDED,
    ARMS,
    SERVO_GAIN,
    SERVO_INTEGRAL_HZ,
    TIMESTEP_S,
    build_mjcf,
    joint_name,
)
from sim.arms.torso import Torso

PARKED_LEFT_DEG = (90.0, 265.0, 180.0, 0.0, 0.0, 0.0)
"""Where the arms are when the simulation starts: hanging at the robot's sides."""
CONTROL_PERIOD_S = 0.01
ARM_GAP_SEARCH_M = 0.5
"""Gaps between the arms are looked for up to this far; wider reads as this."""


def _link_of(geom: str) -> int:
    """``left_link4_0`` → 4."""
    return int(geom.split("_")[1].removeprefix("link"))


def mirrored(left: tuple[float, ...]) -> np.ndarray[Any, Any]:
    q = np.asarray(left, dtype=np.float64)
    return np.stack([q, np.mod(360.0 - q, 360.0)])


@dataclass(frozen=True)
class JointState:
    angles_deg: np.ndarray[Any, Any]
    velocities_dps: np.ndarray[Any, Any]
    torques_nm: np.ndarray[Any, Any]


@dataclass(frozen=True)
class Touch:
    """One contact between an arm link and the torso."""

    geom: str
    depth_m: float
    force_n: float


class ArmsWorld:
    """The simulated arms and person; ``step`` advances one 10 ms driver period."""

    def __init__(
        self,
        torso: Torso | None = None,
        seed: int = 0,
        noise_nm: float = 0.1,
        arm_contact: bool = True,
    ) -> None:
        self.arm_contact = arm_contact
        self.rng = np.random.default_rng(seed)
        self.noise_nm = noise_nm
        self.torso = torso
        self.lean_n = 0.0
        self.commands = np.zeros((len(ARMS), jaco.JOINTS))
        self._integral = np.zeros((len(ARMS), jaco.JOINTS))
        self._gain = np.tile(np.asarray(SERVO_GAIN), (len(ARMS), 1))
        self._peak = np.tile(np.asarray(jaco.PEAK_TORQUE_NM), (len(ARMS), 1))
        self._build(torso, mirrored(PARKED_LEFT_DEG), np.zeros((len(ARMS), jaco.JOINTS)))

    # ------------------------------------------------------------------------------ model
    def _build(
        self, torso: Torso | None, angles_deg: np.ndarray[Any, Any], vel_dps: np.ndarray[Any, Any]
    ) -> None:
        self.model = mujoco.MjModel.from_xml_string(build_mjcf(torso, self.arm_contact))
        self.data = mujoco.MjData(self.model)
        m = self.model
        self._qadr = np.array(
            [[m.jnt_qposadr[m.joint(joint_name(a, i)).id] for i in range(6)] for a in ARMS]
        )
        self._dof = np.array(
            [[m.jnt_dofadr[m.joint(joint_name(a, i)).id] for i in range(6)] for a in ARMS]
        )
        self._act = np.array(
            [[m.actuator(joint_name(a, i) + "_servo").id for i in range(6)] for a in ARMS]
        )
        self._arm_geoms = {g for g in range(m.ngeom) if (m.geom(g).name or "").startswith(ARMS)}
        self._arm_pairs = [
            (g, h)
            for g in sorted(self._arm_geoms)
            for h in sorted(self._arm_geoms)
            if m.geom(g).name.startswith("left")
            and m.geom(h).name.startswith("right")
            and (_link_of(m.geom(g).name), _link_of(m.geom(h).name)) not in ARM_ARM_EXCLUDED
        ]
        self._torso_body = m.body("torso").id if torso is not None else -1
        self._torso_geom = m.geom("torso").id if torso is not None else -1
        self._torso_qadr = m.jnt_qposadr[m.joint("torso_x").id] if torso is not None else -1
        self.data.qpos[self._qadr] = np.radians(angles_deg)
        self.data.qvel[self._dof] = np.radians(vel_dps)
        mujoco.mj_forward(self.model, self.data)
        self._apply_lean()

    def set_torso(self, torso: Torso | None) -> None:
        """A new person (or nobody): rebuild the world, the arms keep their state."""
        if torso == self.torso:
            return
        state = self.joint_state()
        time = self.data.time
        self.torso = torso
        self._build(torso, state.angles_deg, state.velocities_dps)
        self.data.time = time

    def lean(self, force_n: float) -> None:
        """The person leans back (away from the robot) with this force, N."""
        self.lean_n = max(0.0, float(force_n))
        self._apply_lean()

    def _apply_lean(self) -> None:
        if self._torso_body >= 0:
            self.data.xfrc_applied[self._torso_body, 0] = self.lean_n

    def set_angles(self, angles_deg: np.ndarray[Any, Any]) -> None:
        """Put the arms somewhere, standing still (for tests and start-up)."""
        self.data.qpos[self._qadr] = np.radians(angles_deg)
        self.data.qvel[self._dof] = 0.0
        mujoco.mj_forward(self.model, self.data)

    # --------------------------------------------------------------------------- stepping
    def command(self, arm: str, velocities_dps: np.ndarray[Any, Any]) -> None:
        """Joint velocities for one arm, clamped as the JACO's firmware does."""
        limit = np.asarray(jaco.VELOCITY_LIMITS_DPS)
        self.commands[ARMS.index(arm)] = np.clip(velocities_dps, -limit, limit)

    def step(self, duration_s: float = CONTROL_PERIOD_S) -> None:
        """Advance ``duration_s``; each joint's firmware velocity loop (proportional in the
        MuJoCo actuator, integral here, together clamped to the motor's peak) runs every
        physics step."""
        target = np.radians(self.commands)
        for _ in range(max(1, round(duration_s / TIMESTEP_S))):
            error = target - self.data.qvel[self._dof]
            self._integral = np.clip(
                self._integral + self._gain * SERVO_INTEGRAL_HZ * error * TIMESTEP_S,
                -self._peak,
                self._peak,
            )
            self.data.ctrl[self._act] = target + self._integral / self._gain
            mujoco.mj_step(self.model, self.data)

    @property
    def time_s(self) -> float:
        return float(self.data.time)

    # ---------------------------------------------------------------------------- reading
    def joint_state(self) -> JointState:
        d = self.data
        friction = np.zeros(self.model.nv)
        n = d.nefc
        rows = d.efc_type[:n] == mujoco.mjtConstraint.mjCNSTR_FRICTION_DOF
        np.add.at(friction, d.efc_id[:n][rows], d.efc_force[:n][rows])
        torque = d.qfrc_actuator[self._dof] + friction[self._dof]
        if self.noise_nm > 0:
            torque = torque + self.rng.normal(0.0, self.noise_nm, torque.shape)
        return JointState(
            angles_deg=np.degrees(d.qpos[self._qadr]),
            velocities_dps=np.degrees(d.qvel[self._dof]),
            torques_nm=torque,
        )

    def feedback(self, arm: str) -> JointState:
        state = self.joint_state()
        i = ARMS.index(arm)
        return JointState(state.angles_deg[i], state.velocities_dps[i], state.torques_nm[i])

    def touches(self) -> list[Touch]:
        """Every arm-torso contact now, with its depth (positive = pressed in)."""
        out = []
        force = np.zeros(6)
        for i in range(self.data.ncon):
            c = self.data.contact[i]
            pair = {int(c.geom1), int(c.geom2)}
            if self._torso_geom not in pair:
                continue
            arm_geoms = pair & self._arm_geoms
            if not arm_geoms:
                continue
            mujoco.mj_contactForce(self.model, self.data, i, force)
            name = self.model.geom(arm_geoms.pop()).name
            out.append(Touch(name, max(0.0, -float(c.dist)), float(force[0])))
        return out

    def arm_overlap(self) -> tuple[float, str, str]:
        """How deep the two arms are in each other now (m; negative: the gap between them), and
        the two capsules nearest each other. Measured on the shapes, so it reads the same
        whether the arms' contact is modelled or they pass through each other."""
        deepest = (-ARM_GAP_SEARCH_M, "", "")
        scratch = np.zeros(6)
        for g, h in self._arm_pairs:
            dist = mujoco.mj_geomDistance(self.model, self.data, g, h, ARM_GAP_SEARCH_M, scratch)
            if -dist > deepest[0]:
                deepest = (-float(dist), self.model.geom(g).name, self.model.geom(h).name)
        return deepest

    def torso_offset_m(self) -> float:
        """How far the torso has moved back from where the person stood."""
        return float(self.data.qpos[self._torso_qadr]) if self._torso_qadr >= 0 else 0.0
