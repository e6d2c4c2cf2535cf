"""Named populations: sets of `Variability` knobs that ask the simulator for hard people.

Each is a single `Variability`, so every person of a corpus is drawn from the same knobs;
"all" mixes the hard cases by its shares (not by drawing whole populations per person).
`huggiebot synth populations` lists them; `huggiebot synth corpus OUT --population NAME`
uses one (knob options given with it override its values).
"""

from __future__ import annotations

from dataclasses import replace

from sim.touch.person import NoiseTiming, Variability

LIGHT = Variability(force=0.45, light_share=0.3, strong_patter_share=0.0)
"""Weak hands: typical people at 0.45x the default force, 30 % P13-like light pressers."""
NOISY = Variability(construction=1.0, noise_timing=NoiseTiming.BASELINE)
"""Construction in every session, one burst always over the baseline, more over the gestures."""

LAB = Variability(construction=0.3, light_share=0.15)
"""Training data a lab would record: some sessions noisy, some people light (not a test set)."""

POPULATIONS: dict[str, tuple[str, Variability]] = {
    "default": ("the calibrated default population: 84 % typical, quiet rooms", Variability()),
    "light": (
        "light pressers: typical people at 0.45x the default force (the default's weakest "
        "30 %), 30 % P13-like light pressers, no strong patters",
        LIGHT,
    ),
    "noisy": (
        "construction in every session: one burst always covers the baseline window "
        "(the first 3.3 s after the hands land), random bursts over the gestures",
        NOISY,
    ),
    "noisy-gestures": (
        "construction in every session, only after the baseline window: a clean baseline, "
        "noise over the gestures",
        replace(NOISY, noise_timing=NoiseTiming.GESTURES),
    ),
    "combined": (
        "light and noisy at once",
        replace(LIGHT, construction=1.0, noise_timing=NoiseTiming.BASELINE),
    ),
    "reapply": (
        "every person squeezes by releasing and re-applying the pressure (P16)",
        Variability(light_share=0.0, reapply_share=1.0, strong_patter_share=0.0),
    ),
    "lab": (
        "a lab's elicitation study, what the default model is trained on: construction nearby "
        "in 30 % of the sessions (at any time), 15 % light pressers",
        LAB,
    ),
    "all": (
        "every hard case in one population: force 0.7x, 20 % light pressers, 20 % "
        "re-appliers, 6 % strong patters, construction over the baseline in half the sessions",
        Variability(
            force=0.7,
            light_share=0.2,
            reapply_share=0.2,
            strong_patter_share=0.06,
            construction=0.5,
            noise_timing=NoiseTiming.BASELINE,
        ),
    ),
}


def population(name: str) -> Variability:
    """The knobs of a named population; an unknown name is refused with the list."""
    if name not in POPULATIONS:
        raise ValueError(f"unknown population {name!r}; known: {', '.join(POPULATIONS)}")
    return POPULATIONS[name][1]
