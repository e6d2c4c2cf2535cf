"""The arms service's settings (section ``[arms]``, environment ``HUGGIEBOT_ARMS_<FIELD>``).

The paper publishes the model users' heights, the 20° right-arm offset and the release
thresholds; it does not publish the shoulder-lift angles, the stop thresholds, the speeds or
the watchdog. Those defaults are ours, chosen on the simulated arms; docs/arms.md says why.
"""

from __future__ import annotations

from dataclasses import dataclass

from common.config import ConfigError, setting
from common.options import Option


@dataclass(frozen=True)
class ArmsSettings:
    rate_hz: float = setting(100.0, "control loop rate (the JACO driver's 100 Hz)", lo=10, hi=500)
    cruise_dps: float = setting(
        20.0, "fixed angular velocity of the embrace and other moves, deg/s", lo=1, hi=36
    )
    accel_dps2: float = setting(60.0, "acceleration bound of every move, deg/s^2", lo=1, hi=1000)
    jerk_dps3: float = setting(300.0, "jerk bound of every move, deg/s^3", lo=1, hi=100_000)
    release_accel_dps2: float = setting(
        150.0, "acceleration bound when opening to let someone go, deg/s^2", lo=1, hi=1000
    )
    release_jerk_dps3: float = setting(
        3000.0, "jerk bound when opening to let someone go, deg/s^3", lo=1, hi=100_000
    )
    position_gain: float = setting(
        15.0, "1/s: position error fed back onto the velocity command", lo=0, hi=100
    )
    theta_min_deg: float = setting(
        138.0, "Eq. 2: left shoulder lift (joint 1) for the short model user", lo=0, hi=360
    )
    theta_max_deg: float = setting(
        172.0, "Eq. 2: left shoulder lift (joint 1) for the tall model user", lo=0, hi=360
    )
    h_min_m: float = setting(1.40, "Eq. 2: height of the short model user, m", lo=0.5, hi=2.5)
    h_max_m: float = setting(1.93, "Eq. 2: height of the tall model user, m", lo=0.5, hi=2.5)
    right_lift_offset_deg: float = setting(
        20.0, "the right arm's shoulder lift sits this much above the left's", lo=-60, hi=60
    )
    default_height_m: float = setting(
        1.66, "height used when the embrace command carries none, m", lo=0.5, hi=2.5
    )
    stop_shoulder_nm: float = setting(
        6.0, "shoulder flexion (joint 2) stops when its 3-reading mean passes this, Nm", lo=0.5
    )
    stop_elbow_nm: float = setting(
        6.0, "elbow flexion (joint 3) stops when its 3-reading mean passes this, Nm", lo=0.5
    )
    stop_window: int = setting(3, "torque readings averaged for the contact stop", lo=1, hi=50)
    arm_clearance_m: float = setting(
        0.005,
        "while closing, a joint whose next step inward would leave the two arms closer than "
        "this stops there (around slim people the hands reach the other arm), m (0: off)",
        lo=0.0,
        hi=0.1,
    )
    arm_lookahead_deg: float = setting(
        1.5,
        "how far ahead inward each closing joint is checked against arm_clearance_m, deg",
        lo=0.1,
        hi=10,
    )
    arm_pass_offset_deg: float = setting(
        25.0,
        "the two arms' lifts lie this much further apart than the paper's "
        "right_lift_offset_deg, so the left hand passes under the right forearm instead of "
        "meeting it behind the person's back (the right arm higher for short users, the "
        "left lower for tall ones), deg (0: the paper's pose; docs/arms.md)",
        lo=0.0,
        hi=60,
    )
    final_offset_deg: float = setting(
        0.0, "a stopped joint's new target lies this far further inward, deg", lo=-5, hi=5
    )
    release_nm: float = setting(
        20.0, "one torque reading above this opens the arms (plain embrace), Nm", lo=1
    )
    release_gesture_nm: float = setting(
        40.0,
        "no joint's lean-back threshold is ever above this, gestures included (the paper's), Nm",
        lo=1,
    )
    raise_rub_nm: float = setting(
        2.0,
        "a rub raises the lean-back threshold this much at the height of its swing, Nm",
        lo=0,
        hi=40,
    )
    raise_pat_nm: float = setting(
        4.0,
        "a pat raises the lean-back threshold this much at the height of its swing, Nm",
        lo=0,
        hi=40,
    )
    raise_squeeze_nm: float = setting(
        6.0,
        "a squeeze (fixed, or a held one while it tightens) raises the lean-back threshold "
        "this much at the height of its swing, Nm",
        lo=0,
        hi=40,
    )
    raise_gap_s: float = setting(
        0.5,
        "two raised (gesture) threshold windows are at least this far apart, s",
        lo=0.0,
        hi=10,
    )
    squeeze_settle_s: float = setting(
        0.4,
        "after a held squeeze has tightened, its torque settles this long before it is taken, s",
        lo=0.05,
        hi=5,
    )
    squeeze_margin_share: float = setting(
        0.7,
        "share of the plain hug's lean-back margin kept on top of a held squeeze's torque",
        lo=0.0,
        hi=1.0,
    )
    gesture_s: float = setting(2.0, "duration of each fixed gesture (rub, pat, squeeze), s", lo=0.1)
    squeeze_ramp_s: float = setting(
        0.6, "time the held squeeze takes to tighten and to ease off, s", lo=0.05, hi=5
    )
    watchdog_s: float = setting(
        1.0,
        "holding someone and no heartbeat or command from behavior for this long: open, s",
        lo=0.1,
        hi=60,
    )
    feedback_timeout_s: float = setting(
        0.2, "no joint feedback from an arm for this long is a fault, s", lo=0.02, hi=5
    )
    recover_s: float = setting(
        0.5,
        "after a fault, feedback must be fresh and plausible this long before the arms move, s",
        lo=0.0,
        hi=10,
    )
    tracking_fault_deg: float = setting(
        10.0,
        "a joint this far from where it is commanded to be, for tracking_fault_s, is a fault, deg",
        lo=1.0,
        hi=90,
    )
    tracking_fault_s: float = setting(
        0.3, "how long a tracking error may last before it is a fault, s", lo=0.0, hi=5
    )
    limit_margin_deg: float = setting(
        1.0, "targets keep this far inside the joint 2 and 3 ranges, deg", lo=0, hi=20
    )
    senders: tuple[str, ...] = setting(
        ("behavior",), "who may command the arms (the sender named in each ArmCommand)"
    )
    operators: tuple[str, ...] = setting(
        ("console", "operator"),
        "who may stop the arms and reset an emergency stop, on arms/operator (the sender named "
        "in the ArmCommand; none: only a restart of the arms ends an e-stop)",
    )
    command_max_age_s: float = setting(
        2.0,
        "a command stamped further than this from the arms' clock is refused as stale or "
        "replayed, s (0: off, for replays of old recordings)",
        lo=0.0,
        hi=3600,
    )


def check(s: ArmsSettings) -> ArmsSettings:
    """Rules between settings: a contact stop must never look like leaning back."""
    stop = max(s.stop_shoulder_nm, s.stop_elbow_nm)
    if stop >= s.release_nm:
        raise ConfigError(
            f"[arms] stop thresholds ({stop} Nm) must be below release_nm ({s.release_nm} Nm)"
        )
    if s.release_gesture_nm < s.release_nm:
        raise ConfigError("[arms] release_gesture_nm must not be below release_nm")
    if s.h_max_m <= s.h_min_m:
        raise ConfigError("[arms] h_max_m must be above h_min_m")
    return s


OPTIONS = (
    Option("--rate", "rate_hz", "control rate, Hz (default 100)"),
    Option("--watchdog", "watchdog_s", "behavior silence bound, s"),
)
"""The command line's two shortcuts; every other setting is in the file or the environment."""
