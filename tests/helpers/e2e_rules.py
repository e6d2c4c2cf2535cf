"""The hug rules (paper §4, services/behavior), judged on one ``Hug`` as it happened.

Each check returns what broke, one sentence per breach (empty: the rule held). They read only
the bus: the behavior's decisions and commands carry the message time of the estimate that
caused them, so "after 1.5 s of hold" or "within 2.5 s" is measured on the same clock the
robot used. Eq. 3 is a draw: every check asks what the rule says for what was drawn.
"""

from __future__ import annotations

from common.messages import ArmCommand, BehaviorDecision, GestureEstimate
from tests.helpers.e2e_hug import Hug

IGNORE_S = 2.5
PROACTIVE_HOLD_S = 1.5
EPS_S = 1e-3
"""Message times are floats sent as they were computed: equal up to rounding."""
SAME_EVENT_S = 0.05
"""A decision's t may be advanced past its estimate's by the behavior's clock (never back)."""
STARTS_WITHIN_S = 1.0
"""An arm gesture commanded starts within this (the arms' 100 Hz loop, a loaded machine)."""
REGRIP_GUARD_S = 0.5
"""services/behavior/rules.py: hands off for less than this do not release."""
CONTACT_LAG_S = 0.6
"""Hands off (truth) to perception's contact off: its off samples on a 45 Hz grid, and its
window still full of held samples (0.5 s measured on the simulator)."""
SQUEEZE_HELD_S = 0.3
"""A modal squeeze is stopped by the first hold estimate; this is the slack for one more."""


def opens_ignore_window(d: BehaviorDecision) -> bool:
    """A discrete answer (a fixed-length gesture, or a drawn hold that keeps still) opens the
    2.5 s ignore window; a proactive drawn hold (not this time) and a modal squeeze do not."""
    if d.mode == "proactive" and d.chosen == "hold":
        return False
    return not (d.mode == "modal" and d.chosen == "squeeze")


def ignore_window(hug: Hug) -> list[str]:
    """No decision within 2.5 s of a discrete answer (no backlog)."""
    out = []
    for i, d in enumerate(hug.decisions):
        if not opens_ignore_window(d):
            continue
        for later in hug.decisions[i + 1 :]:
            if later.t < d.t + IGNORE_S - EPS_S:
                out.append(
                    f"decision #{later.index} ({later.mode} {later.trigger}->{later.chosen}) "
                    f"{later.t - d.t:.2f} s after discrete answer #{d.index} "
                    f"({d.mode} {d.trigger}->{d.chosen}): inside the {IGNORE_S} s ignore window"
                )
    return out


def _command_at(hug: Hug, t: float, kind: str) -> ArmCommand | None:
    return next((c for c in hug.commands if c.kind == kind and 0 <= c.t - t < SAME_EVENT_S), None)


def _released_between(hug: Hug, a: float, b: float) -> bool:
    return any(c.kind == "release" and a <= c.t <= b for c in hug.commands)


def answers_carried_out(hug: Hug) -> list[str]:
    """Each drawn gesture is sent to the arms at once and the arms start it (a discrete gesture
    as ``gesture``, a modal squeeze as ``squeeze_start``), unless a release came first."""
    out = []
    for d in hug.decisions:
        if d.chosen == "hold":
            if _command_at(hug, d.t, "gesture") is not None:
                out.append(f"decision #{d.index} drew hold but an arm gesture was sent")
            continue
        modal = d.mode == "modal" and d.chosen == "squeeze"
        cmd = _command_at(hug, d.t, "squeeze_start" if modal else "gesture")
        if cmd is None:
            out.append(
                f"decision #{d.index} ({d.mode} {d.trigger}->{d.chosen}) sent no arm command"
            )
            continue
        if not modal and cmd.params.get("gesture") != d.chosen:
            out.append(f"decision #{d.index} chose {d.chosen} but the arms were sent {cmd.params}")
        started = [e for e in hug.events if e.kind == "gesture_started" and e.command_id == cmd.id]
        if not started and not _released_between(hug, cmd.t, cmd.t + STARTS_WITHIN_S):
            out.append(f"the arms never started {cmd.kind} {cmd.id} (decision #{d.index})")
        elif started and started[0].t - cmd.t > STARTS_WITHIN_S:
            out.append(f"{cmd.kind} started {started[0].t - cmd.t:.2f} s after its command")
    return out


def _estimate_before(hug: Hug, t: float) -> GestureEstimate | None:
    before = [e for e in hug.estimates if e.t <= t + EPS_S]
    return before[-1] if before else None


def modal_squeeze(hug: Hug) -> list[str]:
    """A squeeze answered with a squeeze is held (squeeze_start) until perception says hold:
    the squeeze_stop comes at a hold estimate, the first one after the start."""
    out = []
    starts = [c for c in hug.commands if c.kind == "squeeze_start"]
    for start in starts:
        after = [c for c in hug.commands if c.t > start.t and c.kind in ("squeeze_stop", "release")]
        if not after:
            out.append(
                f"squeeze_start at {start.t - hug.start:.2f} s was never stopped or released"
            )
            continue
        end = after[0]
        holds = [e for e in hug.estimates if start.t < e.t <= end.t + EPS_S and e.label == "hold"]
        if end.kind == "release":
            continue  # the hug ended first (hands off, lean-back): the release ends the squeeze
        cause = _estimate_before(hug, end.t)
        if cause is None or cause.label != "hold" or end.t - cause.t >= SAME_EVENT_S:
            felt = "nothing" if cause is None else f"{cause.label} at {cause.t - hug.start:.2f} s"
            out.append(
                f"squeeze_stop at {end.t - hug.start:.2f} s without perception saying hold "
                f"(last felt: {felt})"
            )
        elif holds and end.t - holds[0].t > SQUEEZE_HELD_S:
            out.append(f"squeeze held {end.t - holds[0].t:.2f} s after perception first said hold")
    return out


def _hold_reset(hug: Hug, i: int) -> float:
    """When the behavior last started counting hold before decision ``i``: the hug's start
    (baseline taken) or any return to hugging, the previous answer (plus its ignore window)
    and the squeeze's stop."""
    d = hug.decisions[i]
    resets = [s.t for s in hug.states if s.state == "hugging" and s.t <= d.t + EPS_S]
    resets += [c.t for c in hug.commands if c.kind == "squeeze_stop" and c.t <= d.t + EPS_S]
    if i > 0:
        prev = hug.decisions[i - 1]
        resets.append(prev.t + (IGNORE_S if opens_ignore_window(prev) else 0.0))
    return max(resets, default=hug.start)


def _held_stretch(hug: Hug, t: float) -> tuple[float, float] | None:
    """The hands' last stretch of touch (truth) as perception can know it at ``t``: it may
    have ended up to ``CONTACT_LAG_S`` before (perception has not felt the hands leave yet);
    a re-grip shorter than the guard is bridged, as the robot takes it for the same hug going
    on (services/behavior/timers.py; perception keeps its baseline and window across it)."""
    since: float | None = None
    off_at: float | None = None
    for c in (c for c in hug.touches if c.since <= t):
        if c.contact:
            bridged = off_at is not None and c.since - off_at < REGRIP_GUARD_S
            since = since if (since is not None and (off_at is None or bridged)) else c.since
            off_at = None
        elif off_at is None:
            off_at = c.since
    if since is None or (off_at is not None and t - off_at > CONTACT_LAG_S):
        return None
    return since, t if off_at is None else off_at


def proactive_after_hold(hug: Hug) -> list[str]:
    """A proactive answer comes only after >= 1.5 s of continuous hold: perception said hold
    from its first estimate after the last reset (``_hold_reset``) to the decision, for at
    least 1.5 s, and the hands really touched the whole time (truth; a re-grip shorter than the
    guard does not break it). Estimates while
    perception says the contact is off are dropped by the behavior (a possible re-grip), so
    they count neither way."""
    out = []
    off = hug.contact_off_spans()
    for i, d in enumerate(hug.decisions):
        if d.mode != "proactive":
            continue
        reset = _hold_reset(hug, i)
        counted = [
            e
            for e in hug.estimates
            if reset - EPS_S <= e.t <= d.t + EPS_S and not any(a <= e.t <= b for a, b in off)
        ]
        wrong = sorted({e.label for e in counted if e.label != "hold"})
        if not counted or wrong:
            out.append(
                f"proactive decision #{d.index} with {wrong or 'no'} estimates since the hold "
                f"was last reset ({reset - hug.start:.2f} s)"
            )
        elif d.t - counted[0].t < PROACTIVE_HOLD_S - EPS_S:
            out.append(
                f"proactive decision #{d.index} after {d.t - counted[0].t:.2f} s of hold "
                f"(from {counted[0].t - hug.start:.2f} s)"
            )
        stretch = _held_stretch(hug, d.t)
        if stretch is None or stretch[1] - stretch[0] < PROACTIVE_HOLD_S - EPS_S:
            held = "no" if stretch is None else f"{stretch[1] - stretch[0]:.2f} s of"
            out.append(f"proactive decision #{d.index} after {held} contact (truth)")
    return out


def held_until_wish(hug: Hug) -> list[str]:
    """The robot held on until the visitor wanted out: the arms touched them just before."""
    if hug.wish_t is None:
        return ["the visitor never said when they wanted out"]
    before = [touching for t, touching in hug.arms if hug.wish_t - 1.0 <= t < hug.wish_t - 0.3]
    if not before or not any(before):
        return ["no arm touched the visitor in the second before they wanted out: let go early"]
    early = [c for c in hug.commands if c.kind == "release" and c.t < hug.wish_t - EPS_S]
    return [f"release sent {hug.wish_t - c.t:.2f} s before the wish ({c.params})" for c in early]


def freed_after_wish(hug: Hug, bound_s: float) -> list[str]:
    if hug.wish_t is None:
        return ["the visitor never said when they wanted out"]
    if hug.end <= hug.wish_t:
        return []  # gone before their wish: let go early, which held_until_wish says
    free = hug.free_after(hug.wish_t)
    if free is None:
        return [
            f"still held at the end of the record ({hug.end - hug.wish_t:.1f} s after the wish)"
        ]
    if free > bound_s:
        return [f"held {free:.2f} s after the wish to leave (bound {bound_s} s)"]
    return []


def released_by(hug: Hug, reason: str, asked: str | None = None) -> list[str]:
    """The arms let go for ``reason`` (command: behavior asked, with ``asked``; torque: the
    arms felt the lean-back) after the wish."""
    released = [e for e in hug.events if e.kind == "released" and e.t >= (hug.wish_t or 0) - 0.05]
    if not released:
        return ["the arms never reported released after the wish"]
    first = released[0]
    got = (first.detail.get("reason"), first.detail.get("asked"))
    if got[0] != reason or (asked is not None and got[1] != asked):
        return [f"released {dict(first.detail)}, expected reason {reason} asked {asked}"]
    return []


def no_release_before_hands_off(hug: Hug) -> list[str]:
    """Hands that leave and come back (a re-grip) do not release: the first release is sent
    after the hands left for good."""
    off = hug.hands_off()
    if off is None:
        return ["the hands never left the back (truth)"]
    early = [c for c in hug.commands if c.kind == "release" and c.t < off - EPS_S]
    return [f"release ({c.params}) {off - c.t:.2f} s before the hands left for good" for c in early]


def _phase_before(hug: Hug, t: float) -> str:
    before = [s for s in hug.states if s.t < t - 1e-6]
    return before[-1].state if before else ""


def _in_contact_off(hug: Hug, t: float) -> bool:
    return any(a <= t <= b for a, b in hug.contact_off_spans())


def answers_when_free(hug: Hug) -> list[str]:
    """A rub, pat or squeeze felt while the robot is free to answer (hugging: no gesture of
    its own, no ignore window, no squeeze held, the hands on) is answered by a draw at once."""
    out = []
    for e in hug.estimates:
        if e.label == "hold" or _phase_before(hug, e.t) != "hugging" or _in_contact_off(hug, e.t):
            continue
        answer = [d for d in hug.decisions if 0 <= d.t - e.t < SAME_EVENT_S]
        if not answer or answer[0].trigger != e.label:
            got = f"{answer[0].trigger} -> {answer[0].chosen}" if answer else "nothing"
            out.append(
                f"{e.label} felt at {e.t - hug.start:.2f} s while hugging, answered by {got}"
            )
    return out


PROACTIVE_SLACK_S = 0.3
"""Perception's estimates come every 0.11 s; a missed one or a loaded machine adds a little."""


def proactive_comes(hug: Hug) -> list[str]:
    """The other side of the proactive rule: 1.5 s of hold while hugging, with nothing reset,
    brings a proactive decision (one that may draw hold: not this time)."""
    out: list[str] = []
    run_start: float | None = None
    for e in hug.estimates:
        if _in_contact_off(hug, e.t):
            continue
        if e.label != "hold" or _phase_before(hug, e.t) != "hugging":
            run_start = None
            continue
        run_start = e.t if run_start is None else run_start
        resets = [run_start]
        resets += [s.t for s in hug.states if s.t <= e.t and s.state == "hugging"]
        resets += [d.t for d in hug.decisions if d.t <= e.t]
        reset = max(resets)
        if e.t - reset > PROACTIVE_HOLD_S + PROACTIVE_SLACK_S:
            out.append(
                f"{e.t - reset:.2f} s of hold felt while hugging (from {reset - hug.start:.2f} "
                "s) and no proactive decision"
            )
            run_start = e.t  # one sentence per stretch
    return out


def every_rule(hug: Hug) -> list[str]:
    """The rules every hug is held to, whatever the visitor's hands do."""
    return [
        *ignore_window(hug),
        *answers_carried_out(hug),
        *modal_squeeze(hug),
        *proactive_after_hold(hug),
        *answers_when_free(hug),
        *proactive_comes(hug),
    ]
