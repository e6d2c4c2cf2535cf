"""Perception's settings (section ``[perception]``, env ``HUGGIEBOT_PERCEPTION_<FIELD>``) and
the command-line options that set them."""

from __future__ import annotations

from dataclasses import dataclass

from common.config import setting
from common.options import Option


@dataclass(frozen=True)
class PerceptionSettings:
    model: str = setting("models/gesture.onnx", "gesture model file written by 'huggiebot train'")
    all_robots: bool = setting(False, "serve every robot id on the bus, not only ours")
    step: int = setting(
        0,
        "classify every N samples; 0: the model's pipeline's own (paper 10, ours 5)",
        lo=0,
        hi=1000,
    )
    stale_s: float = setting(0.5, "no chest sample for this long: the stream is stale", lo=0.05)


OPTIONS = (
    Option("--model", "model", "model file (default models/gesture.onnx)"),
    Option("--all-robots", "all_robots", "serve every robot on the bus", const="true"),
)
