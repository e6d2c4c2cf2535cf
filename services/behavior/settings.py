"""The ``[behavior]`` section (:class:`BehaviorSettings`), its command-line options, and what
the shell is prepared with before the bus is opened.

One shape: the section's rule settings *are* :class:`~services.behavior.rules.HugRules`
fields, of the same names, declared here with their help and limits (:data:`RULE_FIELDS`);
:func:`hug_rules` fills them into the mode's HugRules. The other settings (ratings, eta, m,
seed, needed, paper_mode, tick_hz) belong to the shell.

``None`` means one thing only: *not set, take the default* that the setting's help names —
the packaged ratings, the file's eta and m, a fresh seed, and for the four conveniences the
mode's value (ours, or the paper's with ``paper_mode``). ``0`` turns a convenience off, here
and in HugRules alike; the safety rules refuse it.
"""

from __future__ import annotations

import secrets
from dataclasses import dataclass, fields, replace
from typing import Final

from common.config import ConfigError, setting
from common.keys import check_service_name
from common.options import Option
from services.behavior import eq3
from services.behavior.rules import HugRules

_DEFAULT: Final = HugRules()


@dataclass(frozen=True)
class BehaviorSettings:
    """The ``[behavior]`` section. For the safeguards, none = the mode's default (see docs)."""

    ratings: str | None = setting(
        None, "Eq. 3 ratings file (JSON: ratings, eta, m); none = the packaged paper matrix"
    )
    eta: float | None = setting(None, "override the file's neutral rating eta", lo=0.0, hi=10.0)
    m: float | None = setting(
        None, "override the file's exponent m (0 uniform, 3 the paper, inf always the best)", lo=0
    )
    seed: int | None = setting(
        None, "seed of the response draws; none = a fresh one each start (logged)", lo=0
    )
    needed: tuple[str, ...] = setting(
        ("perception", "vision", "arms"),
        "services that must be alive (liveliness) before inviting; losing one releases",
        check=check_service_name,
    )
    paper_mode: bool = setting(
        False,
        "HuggieBot 3.0 as published: no re-grip guard, invitation or contact timeout, perception "
        "staleness, consent on the first rising edge of approaching (the safety rules stay on)",
    )
    regrip_guard_s: float | None = setting(
        None, "a contact-off shorter than this is a re-grip (0 = release at once)", lo=0, hi=5
    )
    invite_timeout_s: float | None = setting(
        None, "lower the arms if nobody approaches within this (0 = wait forever)", lo=0.0
    )
    stale_after_s: float | None = setting(
        None, "release if no perception message for this long in a hug (0 = never)", lo=0.0
    )
    contact_timeout_s: float | None = setting(
        None, "release if no contact comes this long after closing (0 = wait forever)", lo=0.0
    )
    reach_m: float = setting(
        _DEFAULT.reach_m,
        "embrace only once the walking-in user is this close (vision's distance, m)",
        lo=0.5,
        hi=2.5,
    )
    approach_m: float = setting(
        _DEFAULT.approach_m,
        "the distance must have fallen this much since the invitation's farthest, m",
        lo=0.1,
        hi=2.5,
    )
    stall_s: float = setting(
        _DEFAULT.stall_s,
        "closing, before contact: no progress this long sends the arms back to the invitation",
        lo=0.5,
        hi=10.0,
    )
    closing_timeout_s: float = setting(
        _DEFAULT.closing_timeout_s,
        "release if the arms have not closed this long after the embrace began",
        lo=1.0,
    )
    release_retry_s: float = setting(
        _DEFAULT.release_retry_s, "re-send an unanswered release this often", lo=0.05, hi=10.0
    )
    release_ack_timeout_s: float = setting(
        _DEFAULT.release_ack_timeout_s,
        "fault (release_unacknowledged) if the arms do not answer a release in this",
        lo=0.2,
    )
    fault_retry_s: float = setting(
        _DEFAULT.fault_retry_s,
        "in the fault state, re-send release this often until the arms are at rest",
        lo=0.1,
    )
    fault_hold_s: float = setting(
        _DEFAULT.fault_hold_s,
        "stay in the fault state at least this long, even once its cause is gone",
        lo=0.0,
    )
    status_stale_s: float = setting(
        _DEFAULT.status_stale_s,
        "release if a hold_needs service's status is silent this long while holding",
        lo=0.5,
    )
    heartbeat_stale_s: float = setting(
        _DEFAULT.heartbeat_stale_s,
        "while holding, perception's heartbeat (10 Hz) silent this long releases, s",
        lo=0.1,
    )
    hold_needs: tuple[str, ...] = setting(
        _DEFAULT.hold_needs,
        "services whose status must keep coming while the arms hold someone",
        check=check_service_name,
    )
    tick_hz: float = setting(20.0, "rate of the core's timer ticks", lo=10.0, hi=1000.0)
    wizard: bool = setting(
        _DEFAULT.wizard,
        "Wizard-of-Oz: no automatic responses; an operator triggers them (huggiebot wizard)",
    )


RULE_FIELDS: Final = tuple(
    f.name for f in fields(BehaviorSettings) if f.name in {r.name for r in fields(HugRules)}
)
"""The section's settings that are HugRules fields (the rest are the shell's)."""


def hug_rules(s: BehaviorSettings) -> HugRules:
    """The mode's HugRules (ours, or the paper's) with every rule setting that is set."""
    base = HugRules.paper() if s.paper_mode else HugRules()
    chosen = {name: getattr(s, name) for name in RULE_FIELDS if getattr(s, name) is not None}
    try:
        return replace(base, **chosen)
    except ValueError as exc:
        raise ConfigError(f"behavior: {exc}") from None


def build_model(s: BehaviorSettings) -> eq3.ResponseModel:
    """The ratings file with the eta/m overrides; a bad file fails naming the problem."""
    try:
        model = eq3.load_model(s.ratings or eq3.DEFAULT_RATINGS)
        if s.eta is not None:
            model = replace(model, eta=s.eta)
        if s.m is not None:
            model = replace(model, m=s.m)
    except ValueError as exc:
        raise ConfigError(str(exc)) from None
    return model


@dataclass(frozen=True)
class Prepared:
    """Everything the shell needs, validated before the bus is opened."""

    model: eq3.ResponseModel
    ratings: str
    rules: HugRules
    seed: int
    needed: tuple[str, ...]
    tick_hz: float


def prepare(s: BehaviorSettings) -> Prepared:
    return Prepared(
        model=build_model(s),
        ratings=s.ratings or str(eq3.DEFAULT_RATINGS),
        rules=hug_rules(s),
        seed=secrets.randbits(32) if s.seed is None else s.seed,
        needed=s.needed,
        tick_hz=s.tick_hz,
    )


# ------------------------------------------------------------------- the command-line options

OPTIONS: Final = (
    Option("--ratings", "ratings", "Eq. 3 ratings file (default: the packaged paper matrix)"),
    Option("--eta", "eta", "override the neutral rating eta of the ratings file"),
    Option("--m", "m", "override the exponent m of the ratings file (inf: always the best)"),
    Option("--seed", "seed", "seed of the response draws (default: fresh, logged)"),
    Option("--needed", "needed", "comma-separated services to wait for (perception,vision,arms)"),
    Option("--regrip-guard-s", "regrip_guard_s", "re-grip guard, s (0: release at once)"),
    Option("--invite-timeout-s", "invite_timeout_s", "invitation timeout, s (0: wait forever)"),
    Option("--stale-after-s", "stale_after_s", "perception staleness limit, s (0: never)"),
    Option(
        "--contact-timeout-s", "contact_timeout_s", "no contact after closing, s (0: wait forever)"
    ),
    Option("--reach-m", "reach_m", "embrace once the walking-in user is this close, m"),
    Option("--approach-m", "approach_m", "the walk in needed since the invitation, m"),
    Option("--stall-s", "stall_s", "a stop this long while closing brings the invitation back, s"),
    Option("--closing-timeout-s", "closing_timeout_s", "the arms never closed, s"),
    Option("--release-retry-s", "release_retry_s", "re-send an unanswered release every, s"),
    Option(
        "--release-ack-timeout-s", "release_ack_timeout_s", "no answer to a release: fault after, s"
    ),
    Option("--fault-retry-s", "fault_retry_s", "in the fault state, re-send release every, s"),
    Option("--fault-hold-s", "fault_hold_s", "shortest fault state, s"),
    Option(
        "--status-stale-s", "status_stale_s", "a hold_needs status silent this long releases, s"
    ),
    Option(
        "--heartbeat-stale-s",
        "heartbeat_stale_s",
        "perception's heartbeat silent this long releases, s",
    ),
    Option("--hold-needs", "hold_needs", "comma-separated services whose status must keep coming"),
    Option("--tick-hz", "tick_hz", "timer tick rate, Hz"),
    Option(
        "--paper",
        "paper_mode",
        "HuggieBot 3.0 as published (the safety rules stay on)",
        const="true",
    ),
    Option(
        "--wizard", "wizard", "Wizard-of-Oz mode: an operator triggers the responses", const="true"
    ),
)
"""One option per setting, named after it; the two booleans are switches."""
