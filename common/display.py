"""Messages and bus figures as text, for ``huggiebot bus`` and logs.

A message is always one line: small arrays inline and compact, large ones (depth frames,
pictures) summarised, text quoted when it holds spaces or line breaks, gesture probabilities
labelled with the gesture names. ``message_json`` is the same message as one JSON object.
"""

from __future__ import annotations

import json
import re
import time
from collections.abc import Iterable, Mapping, Sequence
from typing import Any, Final

import numpy as np

from common.messages import GESTURES, Message, ServiceStatus
from common.rates import Intervals, SeqGaps

INLINE_MAX: Final = 32
"""Arrays with up to this many elements are shown whole; larger ones as a summary."""

_LABELLED: Final = {("gesture_estimate", "probabilities"), ("behavior_decision", "probabilities")}
"""Fields that hold one probability per gesture, in ``GESTURES`` order."""

_PLAIN_TEXT = re.compile(r"[^\s\"'=,:{}()\[\]]+")
_OUR_ENCODING = re.compile(r"^application/msgpack;huggiebot\.([a-z0-9_]+)\.v(\d+)$")


def _float(value: float) -> str:
    return f"{value:.4f}".rstrip("0").rstrip(".") or "0"


def _text(value: str) -> str:
    return value if _PLAIN_TEXT.fullmatch(value) else json.dumps(value)


def _nested(value: Any) -> str:
    if isinstance(value, list):
        return "[" + ",".join(_nested(v) for v in value) + "]"
    return _scalar(value)


def _scalar(value: Any) -> str:
    if isinstance(value, bool) or value is None:
        return str(value)
    if isinstance(value, float):
        return _float(value)
    if isinstance(value, str):
        return _text(value)
    return str(value)


def array_summary(arr: np.ndarray[Any, Any]) -> str:
    """``<uint16 480x640>``: dtype and shape, for arrays too large to show."""
    return f"<{arr.dtype} {'x'.join(map(str, arr.shape))}>"


def value_text(value: Any) -> str:
    """One field's value, compact and on one line."""
    if isinstance(value, np.ndarray):
        return _nested(value.tolist()) if value.size <= INLINE_MAX else array_summary(value)
    if isinstance(value, tuple | list):
        return "(" + ",".join(value_text(v) for v in value) + ")"
    if isinstance(value, dict):
        return "{" + ",".join(f"{_text(str(k))}:{value_text(v)}" for k, v in value.items()) + "}"
    return _scalar(value)


def _probability(p: float) -> str:
    text = f"{p:.2f}"
    return "1" if text == "1.00" else text.removeprefix("0")


def field_text(kind: str, name: str, value: Any) -> str:
    if (kind, name) in _LABELLED and len(value) == len(GESTURES):
        pairs = zip(GESTURES, value, strict=True)
        return "{" + ",".join(f"{g}:{_probability(p)}" for g, p in pairs) + "}"
    return value_text(value)


def stamp(t: float) -> str:
    """``HH:MM:SS.mmm`` in local time."""
    return time.strftime("%H:%M:%S", time.localtime(t)) + f".{int(t * 1000) % 1000:03d}"


def selected(msg: Message, names: Sequence[str] | None = None) -> dict[str, Any]:
    """The message's fields, or only ``names`` among them (in the order asked)."""
    values = msg.to_dict()
    if not names:
        return values
    return {n: values[n] for n in names if n in values}


def format_message(key: str, msg: Message, names: Sequence[str] | None = None) -> str:
    """``stamp key kind field=value ...``; ``t`` is the stamp unless ``names`` asks for it."""
    fields = selected(msg, names)
    if not names:
        fields.pop("t")
    text = " ".join(f"{n}={field_text(msg.KIND, n, v)}" for n, v in fields.items())
    return f"{stamp(msg.t)} {key} {msg.KIND} {text}".rstrip()


def json_value(value: Any) -> Any:
    """A field as JSON: arrays as lists, or a summary object when large."""
    if isinstance(value, np.ndarray):
        if value.size <= INLINE_MAX:
            return value.tolist()
        return {"dtype": str(value.dtype), "shape": list(value.shape), "summary": True}
    if isinstance(value, tuple | list):
        return [json_value(v) for v in value]
    if isinstance(value, dict):
        return {str(k): json_value(v) for k, v in value.items()}
    return value


def message_json(
    key: str, msg: Message, names: Sequence[str] | None = None, skew_s: float | None = None
) -> str:
    """One JSON object: ``{"key", "kind", "fields"}``, and ``skew_s`` for a skewed stamp."""
    out: dict[str, Any] = {
        "key": key,
        "kind": msg.KIND,
        "fields": {n: json_value(v) for n, v in selected(msg, names).items()},
    }
    if skew_s is not None:
        out["skew_s"] = round(skew_s, 3)
    return json.dumps(out, separators=(",", ":"))


def encoding_kind(encoding: str) -> tuple[str, int] | None:
    """The (kind, version) our publishers name in a sample's encoding; None if not ours."""
    m = _OUR_ENCODING.match(encoding)
    return (m.group(1), int(m.group(2))) if m else None


def table(headers: Sequence[str], rows: Iterable[Sequence[str]]) -> str:
    """Columns padded to their widest cell, two spaces apart."""
    body = [list(r) for r in rows]
    widths = [max(len(h), *(len(r[i]) for r in body)) for i, h in enumerate(headers)]
    lines = [headers, *body]
    return "\n".join(
        "  ".join(c.ljust(w) for c, w in zip(line, widths, strict=True)).rstrip() for line in lines
    )


def duration(seconds: float) -> str:
    """``42s``, ``3m05s``, ``2h07m``, ``3d04h``."""
    s = int(seconds)
    if s < 60:
        return f"{s}s"
    if s < 3600:
        return f"{s // 60}m{s % 60:02d}s"
    if s < 86400:
        return f"{s // 3600}h{s % 3600 // 60:02d}m"
    return f"{s // 86400}d{s % 86400 // 3600:02d}h"


LIST_HEADERS: Final = (
    "ROBOT",
    "SERVICE",
    "STATE",
    "UPTIME",
    "RECEIVED",
    "PUBLISHED",
    "DROPPED",
    "ERRORS",
)


def service_rows(
    alive: Iterable[tuple[str, str]], statuses: Mapping[tuple[str, str], ServiceStatus]
) -> list[list[str]]:
    """One row per (robot, service) with a token or a status, sorted.

    A service with a token and no status yet shows ``alive`` and dashes; one with a status but
    no token (it has just stopped, or its token has not reached us) is marked ``no token``.
    DROPPED is invalid + overflow.
    """
    tokens = set(alive)
    rows = []
    for who in sorted(tokens | set(statuses)):
        st = statuses.get(who)
        if st is None:
            rows.append([*who, "alive", "-", "-", "-", "-", "-"])
            continue
        state = st.state if who in tokens else f"{st.state} (no token)"
        rows.append(
            [
                *who,
                state,
                duration(st.uptime_s),
                str(st.received),
                str(st.published),
                str(st.dropped_invalid + st.dropped_overflow),
                str(st.handler_errors),
            ]
        )
    return rows


def _ms(seconds: float) -> str:
    return f"{seconds * 1000:.1f} ms"


def hz_line(key: str, stats: Intervals | None, seq: SeqGaps, new: int) -> str:
    """One ``bus hz`` report line for one key."""
    if stats is None:
        return f"{key}: {new} message(s) so far, no interval yet"
    quiet = "  (no new messages)" if new == 0 else ""
    back = f", {seq.back} back" if seq.back else ""
    return (
        f"{key}: rate {stats.rate_hz:.2f} Hz  mean {_ms(stats.mean_s)}  std {_ms(stats.std_s)}"
        f"  min {_ms(stats.min_s)}  max {_ms(stats.max_s)}  window {stats.count}"
        f"  gaps {seq.gaps} ({seq.missing} missing{back}){quiet}"
    )
