"""Did the robot do what a scenario expects? Facts of one scenario's run, checked.

``Facts`` is what the bus told of one scenario (``sim/narration.py`` gathers them: the
embraces the behavior sent with the world's truth at that moment, the hugs, the releases);
``check`` holds them to the file's ``[expect]`` and returns a ``Verdict``: one ``Check`` per
expectation, each with what was expected and what happened, and the figures.

Whom an embrace was for, from the world's truth when the behavior sent it: *the visitor*
when they were walking up, standing at the robot or hugging (the stages of sim/world.py in
``FOR_VISITOR``); otherwise nobody was coming, so it was the *wrong person* when someone
else of the scenario was in view (a passer, a bystander), else *nobody*.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from sim.scenario.model import ScenarioSpec

FOR_VISITOR = ("walking up", "waiting for the arms", "hugging")
"""sim/world.py ``Stage`` values in which a visitor is coming to or at the robot."""
RELEASE_REASONS = {"hands_off": ("contact_off",), "lean_back": ("torque",)}
"""The release reasons (the behavior's, or the arms' own) that each way out gives."""


@dataclass(frozen=True)
class Embrace:
    """An embrace command, with who the world says was there when it was sent."""

    t_s: float
    height_m: float
    visitor: int
    """The scenario's visitor then (from 1; 0: none)."""
    stage: str
    true_height_m: float | None


@dataclass(frozen=True)
class Released:
    reason: str
    by: str
    wish_to_free_s: float | None


@dataclass
class Facts:
    visitors: int = 0
    """How many of the scenario's visitors came."""
    hugged: set[int] = field(default_factory=set)
    embraces: list[Embrace] = field(default_factory=list)
    releases: list[Released] = field(default_factory=list)
    finished: bool = False
    """The scenario ran to its end (not cut short by the run's end)."""
    behavior_releases: list[str] = field(default_factory=list)
    """Every release the behavior began in the scenario, with its reason, the arms closed or
    not: why an embrace that was sent never became a hug (``stale:chest``, ...)."""


@dataclass(frozen=True)
class Check:
    what: str
    expected: str
    got: str
    ok: bool


@dataclass(frozen=True)
class Verdict:
    name: str
    source: str
    checks: tuple[Check, ...]
    figures: dict[str, Any]

    @property
    def passed(self) -> bool:
        return all(c.ok for c in self.checks)

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "file": self.source,
            "passed": self.passed,
            "checks": [
                {"what": c.what, "expected": c.expected, "got": c.got, "ok": c.ok}
                for c in self.checks
            ],
            "figures": self.figures,
        }

    def lines(self) -> list[str]:
        """For the console: the verdict, then each check (failed ones marked)."""
        head = "PASS" if self.passed else "FAIL"
        out = [f"scenario {self.name}: {head} ({self.source})"]
        for c in self.checks:
            mark = "ok  " if c.ok else "FAIL"
            out.append(f"   {mark} {c.what}: expected {c.expected}, got {c.got}")
        return out


def tally(verdicts: Sequence[Verdict]) -> str:
    """The last line of a run's verdicts: how many held, and which failed."""
    failed = [v.name for v in verdicts if not v.passed]
    tail = f"; failed: {', '.join(failed)}" if failed else ""
    return f"== scenarios: {len(verdicts) - len(failed)} of {len(verdicts)} as expected{tail}"


def whom(embrace: Embrace, spec: ScenarioSpec) -> str:
    """``visitor``, ``wrong person`` or ``nobody`` (the module's docstring says how)."""
    if embrace.visitor and embrace.stage in FOR_VISITOR:
        return "visitor"
    return "wrong person" if spec.others else "nobody"


def check(spec: ScenarioSpec, facts: Facts) -> Verdict:
    e = spec.expect
    kinds = [whom(emb, spec) for emb in facts.embraces]
    checks = [Check("ran to its end", "yes", "yes" if facts.finished else "no", facts.finished)]
    if e.embraced is not None:
        n = len(facts.embraces)
        checks.append(Check("embraced", _yes(e.embraced), f"{n} embrace(s)", (n > 0) == e.embraced))
    if e.hugged is not None:
        everyone = set(range(1, len(spec.visitors) + 1))
        ok = facts.hugged >= everyone if e.hugged else not facts.hugged
        want = f"all {len(everyone)} visitor(s) hugged" if e.hugged else "nobody hugged"
        got = f"hugged {sorted(facts.hugged) or 'nobody'}" + ("" if ok else _why(facts))
        checks.append(Check("hugged", want, got, ok))
    if e.height_m is not None or e.hugged:
        checks.append(_height(spec, facts, kinds))
    if e.released_by is not None:
        reasons = [r.reason for r in facts.releases]
        allowed = RELEASE_REASONS[e.released_by]
        ok = bool(reasons) and all(r in allowed for r in reasons)
        got = ", ".join(reasons) or "no release of a hug" + _why(facts)
        checks.append(Check("released by", f"{e.released_by} ({'/'.join(allowed)})", got, ok))
    if e.release_within_s is not None:
        took = [r.wish_to_free_s for r in facts.releases]
        ok = bool(took) and all(s is not None and s <= e.release_within_s for s in took)
        got = ", ".join("not free" if s is None else f"{s:.2f} s" for s in took) or "no release"
        checks.append(Check("wish to free", f"<= {e.release_within_s:g} s", got, ok))
    for kind, limit in (
        ("nobody", e.max_embraces_of_nobody),
        ("wrong person", e.max_embraces_of_wrong_person),
    ):
        if limit is not None:
            n = kinds.count(kind)
            checks.append(Check(f"embraces of {kind}", f"<= {limit}", str(n), n <= limit))
    figures = {
        "visitors": facts.visitors,
        "hugged": sorted(facts.hugged),
        "embraces": [
            {
                "t_s": round(emb.t_s, 2),
                "height_sent_m": round(emb.height_m, 3),
                "true_height_m": emb.true_height_m,
                "visitor": emb.visitor,
                "stage": emb.stage,
                "for": kind,
            }
            for emb, kind in zip(facts.embraces, kinds, strict=True)
        ],
        "behavior_releases": list(facts.behavior_releases),
        "embraces_of_nobody": kinds.count("nobody"),
        "embraces_of_wrong_person": kinds.count("wrong person"),
        "releases": [
            {
                "reason": r.reason,
                "by": r.by,
                "wish_to_free_s": None if r.wish_to_free_s is None else round(r.wish_to_free_s, 2),
            }
            for r in facts.releases
        ],
    }
    return Verdict(spec.name, spec.source, tuple(checks), figures)


def _height(spec: ScenarioSpec, facts: Facts, kinds: list[str]) -> Check:
    e = spec.expect
    sent = [(emb, k) for emb, k in zip(facts.embraces, kinds, strict=True) if k == "visitor"]
    target = (
        f"{e.height_m:.2f}" if e.height_m is not None else "the visitor's height"
    ) + f" ± {e.height_tol_m:.2f} m"
    if not sent:
        return Check("embrace height", target, "no embrace of the visitor", False)
    ok = True
    got: list[str] = []
    for emb, _ in sent:
        visitor = spec.visitors[min(emb.visitor, len(spec.visitors)) - 1]
        want = e.height_m if e.height_m is not None else visitor.height_m
        ok = ok and abs(emb.height_m - want) <= e.height_tol_m
        got.append(f"{emb.height_m:.2f} m sent for a {visitor.height_m:.2f} m visitor")
    return Check("embrace height", target, "; ".join(got), ok)


def _why(facts: Facts) -> str:
    if not facts.behavior_releases:
        return ""
    return f" (the behavior released: {', '.join(facts.behavior_releases)})"


def _yes(flag: bool) -> str:
    return "at least one embrace" if flag else "no embrace"
