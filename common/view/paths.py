"""The entity tree of the view and the colours it is drawn in, shared by bridge and layout."""

from __future__ import annotations

from typing import Final

PRESSURE: Final = "chest/pressure"
PRESSURE_TRUE: Final = "chest/pressure/true"
MIC: Final = "chest/mic"
MIC_TRUE: Final = "chest/mic/true"
PROBABILITIES: Final = "gestures/probabilities"

LANES: Final = "lanes"
# numbered: the lanes view sorts its lanes by name
LANE_TRUE: Final = "lanes/1_true_touch"
LANE_DETECTED: Final = "lanes/2_detected"
LANE_ROBOT: Final = "lanes/3_robot_gesture"
LANE_CONTACT: Final = "lanes/4_contact"
LANE_BEHAVIOR: Final = "lanes/5_behavior"
LANE_ARMS: Final = "lanes/6_arms"
LANE_USER: Final = "lanes/7_user"
LANE_VISITOR: Final = "lanes/8_visitor"
GESTURE_LANES: Final = (LANE_DETECTED, LANE_ROBOT)

ANGLES: Final = "arms/angles"
TORQUES: Final = "arms/torques"
TORQUE_LIMITS: Final = "arms/torques/limits"

WORLD: Final = "world"
USER_3D: Final = "world/user"

CAMERA: Final = "camera"
DEPTH: Final = "camera/depth"
USER_BOX: Final = "camera/user"
PREVIEW: Final = "preview"

LOG: Final = "log"
LOG_BEHAVIOR: Final = "log/behavior"
LOG_SPEECH: Final = "log/speech"
LOG_ARMS: Final = "log/arms"
LOG_COMMANDS: Final = "log/arms/commands"
LOG_CONTACT: Final = "log/perception"
LOG_SERVICES: Final = "log/services"
LOG_SIM: Final = "log/sim"


def angles(arm: str) -> str:
    return f"{ANGLES}/{arm}"


def torques(arm: str) -> str:
    return f"{TORQUES}/{arm}"


ARMS_3D: Final = "world/arms"
JOINTS_3D: Final = "world/arms/joints"


Rgb = tuple[int, int, int]
GESTURE_COLORS: Final[dict[str, Rgb]] = {
    "hold": (188, 189, 34),
    "rub": (31, 119, 180),
    "pat": (44, 160, 44),
    "squeeze": (214, 39, 40),
}
"""One colour per class everywhere: spans on the signals, lanes, probabilities."""
TRUE_COLORS: Final[dict[str, Rgb]] = {
    **GESTURE_COLORS,
    "squeeze-rub": (148, 103, 189),
    "squeeze-pat": (140, 86, 75),
}
"""The simulator's true labels: the four classes and the paper's two combined gestures."""
ACTION_LABELS: Final[dict[str, str]] = {"shift": "hold", "regrip": "hold"}
"""True actions without a label of their own: accidents during a hold (sim/touch/labels.py)."""
ACTION_COLORS: Final[dict[str, Rgb]] = {
    **TRUE_COLORS,
    "shift": (140, 140, 140),
    "regrip": (90, 90, 90),
}
ARM_COLORS: Final[dict[str, Rgb]] = {"left": (255, 127, 14), "right": (148, 103, 189)}
JOINT_COLORS: Final = (
    (31, 119, 180),
    (255, 127, 14),
    (44, 160, 44),
    (214, 39, 40),
    (148, 103, 189),
    (140, 86, 75),
)
SIGNAL_COLOR: Final[Rgb] = (215, 215, 215)
LIMIT_COLORS: Final[dict[float, Rgb]] = {20.0: (230, 160, 0), 40.0: (200, 0, 0)}
"""The paper's lean-back release thresholds: 20 Nm in a plain embrace, 40 Nm in a gesture."""
