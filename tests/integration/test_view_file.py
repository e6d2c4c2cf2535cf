"""``huggiebot view --file X.mcap --save Y.rrd`` as a real process, read back by Rerun's tools.

A few seconds of a hug written with the recorder's own writer: chest samples, the true touch,
detected gestures, a depth frame, the person, arm states, behavior states and a decision,
speech, an arm event, a liveliness change and one undecodable payload. The .rrd must pass
``rerun rrd verify`` and hold the view's entities (``rerun rrd print``); the MCAP must open in
Rerun's own MCAP reader (``rerun mcap info``), a reader we did not write.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from common.fields import Scalar
from common.messages import (
    GESTURES,
    ArmEvent,
    ArmState,
    BehaviorDecision,
    BehaviorState,
    ChestSample,
    DepthFrame,
    GestureEstimate,
    Message,
    SimTruth,
    Speech,
)
from common.recording import (
    LIVELINESS,
    NS,
    Record,
    RecordingWriter,
    classify,
    liveliness_payload,
)
from tests.helpers.procs import Procs
from tests.helpers.sample_messages import sample_message

pytestmark = pytest.mark.service

RERUN = str(Path(sys.executable).parent / "rerun")
T0 = 1_800_000_000.0
ROOT = "huggiebot/huggie/"


def _hug() -> list[tuple[str, Message]]:
    out: list[tuple[str, Message]] = []
    touches = [(0.5, "hold"), (1.5, "squeeze"), (2.5, "pat"), (3.5, "idle")]
    for t, action in touches:
        fields: dict[str, Scalar] = {"action": action, "contact": action != "idle", "since": T0 + t}
        out.append(("sim/truth", SimTruth(seq=len(out), t=T0 + t, label="touch", fields=fields)))
    for i in range(180):  # 4 s at 45 Hz
        t = T0 + i / 45
        pa = 100_800.0 + (900.0 if 1.5 <= i / 45 < 2.5 else 200.0)
        out.append(("chest/sample", ChestSample(seq=i, t=t, pressure_pa=pa, mic=100 + i % 50)))
        if i % 10 == 9:
            label = "squeeze" if 1.6 <= i / 45 < 2.6 else "hold"
            p = tuple(0.7 if g == label else 0.1 for g in GESTURES)
            est = GestureEstimate(
                seq=i,
                t=t,
                window_end_seq=i,
                label=label,
                probabilities=p,
                latency_ms=4.0,
                gap=False,
            )
            out.append(("perception/gesture", est))
    for i in range(80):  # 20 Hz
        angles = np.array([[90.0, 200.0 + i / 8, 150.0, 0.0, 10.0, 0.0]] * 2)
        angles[1] = np.mod(360.0 - angles[0], 360.0)
        torques = np.full((2, 6), 2.0 + (i % 20))
        state = ArmState(
            seq=i, t=T0 + i / 20, phase="embraced", angles_deg=angles, torques_nm=torques
        )
        out.append(("arms/state", state))
    depth = np.full((90, 160), 2500, dtype=np.uint16)
    out.append(
        ("camera/depth", DepthFrame(seq=1, t=T0, depth_mm=depth, fx=81.4, fy=81.4, cx=80, cy=45))
    )
    person = sample_message(
        "vision/user", 1, T0, distance_m=0.6, height_m=1.71, bbox=(50, 10, 60, 80)
    )
    out.append(("vision/user", person))
    for t, name in ((0.2, "hugging"), (3.8, "releasing")):
        out.append(("behavior/state", BehaviorState(seq=1, t=T0 + t, state=name, reason="test")))
    decision = BehaviorDecision(
        seq=1,
        t=T0 + 1.8,
        index=1,
        trigger="squeeze",
        mode="modal",
        probabilities=(0.0, 0.1, 0.09, 0.81),
        draw=0.5,
        chosen="squeeze",
        excluded=(),
    )
    out.append(("behavior/decision", decision))
    out.append(("behavior/say", Speech(seq=1, t=T0, text="Can I have a hug, please?")))
    event = ArmEvent(
        seq=1, t=T0 + 1.9, command_id="c1", kind="gesture_started", detail={"gesture": "squeeze"}
    )
    out.append(("arms/event", event))
    return sorted(out, key=lambda km: km[1].t)


def _write(path: Path) -> None:
    writer = RecordingWriter(path, {"robot": "huggie"})
    writer.write(
        Record(
            ROOT + "alive/vision",
            LIVELINESS,
            int(T0 * NS),
            int(T0 * NS),
            0,
            liveliness_payload(True),
        )
    )
    for key, msg in _hug():
        writer.write(classify(ROOT + key, msg.encode(), round((msg.t + 0.01) * NS)))
    writer.write(classify(ROOT + "chest/sample", b"\x93garbage", int((T0 + 4) * NS)))
    writer.close({"note": "test"})


def _rerun(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([RERUN, *args], capture_output=True, text=True, timeout=30, check=False)


def test_a_recording_becomes_an_rrd_that_rerun_verifies(procs: Procs, tmp_path: Path) -> None:
    mcap, rrd = tmp_path / "hug.mcap", tmp_path / "hug.rrd"
    _write(mcap)
    view = procs.huggiebot("view", "--file", str(mcap), "--save", str(rrd), name="view")
    assert view.wait(timeout=60) == 0, view.stderr()[-3000:]
    assert "undecodable skipped" in view.stderr()

    verified = _rerun("rrd", "verify", str(rrd))
    assert verified.returncode == 0, verified.stdout + verified.stderr
    printed = _rerun("rrd", "print", str(rrd))
    assert printed.returncode == 0, printed.stderr
    for entity in (
        "/chest/pressure/true",
        "/chest/mic",
        "/lanes/1_true_touch",
        "/lanes/2_detected",
        "/lanes/3_robot_gesture",
        "/gestures/probabilities",
        "/arms/torques/left",
        "/arms/torques/limits",
        "/arms/angles/right",
        "/world/arms",
        "/camera/depth",
        "/camera/user",
        "/log/behavior",
        "/log/services",
    ):
        assert entity in printed.stdout, entity

    info = _rerun("mcap", "info", str(mcap))
    assert info.returncode == 0, info.stdout + info.stderr
    assert "huggiebot/huggie/chest/sample" in info.stdout
