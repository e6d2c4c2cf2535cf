"""Fault injection on the whole simulated robot: whatever breaks, the person gets out.

One ``huggiebot sim --quick --no-camera`` runs every case in turn, each on a new visitor held
by the MuJoCo arms: for every service a SIGKILL, a SIGSTOP (frozen 2 s, shorter than the 3 s
lease, so its liveliness token stays), and an exception in its logic (SIGUSR1: every handler
raises; SIGUSR2: its worker thread's failpoint raises); one malformed or poisonous message on
every key any service reads; an e-stop; lost arm feedback (the simulated driver frozen). Each
case measures, from the simulator's contact forces, how long the person stayed held after the
fault (or, where nothing should happen to the hug, after their own wish to leave), and that
the next visitor is hugged.

No depth frames: "vision" here is vision's stand-in (sim/camera/stand_in.py), a real process
under vision's name and identity with a worker thread and its failpoint, so what behavior sees
of a vision killed, frozen or failing is what these cases do. Vision's own image work is not
in it: its bad frames are test_vision_service's, its failing thread test_vision_faults's, and
a hug through the real camera and vision is the ``simulated_hug`` run's (tests/conftest.py).

``HUGGIEBOT_FAULT_RESULTS=path.json`` writes every case's figures (benchmarks/fail_open_bench).

One file because the cases share one simulated robot, started once (it takes most of the
suite's time budget): splitting them would start it again for each file.
"""

from __future__ import annotations

import json
import os
import signal
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from common.messages import (
    ArmEvent,
    ArmState,
    Heartbeat,
    JointFeedback,
    ServiceStatus,
    SimPerson,
    SimTruth,
)
from tests.helpers import malformed
from tests.helpers.bus_probe import Probe
from tests.helpers.bus_send import Sender, behavior_command
from tests.helpers.procs import Procs, free_port, loopback_env, processes, wait_until
from tests.helpers.sim_rig import KEYS, Outcome, SimRig

pytestmark = pytest.mark.robot

FREE_BOUND_S = 3.0
"""What a test accepts as "freed at once" on a loaded machine (the target, 1.5 s, and the
measured figures are in docs/arms.md); the failures this suite exists for lasted 9-600 s."""
FREEZE_S = 2.0
UPRIGHT_M = 0.02
"""The torso this close to where the person stands counts as back (its spring settles it in
about 2 s after a lean-back)."""
RESULTS: list[Outcome] = []
STOPPED_WATCH_S = 8.0
"""How long the latched e-stop is watched: longer than behavior's fault hold (6 s), after which
it once sent the ``rest`` that re-armed the arms by itself."""


@pytest.fixture(scope="module")
def rig(tmp_path_factory: pytest.TempPathFactory, gesture_model: Path) -> Iterator[SimRig]:
    workdir = tmp_path_factory.mktemp("fail-open")
    port = free_port()
    with processes(workdir, loopback_env(port)) as procs:
        sim_rig = SimRig(procs, port, gesture_model)
        try:
            yield sim_rig
            _write_results()
        finally:
            sim_rig.close()


def _write_results() -> None:
    path = os.environ.get("HUGGIEBOT_FAULT_RESULTS")
    if path:
        Path(path).write_text(json.dumps([o.__dict__ for o in RESULTS], indent=1))


def _record(rig: SimRig, case: str, free_s: float, since: str, **notes: object) -> Outcome:
    outcome = Outcome(case, round(free_s, 3), since, rig.last_visitor, notes=dict(notes))
    RESULTS.append(outcome)
    return outcome


def _fault_case(rig: SimRig, case: str, inject: object) -> Outcome:
    """Wait for a hug, inject, and measure the time to free from the injection."""
    rig.wait_hugged()
    time.sleep(0.5)
    at = inject() if callable(inject) else float(str(inject))
    free_s = rig.wait_free(at)
    assert free_s <= FREE_BOUND_S, f"{case}: held {free_s:.2f} s after the fault"
    return _record(rig, case, free_s, "fault")


def _wish_case(rig: SimRig, case: str, inject: object) -> Outcome:
    """Wait for a hug, inject something that must not disturb it, then time the person's own
    way out: they are held until they want out, and let go at once then."""
    rig.wait_hugged()
    time.sleep(0.5)
    restarts = {c: rig.restarts(c) for c in ("sensor", "perception", "vision", "behavior", "arms")}
    if callable(inject):
        inject()
    wish = rig.wait_wish()
    early = [m for m in rig.arms_truth(wish - 30) if m.t < wish - 0.3]
    assert early and int(early[-1].fields.get("touches") or 0) > 0, f"{case}: let go early"
    free_s = rig.wait_free(wish)
    assert free_s <= FREE_BOUND_S, f"{case}: held {free_s:.2f} s after they wanted out"
    after = {c: rig.restarts(c) for c in restarts}
    assert after == restarts, f"{case}: a service died: {restarts} -> {after}"
    leaned = bool(rig.visitor().get("leans_back"))
    return _record(rig, case, free_s, "wish", way_out="lean-back" if leaned else "hands off")


# ------------------------------------------------------------------------------- the cases


def test_malformed_messages_on_every_key_disturb_nothing(rig: SimRig) -> None:
    def flood() -> None:
        for key, bad in malformed.payloads(KEYS).items():
            for payload in bad:
                rig.tx.put_raw(key, payload)

    outcome = _wish_case(rig, "malformed message on every key", flood)
    assert not [e for e in rig.events.snapshot() if e.command_id == "future-estop"]

    def counted() -> dict[str, int] | None:
        latest: dict[str, ServiceStatus] = {}
        for m in rig.status.snapshot():
            latest[m.service] = m
        dropped = {s: latest[s].dropped_invalid for s in latest}
        # vision's stand-in reads only sim/truth, which the flood leaves alone; vision's own
        # count of bad depth frames is test_vision_service's
        wanted = ("perception", "behavior", "arms", "arms-sim")
        return dropped if all(dropped.get(s, 0) > 0 for s in wanted) else None

    outcome.notes["dropped_invalid"] = wait_until(counted, 5)


def test_estop_during_a_hug_frees_the_person_and_latches_until_an_operator_resets(
    rig: SimRig,
) -> None:
    """The console's e-stop mid-hug frees the person; then nothing behavior does takes the
    arms out of ``stopped`` (it once sent ``rest`` 6.3 s later, and the arms took it), and the
    operator's own command resets them; the next case's visitor is hugged again."""
    free_s = _fault_case(rig, "e-stop", rig.operator_estop).free_s
    latched_since = len(rig.events.snapshot())
    time.sleep(max(0.0, STOPPED_WATCH_S - free_s))
    after = rig.events.snapshot()[latched_since:]
    moved = [e for e in after if e.kind == "accepted" and e.detail.get("command") != "release"]
    assert moved == [], f"a command was carried out under the e-stop: {moved}"
    assert rig.arms_phase() == "stopped"
    done = rig.operator("reset")
    assert done.returncode == 0, done.stdout + done.stderr
    assert "reset" in done.stdout
    wait_until(lambda: rig.arms_phase() in ("moving", "rest"), 10)


@pytest.mark.parametrize("service", ["arms", "behavior", "perception", "sensor", "vision"])
def test_sigkill_releases(rig: SimRig, service: str) -> None:
    _fault_case(rig, f"{service}: SIGKILL", lambda: rig.signal(service, signal.SIGKILL))
    wait_until(lambda: rig.restarts(service) >= 1, 15)


@pytest.mark.parametrize("service", ["arms", "behavior", "perception", "sensor"])
def test_a_frozen_service_releases(rig: SimRig, service: str) -> None:
    _fault_case(rig, f"{service}: SIGSTOP {FREEZE_S:.0f} s", lambda: rig.freeze(service, FREEZE_S))


def test_a_frozen_vision_does_not_disturb_the_hug(rig: SimRig) -> None:
    _wish_case(rig, f"vision: SIGSTOP {FREEZE_S:.0f} s", lambda: rig.freeze("vision", FREEZE_S))


@pytest.mark.parametrize(
    ("service", "sig"),
    [
        ("arms", signal.SIGUSR1),
        ("arms", signal.SIGUSR2),
        ("behavior", signal.SIGUSR1),
        ("perception", signal.SIGUSR1),
        ("sensor", signal.SIGUSR2),
        ("vision", signal.SIGUSR2),
    ],
)
def test_an_exception_in_a_services_logic_releases(rig: SimRig, service: str, sig: int) -> None:
    before = rig.restarts(service)
    what = "every handler raises" if sig == signal.SIGUSR1 else "its worker thread raises"
    _fault_case(rig, f"{service}: {what}", lambda: rig.signal(service, sig))
    wait_until(lambda: rig.restarts(service) > before, 15)
    assert f"{service} exited with code 70" in rig.sim.stderr()


def test_lost_arm_feedback_releases_once_the_driver_answers(rig: SimRig) -> None:
    """The simulated driver (and its physics) frozen 0.5 s mid-hug: the arms fault; nothing
    can move a frozen driver, but the moment it answers the arms must open."""
    outcome = _fault_case(
        rig, "lost arm feedback (driver frozen 0.5 s)", lambda: rig.freeze("arms-sim", 0.5)
    )
    outcome.notes["frozen_s"] = 0.5


def test_the_visitor_after_the_last_fault_is_hugged(rig: SimRig) -> None:
    rig.wait_hugged()
    assert "Traceback" not in rig.sim.stderr()


# ------------------------------------------------------ lean-backs, real arms processes


class ArmsOnly:
    """Real `huggiebot arms` and `huggiebot arms-sim`; the test stands in for behavior."""

    def __init__(self, procs: Procs, port: int) -> None:
        self.port = port
        self.tx = Sender(port)
        self.truth: Probe[SimTruth] = Probe(port, KEYS.sim_truth, SimTruth)
        self.events: Probe[ArmEvent] = Probe(port, KEYS.arms_event, ArmEvent)
        self.token = self.tx.token(KEYS.alive("behavior"))
        self.stop = threading.Event()
        self.beat = threading.Thread(target=self._beat, daemon=True)
        self.beat.start()
        self.sim = procs.huggiebot(
            "arms-sim", "--girth", "1.0", "--height", "1.70", name="arms-sim"
        )
        self.arms = procs.huggiebot("arms", name="arms")
        self.person = SimPerson(
            seq=1, t=time.time(), present=True, girth_m=1.0, height_m=1.70, gap_m=0.0, lean_n=0.0
        )

    def _beat(self) -> None:
        handled = 0
        while not self.stop.wait(0.1):
            handled += 1
            beat = Heartbeat(seq=handled, t=time.time(), service="behavior", handled=handled)
            self.tx.put(KEYS.heartbeat("behavior"), beat)

    def close(self) -> None:
        self.stop.set()
        self.beat.join(timeout=2)
        self.truth.close()
        self.events.close()
        self.tx.close()

    def send(self, kind: str, cmd_id: str, **params: float | str | None) -> None:
        self.tx.put(KEYS.arms_command, behavior_command(kind, cmd_id, **params))

    def event(self, kind: str, cmd_id: str, timeout: float) -> ArmEvent:
        def found() -> ArmEvent | None:
            return next(
                (e for e in self.events.snapshot() if e.kind == kind and e.command_id == cmd_id),
                None,
            )

        got: ArmEvent = wait_until(found, timeout)
        return got

    def lean(self, force_n: float) -> None:
        self.person = SimPerson(
            **{
                **self.person.to_dict(),
                "seq": self.person.seq + 1,
                "t": time.time(),
                "lean_n": force_n,
            }
        )
        self.tx.put(KEYS.sim_person, self.person)

    def hug(self, n: int) -> None:
        """Invite and embrace; a fault or a release on the way (a busy machine can starve the
        simulated driver) ends open and at rest by itself, and the hug is tried again."""
        self.upright()
        for attempt in range(3):
            start = time.time()
            wait_until(lambda: self._last_kind() in (None, "at_rest", "invite_reached"), 20)
            self.send("invite", f"i{n}.{attempt}")
            if not self._reached(start, f"i{n}.{attempt}", "invite_reached", 15):
                continue
            self.send("embrace", f"e{n}.{attempt}", height_m=1.70)
            if self._reached(start, f"e{n}.{attempt}", "closed", 15):
                time.sleep(0.5)
                return
        raise AssertionError(f"hug {n} never closed: {self.events.snapshot()[-5:]}")

    def upright(self) -> None:
        """No lean, and the torso back where the person stands, as the simulator reports it:
        one lost put of ``lean 0`` would leave the last case's lean-back on the next hug (the
        arms then close on a torso still pushed away). The lean is re-sent until seen."""

        def standing() -> bool:
            self.lean(0.0)
            last = self.truth.snapshot()[-1:]
            if not last:
                return False
            fields = last[0].fields
            offset = abs(float(fields.get("torso_offset_m") or 0.0))
            return fields.get("lean_n") == 0.0 and offset < UPRIGHT_M

        wait_until(standing, 15, poll=0.2)

    def _last_kind(self) -> str | None:
        events = [e for e in self.events.snapshot() if e.kind not in ("accepted", "refused")]
        return events[-1].kind if events else None

    def _reached(self, start: float, cmd_id: str, kind: str, timeout: float) -> bool:
        """Whether the command got as far as ``kind``; a refusal (the arms may still be waiting
        for the driver's first readings), a fault or a release means: try again."""

        def done() -> str | None:
            for e in self.events.snapshot():
                if e.t > start and (e.command_id == cmd_id and e.kind == kind):
                    return "ok"
                if e.t > start and e.command_id == cmd_id and e.kind == "refused":
                    return "refused"
                if e.t > start and e.kind in ("fault", "released"):
                    return e.kind
            return None

        outcome = wait_until(done, timeout)
        if outcome == "refused":
            time.sleep(0.5)
        return bool(outcome == "ok")

    def lean_until_free(self, ramp_n_per_s: float = 60.0) -> tuple[float, float, float]:
        """Ramp the lean-back up; returns (force at the release, N; seconds from the start of
        the lean to the release; seconds from the release to no arm touching)."""
        start = time.time()
        released: ArmEvent | None = None
        force = 0.0
        while released is None and time.time() - start < 8.0:
            force = min(ramp_n_per_s * (time.time() - start), 400.0)
            self.lean(force)
            time.sleep(0.01)
            released = next(
                (e for e in self.events.snapshot() if e.kind == "released" and e.t > start), None
            )
        assert released is not None, "leaning back never released"
        assert released.detail.get("reason") == "torque", released.detail
        self.lean(0.0)  # as the simulated visitor does: once the arms give, they step back
        return force, released.t - start, _free_after(self.truth, released.t)


def _free_after(truth: Probe[SimTruth], since: float, timeout: float = 10.0) -> float:
    def free() -> float | None:
        run: float | None = None
        for m in truth.snapshot():
            if m.label != "arms" or m.t <= since:
                continue
            if int(m.fields.get("touches") or 0):
                run = None
            elif run is None:
                run = m.t
            elif m.t - run >= 0.3:
                return max(0.0, run - since)
        return None

    return float(wait_until(free, timeout))


@pytest.fixture(scope="module")
def arms_only(tmp_path_factory: pytest.TempPathFactory) -> Iterator[ArmsOnly]:
    workdir = tmp_path_factory.mktemp("lean")
    port = free_port()
    with processes(workdir, loopback_env(port, status_period_s=1.0)) as procs:
        rig = ArmsOnly(procs, port)
        try:
            rig.sim.wait_for_output("simulated JACO arms ready", timeout=30)
            rig.arms.wait_for_output("phase rest", timeout=30)
            yield rig
            _write_results()
        finally:
            rig.close()


def test_leaning_back_out_of_a_plain_hug(arms_only: ArmsOnly) -> None:
    arms_only.hug(1)
    force, react_s, free_s = arms_only.lean_until_free()
    _lean_record("lean-back, plain hug", force, react_s, free_s)
    assert free_s <= FREE_BOUND_S


def test_leaning_back_during_a_held_squeeze_needs_no_more_than_a_plain_hug(
    arms_only: ArmsOnly,
) -> None:
    arms_only.hug(2)
    arms_only.send("squeeze_start", "s2")
    time.sleep(3.0)
    force, react_s, free_s = arms_only.lean_until_free()
    _lean_record("lean-back, held squeeze", force, react_s, free_s)
    assert free_s <= FREE_BOUND_S
    plain = next(o for o in RESULTS if o.case == "lean-back, plain hug").notes["force_n"]
    assert force <= float(str(plain)) * 1.2 + 10.0, (force, plain)


def test_leaning_back_during_chained_gestures(arms_only: ArmsOnly) -> None:
    """Gestures back to back, each sent the moment the last one ends, while the person leans
    back harder than a plain hug allows but less than 40 Nm: they are let go in the first
    plain gap, within one gesture's motion, never held through the chain."""
    arms_only.hug(3)
    arms_only.send("gesture", "g3-0", gesture="rub")
    time.sleep(1.0)
    plain = next(o for o in RESULTS if o.case == "lean-back, plain hug").notes["force_n"]
    force = float(str(plain)) * 1.4
    start = time.time()
    arms_only.lean(force)
    released: ArmEvent | None = None
    sent = 0
    while released is None and time.time() - start < 8.0:
        done = [
            e
            for e in arms_only.events.snapshot()
            if e.kind == "gesture_finished" and e.command_id.startswith("g3-")
        ]
        if len(done) > sent and not any(e.detail.get("interrupted") for e in done):
            sent += 1
            arms_only.send("gesture", f"g3-{sent}", gesture="pat" if sent % 2 else "rub")
        time.sleep(0.01)
        released = next(
            (e for e in arms_only.events.snapshot() if e.kind == "released" and e.t > start),
            None,
        )
    assert released is not None and released.detail.get("reason") == "torque"
    arms_only.lean(0.0)
    free_s = _free_after(arms_only.truth, released.t)
    react_s = released.t - start
    _lean_record("lean-back, chained gestures", force, react_s, free_s, since="lean start")
    assert react_s <= 2.0 + 0.3, react_s  # at most the rest of one gesture's motion
    assert react_s + free_s <= FREE_BOUND_S


def _lean_record(
    case: str, force: float, react_s: float, free_s: float, since: str = "release"
) -> None:
    """A slow ramp measures the force it takes; its time to free counts from the release
    (the ramp's own slowness is not the robot's). A step lean counts from the step."""
    total = free_s if since == "release" else react_s + free_s
    notes = {"force_n": round(force, 1), "to_release_s": round(react_s, 3)}
    RESULTS.append(Outcome(case, round(total, 3), since, 0, notes=notes))


def test_forged_joint_feedback_is_refused_and_ends_open(arms_only: ArmsOnly) -> None:
    """A second publisher on the feedback key, 30° off at 200 Hz: the arms must not be
    steered by it; they fault, the driver opens them, and they rest once it stops."""
    arms_only.hug(4)
    with Probe(arms_only.port, KEYS.arms_state, ArmState) as states:
        wait_until(states.snapshot, 2)
        real = states.snapshot()[-1].angles_deg[0].copy()
        forged = real.copy()
        forged[1:3] += 30.0 * np.array([1.0, -1.0])
        stop = threading.Event()

        def forge() -> None:
            seq = 0
            while not stop.wait(0.005):
                seq += 1
                arms_only.tx.put(
                    KEYS.driver_feedback("left"),
                    JointFeedback(
                        seq=seq,
                        t=time.time(),
                        arm="left",
                        angles_deg=forged,
                        velocities_dps=np.zeros(6),
                        torques_nm=np.zeros(6),
                    ),
                )

        start = time.time()
        forger = threading.Thread(target=forge, daemon=True)
        forger.start()
        try:
            fault = wait_until(
                lambda: next(
                    (e for e in arms_only.events.snapshot() if e.kind == "fault" and e.t > start),
                    None,
                ),
                3,
            )
            assert "implausible" in str(fault.detail["reason"])
            free_s = _free_after(arms_only.truth, start)
            time.sleep(1.0)
            used = [s.angles_deg[0] for s in states.snapshot() if s.t > start]
            assert used and min(float(np.abs(a - forged).max()) for a in used) > 5.0
        finally:
            stop.set()
            forger.join(timeout=2)
    RESULTS.append(Outcome("forged joint feedback (30° off, 200 Hz)", round(free_s, 3), "fault", 0))
    assert free_s <= FREE_BOUND_S
    wait_until(
        lambda: any(e.kind == "at_rest" and e.t > start for e in arms_only.events.snapshot()), 20
    )
