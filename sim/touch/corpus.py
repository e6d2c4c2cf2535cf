"""A labelled corpus shaped like the paper's action-response elicitation study.

32 users x 16 hugs: four groups of four hugs, one instructed action per group (hold, rub,
pat, squeeze), a different robot response in each hug of a group (hold, rub, pat, squeeze),
orders counter-balanced with balanced (Williams) Latin squares. Each hug is annotated the way
the paper's author annotated by eye. The on-disk format is in docs/corpus-format.md.

Everything is deterministic from the seed: person u is drawn from ``default_rng([seed, 1, u])``
and hug k of person u from ``default_rng([seed, 2, u, k])``, so a corpus with more users or hugs
starts with the same people and hugs as a smaller one (except which users combine gestures by
accident and which unnamed users take a named style: their numbers are held at their shares of
the user count).
"""

from __future__ import annotations

import json
import math
import platform
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sim.touch.annotate import Annotation, annotate
from sim.touch.labels import INSTRUCTED_ACTIONS, ROBOT_RESPONSES, Action, Label
from sim.touch.model import simulate_hug
from sim.touch.person import SHARES, Person, Style, Variability, sample_person
from sim.touch.populations import population as named_population
from sim.touch.script import TimedSegment, instructed_hug_script
from sim.touch.sensors import SensorSpec

FORMAT = "huggiebot-touch-corpus"
FORMAT_VERSION = 1
MODEL_VERSION = "1.0"
NAMED_USERS: dict[int, Style] = {
    8: Style.STRONG_PATTER,
    13: Style.LIGHT_PRESSER,
    16: Style.REAPPLY_SQUEEZER,
}
"""Participants pinned to the paper's named styles (1-based numbers, as in the paper)."""
FORCED_COMBINERS: tuple[int, ...] = (6,)
"""P6 squeezed while rubbing (validation study); pinned as one of the accidental combiners."""
SAMPLES_HEADER = "t_s,pressure_pa,mic,truth,contact"
ANNOTATIONS_HEADER = "start_s,end_s,label"
TRUTH_HEADER = "start_s,end_s,action"

ProgressFn = Callable[[int, int], None]


@dataclass(frozen=True)
class UserRecord:
    user_id: str
    person: Person
    plan: tuple[tuple[Action, str], ...]
    """(instructed action, robot response) of each hug, in order."""


@dataclass(frozen=True, eq=False)
class HugRecord:
    hug_id: str
    user_id: str
    index: int
    instructed: Action
    response: str
    t: NDArray[np.float64]
    pressure_pa: NDArray[np.float64]
    mic: NDArray[np.int16]
    label: NDArray[np.int8]
    contact: NDArray[np.bool_]
    annotations: tuple[Annotation, ...]
    truth: tuple[TimedSegment, ...]

    @property
    def duration_s(self) -> float:
        return float(self.t[-1] - self.t[0]) if len(self.t) else 0.0


@dataclass(frozen=True)
class Corpus:
    seed: int
    variability: Variability
    sensor: SensorSpec
    users: tuple[UserRecord, ...]
    hugs: tuple[HugRecord, ...]
    population: str | None = None
    """Name of the population (sim.touch.populations) the knobs started from, if any."""

    def hugs_of(self, user_id: str) -> list[HugRecord]:
        return [h for h in self.hugs if h.user_id == user_id]

    def user(self, user_id: str) -> UserRecord:
        return next(u for u in self.users if u.user_id == user_id)


def balanced_latin_square(n: int) -> list[list[int]]:
    """Williams design: every condition once per position, every ordered pair once adjacent."""
    if n % 2:
        raise ValueError("a single balanced Latin square needs an even number of conditions")
    first = [0]
    for k in range(1, n):
        first.append((k + 1) // 2 if k % 2 else n - k // 2)
    return [[(c + r) % n for c in first] for r in range(n)]


def study_plan(user_index: int, hugs: int = 16) -> list[tuple[Action, str]]:
    """Instructed action and robot response of each hug of one user (0-based index)."""
    square = balanced_latin_square(4)
    per_group = math.ceil(hugs / 4)
    plan: list[tuple[Action, str]] = []
    for group, a in enumerate(square[user_index % 4]):
        responses = square[(user_index // 4 + group) % 4]
        for j in range(per_group):
            plan.append((INSTRUCTED_ACTIONS[a], ROBOT_RESPONSES[responses[j % 4]]))
    return plan[:hugs]


def user_id(index: int) -> str:
    return f"P{index + 1:02d}"


def corpus_styles(users: int, seed: int, variability: Variability) -> list[Style]:
    """Each user's style: floor(share x users) users of each named style, typical the rest.

    The paper's named participant of a style (P08, P13, P16) keeps it whenever the style's
    share is above 0 and the corpus has that many users, even where the floor is 0; the other
    places go to unnamed users in the order of ``default_rng([seed, 5]).permutation(users)``.
    At the default shares this is exactly the paper's three named users up to 33 users.
    """
    styles = [Style.TYPICAL] * users
    wanted = {s: getattr(variability, name) for name, s in SHARES.items()}
    for number, style in NAMED_USERS.items():
        if number <= users and wanted[style] > 0:
            styles[number - 1] = style
    order = [int(u) for u in np.random.default_rng([seed, 5]).permutation(users)]
    for style, share in wanted.items():
        missing = math.floor(share * users + 1e-9) - styles.count(style)
        free = [u for u in order if styles[u] is Style.TYPICAL]
        for u in free[: max(missing, 0)]:
            styles[u] = style
    return styles


def corpus_users(users: int, hugs: int, seed: int, variability: Variability) -> list[UserRecord]:
    """The study's participants with their styles and hug plans."""
    combiners = round(variability.combine * users)
    forced = [p - 1 for p in FORCED_COMBINERS if p <= users][:combiners]
    others = [u for u in np.random.default_rng([seed, 4]).permutation(users) if u not in forced]
    combining = set(forced) | {int(u) for u in others[: combiners - len(forced)]}
    styles = corpus_styles(users, seed, variability)
    records = []
    for u in range(users):
        person = sample_person(
            np.random.default_rng([seed, 1, u]),
            variability,
            styles[u],
            combines=u in combining,
            person_id=user_id(u),
        )
        records.append(UserRecord(user_id(u), person, tuple(study_plan(u, hugs))))
    return records


def iter_hugs(
    records: list[UserRecord],
    seed: int,
    variability: Variability,
    sensor: SensorSpec,
) -> Iterator[HugRecord]:
    for u, record in enumerate(records):
        for k, (action, response) in enumerate(record.plan):
            rng = np.random.default_rng([seed, 2, u, k])
            script = instructed_hug_script(record.person, action, rng, response)
            trace = simulate_hug(record.person, script, rng, sensor)
            marks = annotate(
                trace,
                np.random.default_rng([seed, 3, u, k]),
                variability.annotation_jitter_s,
                variability.label_noise,
            )
            yield HugRecord(
                hug_id=f"{record.user_id}-H{k + 1:02d}",
                user_id=record.user_id,
                index=k + 1,
                instructed=action,
                response=response,
                t=trace.t,
                pressure_pa=trace.pressure_pa,
                mic=trace.mic,
                label=trace.label,
                contact=trace.contact,
                annotations=marks,
                truth=trace.segments,
            )


def generate_corpus(
    users: int = 32,
    hugs: int = 16,
    seed: int = 0,
    *,
    variability: Variability | None = None,
    sensor: SensorSpec | None = None,
    population: str | None = None,
) -> Corpus:
    """The whole corpus in memory (about 50 MB for 32 x 16).

    `population` names a set of knobs in sim.touch.populations; `variability`, when given,
    is used instead of the population's (the name is then only recorded).
    """
    v = _knobs(variability, population)
    spec = sensor if sensor is not None else SensorSpec()
    records = corpus_users(users, hugs, seed, v)
    hugs_ = tuple(iter_hugs(records, seed, v, spec))
    return Corpus(seed, v, spec, tuple(records), hugs_, population)


def _knobs(variability: Variability | None, population: str | None) -> Variability:
    if variability is not None:
        return variability
    return named_population(population) if population is not None else Variability()


def _paths(hug: HugRecord) -> dict[str, str]:
    stem = f"{hug.user_id}/H{hug.index:02d}"
    return {
        "samples": f"{stem}.samples.csv",
        "annotations": f"{stem}.annotations.csv",
        "truth": f"{stem}.truth.csv",
    }


def _csv(header: str, columns: list[list[Any]]) -> str:
    rows = (",".join(map(str, row)) for row in zip(*columns, strict=True))
    return header + "\n" + "\n".join(rows) + "\n"


def _write_hug(root: Path, hug: HugRecord, room: str) -> dict[str, Any]:
    paths = _paths(hug)
    (root / hug.user_id).mkdir(parents=True, exist_ok=True)
    names = [Label(code).text for code in range(len(Label))]
    samples = [
        hug.t.tolist(),
        hug.pressure_pa.tolist(),
        hug.mic.tolist(),
        [names[code] for code in hug.label.tolist()],
        hug.contact.astype(np.int8).tolist(),
    ]
    (root / paths["samples"]).write_text(_csv(SAMPLES_HEADER, samples))
    marks: list[list[Any]] = [[a.start_s for a in hug.annotations]]
    marks += [[a.end_s for a in hug.annotations], [a.label for a in hug.annotations]]
    (root / paths["annotations"]).write_text(_csv(ANNOTATIONS_HEADER, marks))
    truth: list[list[Any]] = [[s.start_s for s in hug.truth], [s.end_s for s in hug.truth]]
    truth.append([s.action.value for s in hug.truth])
    (root / paths["truth"]).write_text(_csv(TRUTH_HEADER, truth))
    return {
        "hug_id": hug.hug_id,
        "user_id": hug.user_id,
        "index": hug.index,
        "instructed_action": hug.instructed.value,
        "robot_response": hug.response,
        "room": room,
        "n_samples": len(hug.t),
        "duration_s": round(hug.duration_s, 3),
        **paths,
    }


def write_corpus(
    out_dir: Path | str,
    users: int = 32,
    hugs: int = 16,
    seed: int = 0,
    *,
    variability: Variability | None = None,
    progress: ProgressFn | None = None,
    sensor: SensorSpec | None = None,
    population: str | None = None,
) -> Path:
    """Generate and write a corpus under `out_dir`; returns the directory (manifest.json inside).

    `population` and `variability` as in `generate_corpus`.
    """
    root = Path(out_dir)
    root.mkdir(parents=True, exist_ok=True)
    v = _knobs(variability, population)
    spec = sensor if sensor is not None else SensorSpec()
    records = corpus_users(users, hugs, seed, v)
    rooms = {r.user_id: r.person.chamber.room.value for r in records}
    total = sum(len(r.plan) for r in records)
    entries = []
    for done, hug in enumerate(iter_hugs(records, seed, v, spec), start=1):
        entries.append(_write_hug(root, hug, rooms[hug.user_id]))
        if progress is not None:
            progress(done, total)
    manifest = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "generator": {
            "package": "sim.touch",
            "model_version": MODEL_VERSION,
            "python": platform.python_version(),
            "numpy": np.__version__,
        },
        "seed": seed,
        "users": users,
        "hugs_per_user": hugs,
        "sample_rate_hz": spec.rate_hz,
        "labels": [lab.text for lab in Label],
        "population": population,
        "variability": v.to_dict(),
        "sensor": asdict(spec),
        "participants": [
            {
                "user_id": r.user_id,
                "style": r.person.style.value,
                "combines": r.person.combine_prob > 0,
                "room": r.person.chamber.room.value,
                "plan": [[a.value, resp] for a, resp in r.plan],
                "person": r.person.to_dict(),
            }
            for r in records
        ],
        "hugs": entries,
    }
    (root / "manifest.json").write_text(json.dumps(manifest, indent=1) + "\n")
    return root


def _columns(path: Path) -> list[list[str]]:
    lines = path.read_text().splitlines()[1:]
    if not lines:
        return []
    return [list(col) for col in zip(*(line.split(",") for line in lines), strict=True)]


def _read_hug(root: Path, entry: dict[str, Any]) -> HugRecord:
    t, pressure, mic, truth_names, contact = _columns(root / entry["samples"])
    codes = {name: code for code, name in enumerate(lab.text for lab in Label)}
    marks = _columns(root / entry["annotations"])
    annotations = (
        tuple(
            Annotation(float(a), float(b), lab)
            for a, b, lab in zip(marks[0], marks[1], marks[2], strict=True)
        )
        if marks
        else ()
    )
    segs = _columns(root / entry["truth"])
    truth = tuple(
        TimedSegment(Action(act), float(a), float(b))
        for a, b, act in zip(segs[0], segs[1], segs[2], strict=True)
    )
    return HugRecord(
        hug_id=entry["hug_id"],
        user_id=entry["user_id"],
        index=int(entry["index"]),
        instructed=Action(entry["instructed_action"]),
        response=entry["robot_response"],
        t=np.array(t, dtype=np.float64),
        pressure_pa=np.array(pressure, dtype=np.float64),
        mic=np.array(mic, dtype=np.int16),
        label=np.array([codes[name] for name in truth_names], dtype=np.int8),
        contact=np.array(contact, dtype=np.int8).astype(np.bool_),
        annotations=annotations,
        truth=truth,
    )


def read_corpus(path: Path | str) -> Corpus:
    """Load a corpus written by `write_corpus` (give the directory or its manifest.json)."""
    root = Path(path)
    if root.is_file():
        root = root.parent
    manifest = json.loads((root / "manifest.json").read_text())
    if manifest.get("format") != FORMAT or manifest.get("format_version") != FORMAT_VERSION:
        raise ValueError(f"{root} is not a {FORMAT} v{FORMAT_VERSION} corpus")
    users = tuple(
        UserRecord(
            p["user_id"],
            Person.from_dict(p["person"]),
            tuple((Action(a), resp) for a, resp in p["plan"]),
        )
        for p in manifest["participants"]
    )
    hugs = tuple(_read_hug(root, entry) for entry in manifest["hugs"])
    return Corpus(
        seed=int(manifest["seed"]),
        variability=Variability.from_dict(manifest["variability"]),
        sensor=SensorSpec(**manifest["sensor"]),
        users=users,
        hugs=hugs,
        population=manifest.get("population"),
    )
