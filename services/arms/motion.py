"""A jerk-limited reference that moves every joint toward its target, online.

The paper's arms jerked on repeated small moves; here every joint's reference has bounded
velocity, acceleration and jerk, whatever the targets do. Each control step it brakes as
late as it can: the speed allowed at distance d from the target is the one from which a
jerk-limited stop (accel ramping to -A at rate J, then held) ends exactly there, and the
acceleration follows that speed through the jerk bound. The velocity limit is per joint, so
a move can be scaled to make all joints arrive together (a straight line in joint space).
"""

from __future__ import annotations

import numpy as np

from services.arms.limits import SHAPE, VELOCITY_LIMITS, Pose

SETTLED_DEG = 0.005
SETTLED_DPS = 0.05
BLEND_DEG = 3.0
"""A waypoint this close blends into the next."""


def wrap_deg(delta: Pose) -> Pose:
    """An angle difference folded into [-180, 180)."""
    out: Pose = np.mod(delta + 180.0, 360.0) - 180.0
    return out


CONTINUOUS = np.array([True, False, False, True, True, True])
"""Joints that turn without end: their differences are taken the short way round."""


def joint_delta(target: Pose, current: Pose) -> Pose:
    """target - current, the short way round on the continuous joints."""
    delta = target - current
    delta[:, CONTINUOUS] = wrap_deg(delta[:, CONTINUOUS])
    return delta


class JerkLimitedReference:
    """Position, velocity and acceleration of each joint's reference; call ``step`` at dt."""

    def __init__(self, start: Pose, accel: float, jerk: float) -> None:
        self.p = start.astype(np.float64).copy()
        self.v = np.zeros(SHAPE)
        self.a = np.zeros(SHAPE)
        self.target = self.p.copy()
        self.vmax = np.zeros(SHAPE)
        self.accel = accel
        self.jerk = jerk

    def reset(self, at: Pose, mask: np.ndarray | None = None) -> None:
        """Put the reference at ``at``, standing still (where ``mask``, else everywhere)."""
        m = np.ones(SHAPE, dtype=bool) if mask is None else mask
        self.p[m] = at[m]
        self.target[m] = at[m]
        self.v[m] = 0.0
        self.a[m] = 0.0

    def go(self, target: Pose, speed: Pose, synchronise: bool = True) -> None:
        """Head for ``target`` at up to ``speed`` per joint; with ``synchronise`` every joint of
        an arm is slowed so that they all arrive together."""
        delta = joint_delta(target, self.p)
        self.target = self.p + delta
        vmax = np.array(speed, dtype=np.float64) * np.ones(SHAPE)
        if synchronise:
            dist = np.abs(delta)
            longest = dist.max(axis=1, keepdims=True)
            scale = np.divide(dist, longest, out=np.ones(SHAPE), where=longest > 1e-9)
            vmax = np.maximum(vmax * scale, 0.5)
        self.vmax = vmax

    def remaining(self) -> Pose:
        return self.target - self.p

    def near(self, within_deg: float, mask: np.ndarray) -> bool:
        """Every joint in ``mask`` is within ``within_deg`` of its target (a waypoint blends
        into the next from there)."""
        return bool((np.abs(self.remaining()) <= within_deg)[mask].all())

    def settled(self, mask: np.ndarray | None = None) -> bool:
        """Every joint (in ``mask``) is at its target and standing still."""
        m = np.ones(SHAPE, dtype=bool) if mask is None else mask
        done = (np.abs(self.target - self.p) <= SETTLED_DEG) & (np.abs(self.v) <= SETTLED_DPS)
        return bool(done[m].all())

    def step(self, dt: float) -> None:
        """Advance one control period: pick, per joint, the largest jerk after which a
        hardest-possible stop still ends at (not beyond) the target."""
        active = (self.p != self.target) | (self.v != 0) | (self.a != 0)
        if not active.any():
            return
        a_max, j_max = self.accel, self.jerk
        e = (self.target - self.p)[active]
        sign = np.where(e != 0, np.sign(e), 1.0)
        dist, v, a = np.abs(e), self.v[active] * sign, self.a[active] * sign
        # candidate jerks, largest first, and the one that brings the acceleration to zero
        zeroing = np.clip(-a / dt, -j_max, j_max)
        u = np.concatenate([_JERK_STEPS[:, None] * j_max * np.ones((1, e.size)), zeroing[None]])
        u = -np.sort(-u, axis=0)
        a1 = np.clip(a + u * dt, -a_max, a_max)
        v1 = v + 0.5 * (a + a1) * dt
        dp = v * dt + (a / 3.0 + a1 / 6.0) * dt * dt
        coast = v1 + np.maximum(a1, 0.0) ** 2 / (2.0 * j_max)
        vmax = self.vmax[active]
        ok = (coast <= vmax + 1e-9) & (stop_distance(v1, a1, a_max, j_max) <= dist - dp + 1e-9)
        choice = np.where(ok.any(axis=0), ok.argmax(axis=0), len(u) - 1)
        cols = np.arange(e.size)
        a_before = self.a.copy()
        self.p[active] += sign * dp[choice, cols]
        self.v[active] = sign * v1[choice, cols]
        self.v = np.clip(self.v, -VELOCITY_LIMITS, VELOCITY_LIMITS)
        self.a[active] = sign * a1[choice, cols]
        # Snap onto the target once there; dropping the old acceleration to zero in this one
        # step is itself within the jerk bound.
        near = (np.abs(self.target - self.p) <= SETTLED_DEG) & (np.abs(self.v) <= SETTLED_DPS)
        near &= np.abs(a_before) <= j_max * dt
        self.p[near] = self.target[near]
        self.v[near] = 0.0
        self.a[near] = 0.0


_JERK_STEPS = np.linspace(1.0, -1.0, 17)


def _advance(v: Pose, a: Pose, jerk: Pose | float, t: Pose) -> tuple[Pose, Pose, Pose]:
    """Displacement, velocity and acceleration after ``t`` at constant ``jerk``."""
    return (
        v * t + 0.5 * a * t * t + jerk * t**3 / 6.0,
        v + a * t + 0.5 * jerk * t * t,
        a + jerk * t,
    )


def stop_distance(v: Pose, a: Pose, a_max: float, j_max: float) -> Pose:
    """How far a joint moving at ``v`` (toward positive) with acceleration ``a`` travels
    before it stands still, braking as hard as the acceleration and jerk bounds allow."""
    v = np.asarray(v, dtype=np.float64)
    a = np.asarray(a, dtype=np.float64)
    # Braking already harder than needed: releasing it stops the joint on the way.
    overbraked = (a < 0) & (v <= a * a / (2.0 * j_max))
    disc = np.maximum(a * a - 2.0 * j_max * v, 0.0)
    t_a = np.where(overbraked, (-a - np.sqrt(disc)) / j_max, 0.0)
    d_a = _advance(v, a, j_max, t_a)[0]
    # Otherwise: ramp down to the peak deceleration, hold it if needed, ramp back to zero.
    peak = -np.sqrt(np.maximum(a * a / 2.0 + v * j_max, 0.0))
    peak = np.maximum(peak, -a_max)
    t1 = np.maximum(a - peak, 0.0) / j_max
    d1, v1, _ = _advance(v, a, -j_max, t1)
    t3 = -peak / j_max
    dv3 = -peak * peak / (2.0 * j_max)
    t2 = np.maximum((v1 + dv3) / np.maximum(-peak, 1e-12), 0.0)
    d2 = v1 * t2 + 0.5 * peak * t2 * t2
    v2 = v1 + peak * t2
    d3 = _advance(v2, peak, j_max, t3)[0]
    regular = d1 + d2 + d3
    out: Pose = np.where(v <= 0, np.minimum(regular, 0.0), np.where(overbraked, d_a, regular))
    return out
