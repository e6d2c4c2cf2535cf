"""A key expression given on a tool's command line, made absolute."""

from __future__ import annotations

from common.keys import ROOT, Keys


def resolve_key(keys: Keys, keyexpr: str) -> str:
    """``keyexpr`` as it is when it starts with ``huggiebot/``, else under the robot's tree:
    ``chest/sample`` is ``huggiebot/<robot>/chest/sample``."""
    return keyexpr if keyexpr.startswith(ROOT + "/") else f"{ROOT}/{keys.robot}/{keyexpr}"
