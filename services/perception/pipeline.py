"""The two ways from chest samples to windows: the paper's, and ours.

A pipeline fixes what the live stream hands the classifier (window length, how often, the
microphone's and the pressure's references, the context features) and how training labels a
window. The model file names its pipeline, so the service runs the stream the model was
trained with.

- **paper** (§06): W = 50 samples (1.1 s), overlap 37 in training, a window every 10 samples
  live, the baseline median of the first 150 samples subtracted, a window labelled by a
  gesture covering more than T = 0.75 of it. The comparison row.
- **robust** (ours): a 0.8 s window every 5 samples (0.11 s), labelled by a gesture covering
  more than half of it, so a gesture is named about 0.3-0.5 s after it starts instead of
  0.7-1 s; the microphone measured above the room's floor tracked through the hug (minimum
  statistics), so construction noise inside the baseline or during the hug is not heard as
  rubbing; pressure relative to the person's own contact pressure, so a light presser's
  squeeze stands out from their resting hands; the contact pressure and the floor as context
  features; a rub or pat named with a probability under 0.5 answered as hold, since those are
  what noise is mistaken for (squeezes, read from pressure, are not held back). Chosen on
  validation people (benchmarks/perception_populations.py --choose), reported on people never
  seen in docs/perception.md.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields, replace
from typing import Any

from services.perception.stream import CONTEXT_NAMES, StreamSettings

RATE_HZ = 45.0
DOUBTFUL = ("rub", "pat")
"""The classes ambient noise is mistaken for (the paper: construction read as rubbing)."""


class PipelineError(ValueError):
    """A pipeline description that this version cannot run."""


@dataclass(frozen=True)
class Pipeline:
    name: str
    window: int  # samples on the 45 Hz grid
    overlap: int  # training segmentation: a window every window - overlap samples
    threshold: float  # a gesture labels a window it covers more than this share of
    step: int  # live: a window every step samples
    mic_floor_samples: int = 0  # 0: the paper's baseline median for the microphone
    scale_ref_pa: float = 0.0  # 0: pressure in pascal; else relative to the person's contact
    context: tuple[str, ...] = ()
    doubtful_min_p: float = 0.0  # a rub or pat less likely than this is answered as hold

    @property
    def span_s(self) -> float:
        return self.window / RATE_HZ

    def stream(self, step: int | None = None) -> StreamSettings:
        """The live stream's settings (``step``: the training segmentation's or another)."""
        return StreamSettings(
            window=self.window,
            step=self.step if step is None else step,
            rate_hz=RATE_HZ,
            mic_floor_samples=self.mic_floor_samples,
            scale_ref_pa=self.scale_ref_pa,
            context=self.context,
        )

    def training_stream(self) -> StreamSettings:
        return self.stream(step=self.window - self.overlap)

    def with_scale(self, scale_ref_pa: float) -> Pipeline:
        return replace(self, scale_ref_pa=scale_ref_pa) if self.scale_ref_pa else self

    def to_dict(self) -> dict[str, Any]:
        doc = asdict(self)
        doc["context"] = list(self.context)
        return doc

    @classmethod
    def from_dict(cls, doc: dict[str, Any]) -> Pipeline:
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(doc) - names)
        optional = {"mic_floor_samples", "scale_ref_pa", "context", "doubtful_min_p"}
        missing = sorted(names - set(doc) - optional)
        if unknown or missing:
            raise PipelineError(f"pipeline fields unknown {unknown}, missing {missing}")
        try:
            pipe = cls(**{**doc, "context": tuple(doc.get("context", ()))})
        except TypeError as exc:
            raise PipelineError(f"unreadable pipeline: {exc}") from None
        pipe.check()
        return pipe

    def check(self) -> None:
        if not 8 <= self.window <= 1000 or not 0 <= self.overlap < self.window:
            raise PipelineError(f"impossible window/overlap {self.window}/{self.overlap}")
        if not 0 < self.threshold <= 1 or not 1 <= self.step <= 1000:
            raise PipelineError(f"impossible threshold/step {self.threshold}/{self.step}")
        if not 0 <= self.doubtful_min_p < 1:
            raise PipelineError(f"impossible doubtful_min_p {self.doubtful_min_p}")
        unknown = [c for c in self.context if c not in CONTEXT_NAMES]
        if unknown:
            raise PipelineError(f"unknown context features {unknown}")


PAPER = Pipeline("paper", window=50, overlap=37, threshold=0.75, step=10)
ROBUST = Pipeline(
    "robust",
    window=36,
    overlap=31,
    threshold=0.5,
    step=5,
    mic_floor_samples=68,
    scale_ref_pa=90.0,
    context=CONTEXT_NAMES,
    doubtful_min_p=0.5,
)
PIPELINES = {p.name: p for p in (PAPER, ROBUST)}


def pipeline_named(name: str) -> Pipeline:
    try:
        return PIPELINES[name]
    except KeyError:
        raise PipelineError(f"unknown pipeline {name!r}; known: {sorted(PIPELINES)}") from None


def pipeline_of(meta: Any) -> Pipeline:
    """The pipeline a model file's metadata names (older files: the paper's, at their W/O/T)."""
    doc = dict(getattr(meta, "pipeline", None) or {"name": "paper"})
    if set(doc) == {"name"}:
        base = pipeline_named(str(doc["name"]))
        pipe = replace(base, window=meta.window, overlap=meta.overlap, threshold=meta.threshold)
    else:
        pipe = Pipeline.from_dict(doc)
    if (pipe.window, pipe.overlap, pipe.threshold) != (meta.window, meta.overlap, meta.threshold):
        raise PipelineError(
            f"the model's pipeline says W={pipe.window} O={pipe.overlap} T={pipe.threshold}, "
            f"its metadata W={meta.window} O={meta.overlap} T={meta.threshold}"
        )
    pipe.check()
    return pipe
