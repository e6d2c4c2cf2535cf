"""Visitors as scenario files: the format's model, its parser and the expected outcome.

A scenario file (TOML, docs/scenarios.md) names who comes to the robot, how they walk, whether
they accept its invitation, what their hands do in the hug and how it ends, who else is in
view, and what the robot should do about it (``[expect]``). ``parse`` reads it into the model
(``model.py``) with errors that name the file and the key; ``outcome.py`` checks what a run
did against the expectation. All of it is pure: ``sim/world.py`` plays the visitors and
``huggiebot sim --scenario`` runs and checks them.
"""

from sim.scenario.model import (
    Acceptance,
    Ending,
    Expect,
    Other,
    ScenarioSpec,
    VisitorSpec,
    Walk,
    Waypoint,
)
from sim.scenario.parse import ScenarioError, load, load_all, parse

__all__ = [
    "Acceptance",
    "Ending",
    "Expect",
    "Other",
    "ScenarioError",
    "ScenarioSpec",
    "VisitorSpec",
    "Walk",
    "Waypoint",
    "load",
    "load_all",
    "parse",
]
