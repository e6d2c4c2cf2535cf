"""`huggiebot sim` on the secure bus, and record and replay through the bus on its recording.

One run, ``huggiebot sim --secure --record`` (the ``simulated_hug`` fixture; these tests are
its only users, so one pytest worker runs it once): the launcher hugs a visitor with every
service a client of the router and stops cleanly (the first test); then a replay puts the
recorded bytes again: recorded once more, they come back the same, in the same order; a
recorder killed outright leaves a file readable up to its last chunk; and live perception and
behavior fed with the recorded sensor, vision and arms make the recorded decisions, at 1x and
at 5x.
"""

from __future__ import annotations

import re
import signal
from pathlib import Path
from typing import Any

import pytest

from common.messages import BehaviorDecision, BehaviorState, UserObservation
from common.recording import LIVELINESS, NS, Record, read_info, read_records
from tests.conftest import SimulatedHug
from tests.helpers.procs import Procs, free_port, loopback_env, processes, wait_until

pytestmark = pytest.mark.robot

WINDOW = (12.0, 20.0)  # seconds of the recording replayed for the round trip
DECISION_KEY = "huggiebot/huggie/behavior/decision"


def test_the_simulated_robot_hugs_a_visitor_on_the_secure_bus_and_stops_cleanly(
    simulated_hug: SimulatedHug,
) -> None:
    """Every service is a client of a router with mutual TLS and the access table, so if the
    table lacked a key some service needs, no hug would happen. (The open default bus runs the
    whole robot in the fault-injection suite; the sim training its own model when it has none,
    in the fresh-machine test.)"""
    sim = simulated_hug
    assert sim.code == 0, sim.stderr[-3000:]
    err = sim.stderr
    assert sim.model.exists() and sim.recording.exists()
    assert "world:" in err and "hugging: the arms closed" in err, err[-3000:]
    done = re.search(r"simulation stopped after (\d+) visitor\(s\) and (\d+) hug\(s\)", err)
    assert done and int(done.group(2)) >= 1, err[-3000:]
    rates = [float(m.group(1)) for m in re.finditer(r"chest ([\d.]+) Hz", sim.stdout)]
    assert rates and 40 <= sorted(rates)[len(rates) // 2] <= 50, sim.stdout[-2000:]
    assert "robot: closing" in sim.stdout or "robot: embraced" in sim.stdout
    assert "Traceback" not in err
    assert "secure bus: mutual TLS" in err
    everyone = "up: arms,arms-sim,behavior,console,face,perception,router,sensor,sim,vision"
    assert everyone in sim.stdout, sim.stdout[-2000:]
    logs = re.search(r"logs kept in (\S+)", err)
    assert logs, err[-2000:]
    for log in Path(logs.group(1)).glob("*.log"):
        text = log.read_text()
        assert "mutual TLS as" in text or log.stem == "router", log
        assert "not among" not in text and "Traceback" not in text, (log, text[-2000:])
    face = (Path(logs.group(1)) / "face.log").read_text()  # it heard behavior on the router
    assert re.search(r"speech( \([^)]*\))?: Can I have a hug, please\?", face), face[-2000:]


def _records(path: Path, keep: Any = None) -> list[Record]:
    return list(read_records(path, keep=keep, note=lambda _m: None))


def _decisions(path: Path) -> list[tuple[Any, ...]]:
    out = []
    for r in _records(path, keep=lambda k: k == DECISION_KEY):
        m = r.message()
        assert isinstance(m, BehaviorDecision)
        out.append((m.index, m.trigger, m.mode, m.probabilities, m.draw, m.chosen, m.excluded))
    return out


def _span(path: Path, decisions: int) -> tuple[float, float]:
    """Seconds into the recording from just before the visitor walks into personal space (a
    behavior that starts with someone there waits for them to leave) to a second after the
    ``decisions``-th decision: the part the decisions test replays (the rest is waiting)."""
    records = _records(path)
    t0, outside = records[0].log_ns, records[0].log_ns
    for r in records:
        m = r.message()
        if isinstance(m, UserObservation) and not m.in_personal_space:
            outside = r.log_ns
        if isinstance(m, BehaviorState) and m.state == "inviting":
            break
    last = [r.log_ns for r in records if r.key == DECISION_KEY][:decisions][-1]
    return max(0.0, (outside - t0) / NS - 0.5), (last - t0) / NS + 1.0


def _recorder(procs: Procs, out: Path, *what: str, name: str = "record") -> Any:
    rec = procs.huggiebot("record", *what, "-o", str(out), "--quiet", name=name)
    rec.wait_for_output(r"recording huggiebot/", timeout=20)
    return rec


def test_the_recording_holds_the_whole_hug_and_lost_nothing(simulated_hug: SimulatedHug) -> None:
    assert simulated_hug.code == 0, simulated_hug.stderr[-3000:]
    info = read_info(simulated_hug.recording)
    assert info.complete and info.duration_s > 30
    kinds = {c.kind for c in info.channels}
    assert {"chest_sample", "depth_frame", "arm_state", "behavior_decision", LIVELINESS} <= kinds
    end = info.metadata["huggiebot.summary"]
    assert end["dropped_by_recorder"] == "0" and end["undecodable"] == "0", end
    missing = dict(kv.split("=") for kv in end["missing_per_key"].split(";") if kv)
    # The world's first puts race the router's news of the recorder's subscription; nothing
    # the robot's services publish may be missing.
    world = {"huggiebot/huggie/sim/person", "huggiebot/huggie/sim/truth"}
    assert set(missing) <= world and all(int(n) <= 3 for n in missing.values()), end
    assert info.metadata["huggiebot.recording"]["robot"] == "huggie"
    assert len(_decisions(simulated_hug.recording)) >= 3


def test_a_replay_recorded_again_is_the_same_and_a_killed_recorder_leaves_a_readable_file(
    simulated_hug: SimulatedHug, tmp_path: Path
) -> None:
    start, end = WINDOW
    with processes(tmp_path, loopback_env(free_port())) as procs:
        again = _recorder(procs, tmp_path / "again.mcap")
        lean = _recorder(procs, tmp_path / "lean.mcap", "--exclude", "camera/*", name="lean")
        killed = _recorder(procs, tmp_path / "killed.mcap", "--flush", "0.5", name="killed")
        replay = procs.huggiebot(
            "replay",
            str(simulated_hug.recording),
            "--keep-time",
            "--start",
            str(start),
            "--end",
            str(end),
            "--speed",
            "2",
            "--quiet",
            name="replay",
        )
        wait_until(lambda: (tmp_path / "killed.mcap").stat().st_size > 2_000_000, timeout=30)
        killed.signal(signal.SIGKILL)
        assert replay.wait(timeout=60) == 0, replay.stderr()[-2000:]
        for recorder in (again, lean):
            recorder.signal(signal.SIGINT)
            assert recorder.wait(timeout=30) == 0, recorder.stderr()[-2000:]

    first = simulated_hug.recording
    t0 = _records(first)[0].log_ns
    window = [
        r for r in _records(first) if start <= (r.log_ns - t0) / NS <= end and r.kind != LIVELINESS
    ]
    replayed = [r for r in _records(tmp_path / "again.mcap") if r.kind != LIVELINESS]
    assert len(window) > 1000
    assert [(r.key, r.payload) for r in replayed] == [(r.key, r.payload) for r in window]
    depth = "huggiebot/huggie/camera/depth"
    assert any(r.key == depth for r in replayed)
    lean_records = [r for r in _records(tmp_path / "lean.mcap") if r.kind != LIVELINESS]
    assert [r.key for r in lean_records] == [r.key for r in replayed if r.key != depth]
    assert (
        read_info(tmp_path / "lean.mcap").metadata["huggiebot.recording"]["exclude"] == "camera/*"
    )

    cut = _records(tmp_path / "killed.mcap")
    assert not read_info(tmp_path / "killed.mcap").complete
    assert 0 < len([r for r in cut if r.kind != LIVELINESS]) < len(replayed)
    messages = [r for r in cut if r.kind != LIVELINESS]
    assert [(r.key, r.payload) for r in messages] == [
        (r.key, r.payload) for r in window[: len(messages)]
    ]


@pytest.mark.parametrize("speed", [1, 5])
def test_live_perception_and_behavior_on_a_replay_make_the_recorded_decisions(
    simulated_hug: SimulatedHug, tmp_path: Path, speed: int
) -> None:
    """The recording, from the visitor's walk-in to the third decision at 1x (to keep the
    suite short) and the eighth at 5x, stands in for the sensor, vision and the arms; perception and
    behavior run live (behavior with the recorded run's seed). The replay restamps the
    messages so the first is now (the default). At 5x they run ahead of the wall clock, so the
    services take them (max_skew_s 0); and what a live service does on the wall clock (its
    status period, the time it takes to classify a window) is scaled: behavior's watchdogs
    count in message time. Not every decision at 5x: a gesture estimate and the 1.5 s
    proactive timer that fall within a few milliseconds of message time can come in either
    order there (seen once: decision 11 of 15 proactive live, a discrete rub recorded), so the
    longer the replay, the likelier one trigger is taken for the other."""
    recorded = _decisions(simulated_hug.recording)[: 3 if speed == 1 else 8]
    assert len(recorded) >= 3, "the simulated hug made fewer than 3 decisions"
    env = {**loopback_env(free_port()), "HUGGIEBOT_BEHAVIOR_SEED": str(simulated_hug.seed)}
    start, end = _span(simulated_hug.recording, len(recorded))
    replay_args = ["--as", "sensor,vision,arms", "--exclude", "driver/**", "--exclude"]
    replay_args += ["arms/state", "--exclude", "vision/preview", "--speed", str(speed)]
    replay_args += ["--start", f"{start:.3f}", "--end", f"{end:.3f}"]
    if speed != 1:  # what runs on the wall clock, scaled (docs/recording.md)
        env["HUGGIEBOT_RUNTIME_MAX_SKEW_S"] = "0"
        env["HUGGIEBOT_BEHAVIOR_TICK_HZ"] = str(20 * speed)
        env["HUGGIEBOT_BEHAVIOR_HEARTBEAT_STALE_S"] = str(0.5 * speed)
    with processes(tmp_path, env) as procs:
        fast_status = {"HUGGIEBOT_RUNTIME_STATUS_PERIOD_S": str(0.5 / speed)}
        perception = procs.huggiebot(
            "perception", "--model", str(simulated_hug.model), name="perception", env=fast_status
        )
        behavior = procs.huggiebot("behavior", name="behavior")
        for proc in (perception, behavior):
            proc.wait_for_output(r"bus open", timeout=30)
        live = _recorder(procs, tmp_path / "live.mcap", "behavior/decision")
        replay = procs.huggiebot(
            "replay", str(simulated_hug.recording), *replay_args, "--quiet", name="replay"
        )
        assert replay.wait(timeout=90) == 0, replay.stderr()[-2000:]
        live.signal(signal.SIGINT)
        assert live.wait(timeout=30) == 0
    made = _decisions(tmp_path / "live.mcap")
    assert made == recorded, (
        f"recorded {len(recorded)}, live {len(made)}\n{behavior.stderr()[-3000:]}"
    )
