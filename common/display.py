"""One readable line per message, for ``huggiebot bus echo`` and logs."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from common.messages import Message


def _value(value: Any) -> str:
    if isinstance(value, np.ndarray):
        if value.size <= 12:
            return np.array2string(value, precision=2, separator=",", max_line_width=10_000)
        return f"<{value.dtype} {'x'.join(map(str, value.shape))}>"
    if isinstance(value, float):
        return f"{value:.4f}".rstrip("0").rstrip(".")
    if isinstance(value, tuple):
        return "(" + ",".join(_value(v) for v in value) + ")"
    if isinstance(value, dict):
        return "{" + ",".join(f"{k}:{_value(v)}" for k, v in value.items()) + "}"
    return str(value)


def format_message(key: str, msg: Message) -> str:
    stamp = time.strftime("%H:%M:%S", time.localtime(msg.t)) + f".{int(msg.t * 1000) % 1000:03d}"
    fields = " ".join(
        f"{name}={_value(value)}" for name, value in msg.to_dict().items() if name != "t"
    )
    return f"{stamp} {key} {msg.KIND} {fields}"
