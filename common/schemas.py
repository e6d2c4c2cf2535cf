"""JSON Schemas of the bus messages, generated from their declarations in ``common.messages``.

A recording names each channel's message kind with one of these, so a reader that has never
seen this project learns what a payload holds. A message is the msgpack array
``[kind, version, seq, t, field...]``; numpy arrays travel as msgpack extension 1
(``common.codec``), which JSON cannot express, so their schema describes that form in words.
"""

from __future__ import annotations

import json
from typing import Any

from common import fields as f
from common.messages import Message

ENCODING = "jsonschema"


def check_schema(check: f.Check) -> dict[str, Any]:
    """The JSON Schema of one field check."""
    if isinstance(check, f.Int):
        return {"type": "integer", "minimum": check.lo, "maximum": check.hi}
    if isinstance(check, f.Real):
        return {"type": "number", "minimum": check.lo, "maximum": check.hi}
    if isinstance(check, f.Bool):
        return {"type": "boolean"}
    if isinstance(check, f.Text):
        out: dict[str, Any] = {"type": "string", "maxLength": check.max_len}
        if check.choices is not None:
            out["enum"] = sorted(check.choices)
        return out
    if isinstance(check, f.Optional):
        return {"anyOf": [check_schema(check.inner), {"type": "null"}]}
    if isinstance(check, f.Tuple):
        item = check_schema(check.item)
        return {"type": "array", "items": item, "minItems": check.length, "maxItems": check.length}
    if isinstance(check, f.List):
        return {"type": "array", "items": check_schema(check.item), "maxItems": check.max_len}
    if isinstance(check, f.Mapping):
        return {
            "type": "object",
            "maxProperties": check.max_items,
            "additionalProperties": {"type": ["number", "string", "boolean", "null"]},
        }
    if isinstance(check, f.Array):
        dims = "x".join("N" if d is None else str(d) for d in check.shape)
        return {
            "description": f"numpy array {dims} of {'/'.join(check.dtypes[:2])} as msgpack "
            "extension 1: dtype code (u8), rank (u8), shape (u32 LE each), raw LE bytes"
        }
    return {"description": type(check).__name__}


def message_schema(cls: type[Message]) -> dict[str, Any]:
    """The schema of one message kind: a fixed array, its items named by ``title``."""
    items: list[dict[str, Any]] = [
        {"title": "kind", "const": cls.KIND},
        {"title": "version", "const": cls.VERSION},
    ]
    for name, check in cls._checks:
        items.append({"title": name, **check_schema(check)})
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": f"huggiebot.{cls.KIND}",
        "description": (cls.__doc__ or cls.__name__).strip().split("\n\n")[0],
        "type": "array",
        "prefixItems": items,
        "items": False,
        "minItems": len(items),
    }


def schema_bytes(cls: type[Message]) -> bytes:
    return json.dumps(message_schema(cls), sort_keys=True).encode()
