"""Malformed and poisonous payloads for every key a service reads.

Each is what a demanding tester (or a broken neighbour) would send: bytes that are not
msgpack, envelopes of the right kind with fields of the wrong shape (arrays as lists of
strings, a depth frame as nested lists of -1), and well-formed messages stamped far in the
future, which must be refused rather than obeyed or allowed to poison a service's clock.
"""

from __future__ import annotations

import time

import msgpack

from common.keys import Keys

GARBAGE = b"\xc1\xffnot msgpack at all\x00"
FUTURE_T = 1e10


def _pack(*fields: object) -> bytes:
    return bytes(msgpack.packb(list(fields), use_bin_type=True))


def payloads(keys: Keys) -> dict[str, list[bytes]]:
    """Key → payloads: one message of each bad kind on every key some service reads."""
    t = time.time()
    strings6 = ["x"] * 6
    zeros6 = [0.0] * 6
    out: dict[str, list[bytes]] = {
        keys.chest_sample: [
            _pack("chest_sample", 1, 1, t, "loud", 12),
            _pack("chest_sample", 1, 2, FUTURE_T, 100_900.0, 12),
        ],
        keys.chest_status: [
            _pack("sensor_status", 1, 1, t, "/dev/x", True, [1, 2], False, 5, {}),
            _pack("sensor_status", 1, 2, 9e10, "/dev/x", True, 45.0, False, 5, {}),
        ],
        keys.camera_depth: [
            _pack("depth_frame", 1, 1, t, [[-1] * 64] * 48, 380.0, 380.0, 32.0, 24.0),
            _pack("depth_frame", 1, 2, 1e11, [["x"] * 4] * 4, 380.0, 380.0, 2.0, 2.0),
        ],
        keys.vision_user: [
            _pack("user_observation", 1, 1, t, True, 1, "near", 1.7, 0.5, True, True, [0]),
        ],
        keys.perception_contact: [
            _pack("contact_event", 1, 1, t, "off", None, None),
            _pack("contact_event", 1, 2, FUTURE_T, False, None, None),
        ],
        keys.perception_gesture: [
            _pack("gesture_estimate", 1, 1, t, 5, "hug", [0.25] * 4, 1.0, False),
            _pack("gesture_estimate", 1, 2, t, 5, "rub", ["x"] * 4, 1.0, False),
        ],
        keys.arms_command: [
            _pack("arm_command", 2, 1, t, "behavior", "x", "explode", {}),
            _pack("arm_command", 2, 2, FUTURE_T, "behavior", "future-estop", "estop", {}),
            _pack("arm_command", 2, 3, t, "behavior", "x", "gesture", {"gesture": ["rub"]}),
            _pack("arm_command", 1, 4, t, "old-schema", "invite", {}),
        ],
        keys.arms_event: [
            _pack("arm_event", 1, 1, t, "x", "released", {"reason": [1]}),
            _pack("arm_event", 1, 2, FUTURE_T, "x", "fault", {"reason": "from the future"}),
        ],
        keys.heartbeat("behavior"): [
            _pack("heartbeat", 1, 1, t, "behavior", -5),
        ],
        keys.status("behavior"): [
            _pack("service_status", 2, 1, t, "behavior", "running", "long", 0, 0, 0, 0, 0, {}),
        ],
        keys.sim_person: [
            _pack("sim_person", 1, 1, t, True, ["wide"], 1.7, 0.0, 0.0),
        ],
        keys.behavior_say: [
            _pack("speech", 1, 1, t, ["Can I have a hug, please?"]),
        ],
        keys.behavior_wizard: [
            _pack("wizard_request", 1, 1, t, "release", ["op"]),
        ],
    }
    for arm in ("left", "right"):
        out[keys.driver_feedback(arm)] = [
            _pack("joint_feedback", 1, 1, t, arm, strings6, zeros6, zeros6),
            _pack("joint_feedback", 1, 2, t, arm, [float("nan")] * 6, zeros6, zeros6),
            _pack("joint_feedback", 1, 3, t, arm, [[1e308] * 6], zeros6, zeros6),
        ]
        out[keys.driver_command(arm)] = [
            _pack("joint_command", 1, 1, t, arm, strings6),
            _pack("joint_command", 1, 2, t, arm, [1e400] * 6),
        ]
    for bad in out.values():
        bad.append(GARBAGE)
    return out
