"""Simulated sense of touch: the HuggieChest back chamber's pressure and microphone at 45 Hz.

The model (`simulate_hug`) turns a `Person` and a `HugScript` into what the chest board
sends, with per-sample ground truth; `corpus` builds the elicitation-study data set the
gesture classifier is trained on; `stream` feeds the fake serial board. docs/touch-model.md
explains every parameter; docs/corpus-format.md the files.
"""

from sim.touch.annotate import Annotation, annotate
from sim.touch.corpus import (
    Corpus,
    HugRecord,
    UserRecord,
    balanced_latin_square,
    generate_corpus,
    read_corpus,
    study_plan,
    write_corpus,
)
from sim.touch.labels import INSTRUCTED_ACTIONS, LABEL_NAMES, ROBOT_RESPONSES, Action, Label
from sim.touch.model import HugTrace, simulate_hug
from sim.touch.person import Chamber, Person, Room, Style, Variability, sample_person
from sim.touch.script import (
    HugScript,
    RobotMove,
    Segment,
    TimedSegment,
    idle_script,
    instructed_hug_script,
    natural_hug_script,
)
from sim.touch.sensors import SAMPLE_RATE_HZ, SensorSpec
from sim.touch.stream import Sample, endless_session, iter_samples

__all__ = [
    "INSTRUCTED_ACTIONS",
    "LABEL_NAMES",
    "ROBOT_RESPONSES",
    "SAMPLE_RATE_HZ",
    "Action",
    "Annotation",
    "Chamber",
    "Corpus",
    "HugRecord",
    "HugScript",
    "HugTrace",
    "Label",
    "Person",
    "RobotMove",
    "Room",
    "Sample",
    "Segment",
    "SensorSpec",
    "Style",
    "TimedSegment",
    "UserRecord",
    "Variability",
    "annotate",
    "balanced_latin_square",
    "endless_session",
    "generate_corpus",
    "idle_script",
    "instructed_hug_script",
    "iter_samples",
    "natural_hug_script",
    "read_corpus",
    "sample_person",
    "simulate_hug",
    "study_plan",
    "write_corpus",
]
