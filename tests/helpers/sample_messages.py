"""One real, valid message for each key the robot publishes, for tests and benchmarks.

``sample_message(key, seq, t, **fields)`` gives the kind the key carries, with plausible (not
meaningful) values; ``fields`` replaces any of them.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from common import messages as m


def _default(key: str, seq: int, t: float) -> m.Message:
    z = np.zeros((2, 6))
    v = np.zeros(6)
    if key == "chest/sample":
        return m.ChestSample(seq=seq, t=t, pressure_pa=100_800.0, mic=5)
    if key == "chest/status":
        return m.SensorStatus(
            seq=seq,
            t=t,
            port="/dev/x",
            connected=True,
            rate_hz=45.0,
            rate_low=False,
            rate_high=False,
            samples=seq,
            parse_errors={},
        )
    if key == "vision/user":
        return m.UserObservation(
            seq=seq,
            t=t,
            present=True,
            track_id=1,
            distance_m=2.0,
            height_m=1.7,
            speed_mps=0.0,
            approaching=False,
            in_personal_space=True,
            bbox=(1, 2, 3, 4),
        )
    if key == "perception/gesture":
        return m.GestureEstimate(
            seq=seq,
            t=t,
            window_end_seq=seq,
            label="hold",
            probabilities=(0.9, 0.05, 0.03, 0.02),
            latency_ms=0.3,
            gap=False,
        )
    if key == "arms/state":
        return m.ArmState(seq=seq, t=t, phase="rest", angles_deg=z, torques_nm=z)
    if key.endswith("/feedback"):
        arm = key.split("/")[2]
        return m.JointFeedback(seq=seq, t=t, arm=arm, angles_deg=v, velocities_dps=v, torques_nm=v)
    if key.endswith("/command"):
        return m.JointCommand(seq=seq, t=t, arm=key.split("/")[2], velocities_dps=v)
    if key == "sim/truth":
        return m.SimTruth(seq=seq, t=t, label="arms", fields={"touches": True, "force_n": 1.0})
    if key == "sim/person":
        return m.SimPerson(
            seq=seq, t=t, present=True, girth_m=1.0, height_m=1.7, gap_m=0.0, lean_n=0.0
        )
    if key.startswith("heartbeat/"):
        return m.Heartbeat(seq=seq, t=t, service=key.split("/")[1], handled=seq)
    return m.ServiceStatus(
        seq=seq,
        t=t,
        service=key.split("/")[1],
        state="running",
        uptime_s=1.0,
        received=seq,
        published=seq,
        dropped_invalid=0,
        dropped_overflow=0,
        handler_errors=0,
        detail={},
    )


def sample_message(key: str, seq: int, t: float, **fields: Any) -> Any:
    """A message of the kind ``key`` (relative to the robot) carries."""
    msg = _default(key, seq, t)
    return dataclasses.replace(msg, **fields) if fields else msg  # type: ignore[type-var]
