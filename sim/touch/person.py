"""Who is hugging: per-person style, the chamber they meet, and the knobs of variability.

All pressures are gauge pascals added to the chamber, all microphone levels ADC counts at the
reference MAX4466 gain. The paper publishes no magnitudes (its P8/P13 figures have no
numbers in the text), so the nominal values below are *chosen*: plausible for a ~10 L PVC
cushion held by two hands, and in the ratios the paper describes (squeeze pressure far above
rub and pat; pat sound far above rub and squeeze). docs/touch-model.md tables every one.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace
from enum import StrEnum
from typing import Any

import numpy as np

from sim.touch.signals import lognormal


class Style(StrEnum):
    """The paper's named ways of touching, plus everybody else."""

    TYPICAL = "typical"
    LIGHT_PRESSER = "light-presser"
    """P13: pressed very lightly; gestures separated by pauses (three distinct squeezes)."""
    REAPPLY_SQUEEZER = "reapply-squeezer"
    """P16: released the pressure and applied it again instead of squeezing harder."""
    STRONG_PATTER = "strong-patter"
    """P8: one squeeze only, continuous strong patting."""


class Room(StrEnum):
    QUIET = "quiet"
    CONSTRUCTION = "construction"


class NoiseTiming(StrEnum):
    """Where construction bursts fall in a noisy session, relative to the hands landing."""

    ANY = "any"
    """Bursts at random, wherever they fall."""
    BASELINE = "baseline"
    """One burst always covers the perception's baseline window, random ones follow."""
    GESTURES = "gestures"
    """Bursts only after the baseline window, over the gestures."""


@dataclass(frozen=True)
class Chamber:
    """The back chamber and the room for one session (the chamber was re-inflated per person)."""

    ambient_pa: float
    """Barometric pressure of the room: weather and altitude, 96-102 kPa."""
    inflation_pa: float
    """Gauge pressure of the untouched chamber ("somewhat different initial inflation levels")."""
    leak_pa_per_s: float
    """HuggieBot 2.0's chamber leaked (popped holes, a valve forced open); 3.0's did not."""
    mic_gain: float
    """MAX4466 trimmer setting relative to the reference (the paper matched sensitivities)."""
    room: Room
    room_noise_rms: float
    """Room sound reaching the microphone, RMS counts at unit gain."""
    noise_timing: NoiseTiming = NoiseTiming.ANY
    """Where the construction bursts fall (only matters in a construction room)."""


@dataclass(frozen=True)
class Person:
    """How one person hugs. Amplitudes already include the person's strength."""

    person_id: str
    style: Style
    strength: float
    """Overall force factor, 1 = typical; P13-like light pressers are near 0.3."""
    contact_pa: float
    """Pressure rise when both hands rest on the chamber: what marks hug start and end."""
    squeeze_pa: float
    """Extra pressure at the plateau of a deliberate squeeze."""
    rub_pa: float
    """Amplitude of the pressure modulation of one rubbing stroke."""
    pat_pa: float
    """Height of the short pressure blip of one pat."""
    rub_friction_rms: float
    """Friction noise of a hand sliding over the robe at stroke mid-speed (counts RMS)."""
    pat_impact_p2p: float
    """Peak-to-peak microphone response to one pat (counts; strong pats clip at 1023)."""
    squeeze_rustle_rms: float
    """Fabric and PVC creak while squeezing (counts RMS); similar to rubbing, per the paper."""
    rub_rate_hz: float
    """Rubbing strokes per second (one stroke = one direction), about 1-2."""
    pat_rate_hz: float
    """Pats per second, about 1.5-3."""
    squeeze_rise_s: float
    """Time to build a squeeze up (release takes a little less)."""
    irregularity: float
    """0 = metronomic, 1 = erratic timing and amplitude from one stroke or pat to the next."""
    continuity: float
    """0 = short bouts with pauses between, 1 = one long uninterrupted bout (P8's pats)."""
    breath_hz: float
    breath_pa: float
    sway_pa: float
    fidget_rms: float
    """Small hand and fabric movements while holding (counts RMS); grows with `overlap`."""
    combine_prob: float
    """Chance that a rub or pat bout also carries an accidental squeeze (7 of 32 users did)."""
    combine_strength: float
    """Size of an accidental squeeze relative to a deliberate one."""
    regrip_prob: float
    """Chance of taking the hands off briefly to re-grip before a squeeze."""
    shift_rate_hz: float
    """Body shifts against the front chamber per second of holding (they read like a rub)."""
    single_squeeze: bool
    """Squeezes once per hug and then holds (P8)."""
    reapply_squeeze: bool
    """Squeezes by releasing and re-applying pressure (P16)."""
    chamber: Chamber

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Person:
        values = {f.name: data[f.name] for f in fields(cls)}
        chamber = dict(values["chamber"])
        chamber["room"] = Room(chamber["room"])
        chamber["noise_timing"] = NoiseTiming(chamber.get("noise_timing", NoiseTiming.ANY))
        values["chamber"] = Chamber(**chamber)
        values["style"] = Style(values["style"])
        return cls(**values)


@dataclass(frozen=True)
class Variability:
    """The named knobs: how different people, rooms and annotations are.

    `overlap` is the single difficulty knob: 0 keeps each gesture's signature at its nominal
    size, 1 shrinks every distinguishing feature toward its nearest neighbour (pat sound toward
    rub friction, squeeze pressure toward resting contact) and widens the spread between
    people, so class distributions overlap smoothly more as it grows.

    `force`, the three style shares and `noise_timing` ask for hard people: a weaker
    population, more light pressers or re-appliers, construction noise inside the baseline.
    """

    strength: float = 0.45
    """Log-spread of force between people (0.45: the 10-90 % range is about 0.55x-1.8x)."""
    force: float = 1.0
    """Multiplier on the population's median force (0.5: every typical person half as strong).
    The named styles keep their own levels (P13 about 0.3, P8 about 1.6)."""
    light_share: float = 0.06
    """Fraction of people who are light pressers (P13)."""
    reapply_share: float = 0.04
    """Fraction of people who squeeze by releasing and re-applying (P16)."""
    strong_patter_share: float = 0.06
    """Fraction of strong continuous patters (P8); typical people are the rest."""
    tempo: float = 0.22
    """Log-spread of stroke and pat rates between people."""
    irregularity: float = 0.35
    """Mean irregularity of a person (0..1), see `Person.irregularity`."""
    inflation_pa: float = 300.0
    """SD of the chamber's inflation between sessions, around 1000 Pa gauge."""
    noise: float = 1.0
    """Multiplier on room noise reaching the microphone."""
    construction: float = 0.0
    """Fraction of sessions recorded with construction noise nearby."""
    noise_timing: NoiseTiming = NoiseTiming.ANY
    """Where the construction bursts fall in a noisy session (`NoiseTiming`)."""
    combine: float = 7 / 32
    """Fraction of people who combine gestures by accident (7 of 32 in the paper)."""
    artifacts: float = 1.0
    """Multiplier on body shifts and re-grips."""
    label_noise: float = 0.10
    """Chance that the annotator gives a bout a confusable label. With the jitter below, the
    calibration knob: these two put the paper's pipeline at about 89 % on the default corpus,
    next to the paper's 88 % (docs/perception.md), without blurring the gestures themselves."""
    annotation_jitter_s: float = 0.35
    """SD of the annotator's boundary placement (marking by eye on plots)."""
    overlap: float = 0.3
    """Difficulty, 0..1: how much the classes' distributions overlap."""

    def __post_init__(self) -> None:
        if not 0.0 <= self.overlap <= 1.0:
            raise ValueError("overlap is in [0, 1]")
        for name in ("combine", "construction", "label_noise", "irregularity", *SHARES):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} is a fraction in [0, 1]")
        if sum(getattr(self, name) for name in SHARES) > 1.0 + 1e-9:
            raise ValueError(f"{' + '.join(SHARES)} is at most 1 (typical people are the rest)")
        if not self.force > 0.0:
            raise ValueError("force is a positive multiplier")
        timings = [t.value for t in NoiseTiming]
        if self.noise_timing not in timings:
            raise ValueError(f"noise_timing is one of {', '.join(timings)}")
        object.__setattr__(self, "noise_timing", NoiseTiming(self.noise_timing))

    def style_weights(self) -> dict[Style, float]:
        """Share of each style in the population, typical people taking what is left."""
        named = {style: getattr(self, name) for name, style in SHARES.items()}
        return {Style.TYPICAL: 1.0 - sum(named.values()), **named}

    def to_dict(self) -> dict[str, float | str]:
        return {**asdict(self), "noise_timing": self.noise_timing.value}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Variability:
        """Read back `to_dict`; knobs missing from older manifests take their defaults."""
        values: dict[str, Any] = {}
        for f in fields(cls):
            if f.name in data:
                value = data[f.name]
                values[f.name] = NoiseTiming(value) if f.name == "noise_timing" else float(value)
        return cls(**values)


SHARES: dict[str, Style] = {
    "light_share": Style.LIGHT_PRESSER,
    "reapply_share": Style.REAPPLY_SQUEEZER,
    "strong_patter_share": Style.STRONG_PATTER,
}
"""The `Variability` knob that sets the share of each named style."""


# Nominal sizes for strength 1 at overlap 0; each one's reason is tabled in docs/touch-model.md.
NOMINAL_CONTACT_PA = 90.0
SQUEEZE_TO_CONTACT = 9.0
SQUEEZE_FLOOR = 1.0
RUB_TO_CONTACT = 0.15
PAT_TO_CONTACT = 0.6
NOMINAL_FRICTION_RMS = 7.0
NOMINAL_PAT_P2P = 600.0
RUSTLE_TO_FRICTION = 1.3
NOMINAL_INFLATION_PA = 1000.0
STYLE_WEIGHTS: dict[Style, float] = Variability().style_weights()
"""The default population: 84 % typical, 6 % light pressers, 4 % re-appliers, 6 % patters."""


def sample_chamber(rng: np.random.Generator, variability: Variability) -> Chamber:
    """A freshly inflated chamber in a room, for one session."""
    construction = bool(rng.random() < variability.construction)
    return Chamber(
        ambient_pa=float(rng.uniform(96_000.0, 102_000.0)),
        inflation_pa=float(
            np.clip(rng.normal(NOMINAL_INFLATION_PA, variability.inflation_pa), 300.0, 2500.0)
        ),
        leak_pa_per_s=float(abs(rng.normal(0.0, 0.15))),
        mic_gain=lognormal(rng, 0.1),
        room=Room.CONSTRUCTION if construction else Room.QUIET,
        room_noise_rms=0.8 * variability.noise * lognormal(rng, 0.25),
        noise_timing=variability.noise_timing,
    )


def sample_person(
    rng: np.random.Generator,
    variability: Variability | None = None,
    style: Style | None = None,
    *,
    combines: bool | None = None,
    person_id: str = "P00",
) -> Person:
    """Draw one person; `style` and `combines` pin the paper's named behaviours when given."""
    v = variability if variability is not None else Variability()
    o = v.overlap
    spread = 1.0 + o
    if style is None:
        shares = v.style_weights()
        styles = list(shares)
        weights = np.array([max(shares[s], 0.0) for s in styles])
        style = styles[int(rng.choice(len(styles), p=weights / weights.sum()))]
    if combines is None:
        combines = bool(rng.random() < v.combine)

    strength = v.force * lognormal(rng, v.strength * spread)
    tempo = lognormal(rng, v.tempo * spread)
    mean_irr = v.irregularity
    irregularity = float(rng.beta(1.0 + 8.0 * mean_irr, 1.0 + 8.0 * (1.0 - mean_irr)))
    squeeze_ratio = SQUEEZE_TO_CONTACT * lognormal(rng, 0.3 * spread)
    pat_p2p = NOMINAL_PAT_P2P * strength**0.6 * lognormal(rng, 0.35 * spread)
    continuity = float(rng.beta(2.0, 3.0))
    single_squeeze = False
    reapply = False
    shift_rate = 0.02 * lognormal(rng, 0.5)
    pat_rate = 2.2 * tempo * lognormal(rng, 0.1)
    if style is Style.LIGHT_PRESSER:
        strength = 0.3 * lognormal(rng, 0.1)
        squeeze_ratio = 2.4 * lognormal(rng, 0.1)
        pat_p2p = 0.6 * NOMINAL_PAT_P2P * lognormal(rng, 0.15)
        continuity = 0.1
        shift_rate = 0.06
    elif style is Style.REAPPLY_SQUEEZER:
        reapply = True
    elif style is Style.STRONG_PATTER:
        strength = 1.6 * lognormal(rng, 0.1)
        pat_p2p = 1.8 * NOMINAL_PAT_P2P * lognormal(rng, 0.1)
        pat_rate = 2.7 * lognormal(rng, 0.05)
        continuity = 0.92
        single_squeeze = True

    contact = NOMINAL_CONTACT_PA * strength * lognormal(rng, 0.2)
    friction = NOMINAL_FRICTION_RMS * strength**0.5 * lognormal(rng, 0.3) * (1.0 - 0.6 * o)
    rub_p2p = 5.0 * friction
    pat_p2p = rub_p2p * max(pat_p2p / rub_p2p, 1.0) ** (1.0 - o)
    squeeze_ratio = SQUEEZE_FLOOR * max(squeeze_ratio / SQUEEZE_FLOOR, 1.0) ** (1.0 - o)
    rub_ratio = RUB_TO_CONTACT * (1.0 + 1.5 * o)

    return Person(
        person_id=person_id,
        style=style,
        strength=strength,
        contact_pa=contact,
        squeeze_pa=contact * squeeze_ratio,
        rub_pa=contact * rub_ratio * lognormal(rng, 0.25),
        pat_pa=contact * PAT_TO_CONTACT * lognormal(rng, 0.25),
        rub_friction_rms=friction,
        pat_impact_p2p=pat_p2p,
        squeeze_rustle_rms=friction * RUSTLE_TO_FRICTION * lognormal(rng, 0.25),
        rub_rate_hz=1.5 * tempo * lognormal(rng, 0.1),
        pat_rate_hz=pat_rate,
        squeeze_rise_s=0.7 / math.sqrt(tempo) * lognormal(rng, 0.2),
        irregularity=irregularity,
        continuity=continuity,
        breath_hz=float(rng.uniform(0.2, 0.33)),
        breath_pa=4.0 * math.sqrt(strength) * lognormal(rng, 0.3),
        sway_pa=5.0 * lognormal(rng, 0.4),
        fidget_rms=friction * (0.05 + 0.4 * o) * lognormal(rng, 0.4),
        combine_prob=float(rng.uniform(0.3, 0.7)) if combines else 0.0,
        combine_strength=float(rng.uniform(0.35, 0.7)),
        regrip_prob=0.0 if reapply else float(min(0.6, 0.08 * v.artifacts * lognormal(rng, 0.6))),
        shift_rate_hz=shift_rate * v.artifacts * (1.0 + 2.0 * o),
        single_squeeze=single_squeeze,
        reapply_squeeze=reapply,
        chamber=sample_chamber(rng, v),
    )


def with_chamber(person: Person, chamber: Chamber) -> Person:
    """The same person meeting another chamber (used by the endless session)."""
    return replace(person, chamber=chamber)
