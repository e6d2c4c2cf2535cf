"""Typed, layered configuration.

Each section is a frozen dataclass. Values come, later winning, from: the defaults (which run
the whole simulation on one machine), a TOML file (``--config`` or ``HUGGIEBOT_CONFIG``),
environment variables (what compose sets), and command-line flags. The ``bus`` section reads
``HUGGIEBOT_<FIELD>``; every other section reads ``HUGGIEBOT_<SECTION>_<FIELD>``. A bad value
fails at start with a message that names the setting, where it came from and what is allowed.
"""

from __future__ import annotations

import dataclasses
import difflib
import json
import math
import os
import re
import tomllib
import types
import typing
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, TypeVar

from common.keys import check_robot_id, check_service_name  # InvalidKeyError is a ValueError

ENV_PREFIX = "HUGGIEBOT_"
DEFAULT_PORT = 7447

T = TypeVar("T")


class ConfigError(ValueError):
    """A setting with a value that cannot be used; the message says which and why."""


def setting(default: Any, help: str, **meta: Any) -> Any:
    """A dataclass field with the help text and the limits the loader checks."""
    if isinstance(default, list | dict | set):
        raise TypeError("use tuples for sequence defaults")
    return field(default=default, metadata={"help": help, **meta})


_ENDPOINT = re.compile(r"^(tcp|udp|tls|quic|ws|unixsock-stream)/(.+)$")
_HOST_PORT = re.compile(r"^(\[[0-9a-fA-F:]+\]|[A-Za-z0-9.\-]+):(\d{1,5})$")


def check_endpoint(endpoint: str) -> str:
    m = _ENDPOINT.match(endpoint)
    if not m:
        raise ValueError(
            f"{endpoint!r} is not a Zenoh endpoint like tcp/127.0.0.1:7447 "
            "(protocols: tcp, udp, tls, quic, ws, unixsock-stream)"
        )
    if m.group(1) in ("tcp", "udp", "tls", "quic", "ws"):
        hp = _HOST_PORT.match(m.group(2))
        if not hp or int(hp.group(2)) > 65535:
            raise ValueError(f"{endpoint!r} needs host:port with a port of 0-65535")
    return endpoint


@dataclass(frozen=True)
class BusSettings:
    robot: str = setting("huggie", "robot id; the first part of every key", check=check_robot_id)
    mode: Literal["peer", "client", "router"] = setting(
        "peer", "Zenoh mode: peer needs no router; client needs one; router is one"
    )
    port: int = setting(
        DEFAULT_PORT,
        "loopback rendezvous port used by the default endpoints",
        lo=1,
        hi=65535,
    )
    listen: tuple[str, ...] | None = setting(
        None,
        "endpoints to listen on (default by mode: peer tcp/127.0.0.1:<port> and a free port; "
        "router tcp/127.0.0.1:<port>; client none)",
        check=check_endpoint,
    )
    connect: tuple[str, ...] | None = setting(
        None,
        "endpoints to connect to (default: tcp/127.0.0.1:<port> for peer and client)",
        check=check_endpoint,
    )
    multicast: bool = setting(False, "Zenoh multicast scouting (off: loopback has no multicast)")
    lease_ms: int = setting(
        3000, "transport lease: a silent peer is declared gone after this", lo=500, hi=600_000
    )
    no_router: Literal["retry", "exit"] = setting(
        "retry", "client mode with no router reachable: keep retrying, or exit with an error"
    )
    retry_s: float = setting(2.0, "seconds between connection attempts in client mode", lo=0.1)
    certs: Path | None = setting(  # noqa: RUF009 (None is immutable; setting() adds the help)
        None,
        "folder with ca.pem and this process's <identity>.pem and .key: mutual TLS to the "
        "router, whose access table decides what each identity may put and read (client or "
        "router mode; default endpoints become tls/). None: an open bus, for development",
    )
    identity: str | None = setting(
        None,
        "the name on this process's certificate (default: the service's own name)",
        check=check_service_name,
    )

    def __post_init__(self) -> None:
        if self.certs is not None and self.mode == "peer":
            raise ConfigError(
                "bus certs is set but mode is peer: peers talk to each other directly, past "
                "the router's access control; use mode client (HUGGIEBOT_MODE=client) with a "
                "router that has the same certificate folder"
            )

    @property
    def secure(self) -> bool:
        return self.certs is not None

    def _default(self, port: int | str) -> str:
        return f"{'tls' if self.secure else 'tcp'}/127.0.0.1:{port}"

    def listen_endpoints(self) -> tuple[str, ...]:
        if self.listen is not None:
            return self.listen
        if self.mode == "peer":
            return (self._default(self.port), self._default(0))
        if self.mode == "router":
            return (self._default(self.port),)
        return ()

    def connect_endpoints(self) -> tuple[str, ...]:
        if self.connect is not None:
            return self.connect
        return () if self.mode == "router" else (self._default(self.port),)


@dataclass(frozen=True)
class LogSettings:
    format: Literal["console", "json"] = setting("console", "log format: readable or JSON lines")
    level: Literal["debug", "info", "warning", "error"] = setting("info", "log level")


@dataclass(frozen=True)
class RuntimeSettings:
    status_period_s: float = setting(1.0, "seconds between status messages", lo=0.05, hi=3600)
    inbox: int = setting(
        4096, "bounded queue between Zenoh's threads and the service's worker", lo=1, hi=10**7
    )
    max_skew_s: float = setting(
        30.0,
        "messages stamped further than this from the receiver's clock are refused "
        "(0: off, for replays of old recordings)",
        lo=0.0,
    )


@dataclass(frozen=True)
class Source:
    """Where the layers come from; tests pass their own environment."""

    file: Path | None = None
    env: Mapping[str, str] = field(default_factory=lambda: dict(os.environ))
    overrides: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    overrides_are_text: bool = False  # command-line options arrive as text, like the env

    def with_section(self, section: str, values: Mapping[str, Any]) -> Source:
        """These layers plus a service's own command-line options (text, like the env)."""
        return dataclasses.replace(
            self, overrides={**self.overrides, section: values}, overrides_are_text=True
        )

    def file_data(self) -> dict[str, Any]:
        path = self.file
        if path is None and self.env.get(ENV_PREFIX + "CONFIG"):
            path = Path(self.env[ENV_PREFIX + "CONFIG"])
        if path is None:
            return {}
        try:
            with open(path, "rb") as fh:
                return tomllib.load(fh)
        except FileNotFoundError:
            raise ConfigError(f"config file {path} does not exist") from None
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError(f"config file {path} is not valid TOML: {exc}") from None


def env_name(section: str, name: str) -> str:
    return (
        f"{ENV_PREFIX}{name.upper()}"
        if section == "bus"
        else (f"{ENV_PREFIX}{section.upper()}_{name.upper()}")
    )


def load(cls: type[T], section: str, source: Source | None = None) -> T:
    """Build one settings section from defaults, file, environment and overrides."""
    source = source or Source()
    file_section = source.file_data().get(section, {})
    if not isinstance(file_section, dict):
        raise ConfigError(f"config file: [{section}] must be a table")
    hints = typing.get_type_hints(cls)
    known = {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = set(file_section) - known
    if unknown:
        raise ConfigError(
            f"config file: [{section}] has unknown setting(s) {sorted(unknown)}; "
            f"known: {sorted(known)}"
        )
    values: dict[str, Any] = {}
    for f in dataclasses.fields(cls):  # type: ignore[arg-type]
        env_key = env_name(section, f.name)
        layers: list[tuple[str, Any, bool]] = []
        if f.name in file_section:
            layers.append((f"config file [{section}] {f.name}", file_section[f.name], False))
        if env_key in source.env:
            layers.append((f"environment {env_key}", source.env[env_key], True))
        if f.name in source.overrides.get(section, {}):
            layers.append(
                (
                    f"option --{f.name.replace('_', '-')}",
                    source.overrides[section][f.name],
                    source.overrides_are_text,
                )
            )
        for origin, raw, from_text in layers:
            values[f.name] = _coerce(hints[f.name], raw, from_text, f.metadata, origin)
    return cls(**values)


def _coerce(hint: Any, raw: Any, from_text: bool, meta: Mapping[str, Any], origin: str) -> Any:
    try:
        return _convert(hint, raw, from_text, meta)
    except ValueError as exc:
        raise ConfigError(f"{origin}={raw!r}: {exc}") from None


def _convert(hint: Any, raw: Any, from_text: bool, meta: Mapping[str, Any]) -> Any:
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (typing.Union, types.UnionType) and type(None) in args:
        if raw is None or (from_text and raw.strip().lower() in ("", "none")):
            return None
        inner = next(a for a in args if a is not type(None))
        return _convert(inner, raw, from_text, meta)
    if origin is Literal:
        value = raw.strip().lower() if from_text else raw
        if value not in args:
            raise ValueError(f"allowed values are {', '.join(map(str, args))}")
        return value
    if origin is tuple:
        items = [s.strip() for s in raw.split(",") if s.strip()] if from_text else raw
        if not isinstance(items, list | tuple):
            raise ValueError("expected a list")
        return tuple(_convert(args[0], item, from_text, meta) for item in items)
    if hint is bool:
        return _to_bool(raw, from_text)
    if hint in (int, float):
        return _to_number(hint, raw, from_text, meta)
    if hint is str or hint is Path:
        if not isinstance(raw, str):
            raise ValueError("expected text")
        check: Callable[[str], str] | None = meta.get("check")
        value = check(raw) if check else raw
        return Path(value) if hint is Path else value
    raise TypeError(f"unsupported setting type {hint}")


def _to_bool(raw: Any, from_text: bool) -> bool:
    if from_text:
        text = raw.strip().lower()
        if text in ("1", "true", "yes", "on"):
            return True
        if text in ("0", "false", "no", "off"):
            return False
        raise ValueError("expected true or false")
    if not isinstance(raw, bool):
        raise ValueError("expected true or false")
    return raw


def _to_number(hint: type, raw: Any, from_text: bool, meta: Mapping[str, Any]) -> Any:
    kind = "an integer" if hint is int else "a number"
    try:
        if from_text:
            value = hint(raw.strip())
        elif isinstance(raw, bool) or not isinstance(raw, int if hint is int else int | float):
            raise ValueError
        else:
            value = hint(raw)
    except ValueError:
        raise ValueError(f"expected {kind}") from None
    lo, hi = meta.get("lo"), meta.get("hi")
    if math.isnan(value) or (lo is not None and value < lo) or (hi is not None and value > hi):
        raise ValueError(
            f"must be between {lo if lo is not None else '-inf'} and "
            f"{hi if hi is not None else 'inf'}"
        )
    return value


NOT_SETTINGS = ("CONFIG", "FAULT_INJECTION")
"""Variables of ours that are not settings: the config file's path, the test-only fault hook."""


def unknown_variables(
    env: Mapping[str, str], sections: Iterable[tuple[type, str]], everything: bool
) -> list[str]:
    """One sentence per ``HUGGIEBOT_*`` variable that no setting reads, with the nearest known
    name: a misspelled variable is otherwise silently ignored. ``everything``: ``sections``
    are all there are (``config show``); else only variables named after one of them are
    judged (a service cannot tell another service's variable from a misspelling)."""
    known = {ENV_PREFIX + n for n in NOT_SETTINGS}
    prefixes = []
    for cls, section in sections:
        known |= {env_name(section, f.name) for f in dataclasses.fields(cls)}
        if section != "bus":
            prefixes.append(f"{ENV_PREFIX}{section.upper()}_")
    out = []
    for key in sorted(env):
        if not key.startswith(ENV_PREFIX) or key in known:
            continue
        if not everything and not key.startswith(tuple(prefixes)):
            continue
        near = difflib.get_close_matches(key, sorted(known), n=1, cutoff=0.6)
        hint = f"; did you mean {near[0]}?" if near else ""
        out.append(f"{key} is not a setting and is ignored{hint}")
    return out


def toml_value(value: Any) -> str | None:
    """A setting's value as TOML, as ``--config`` reads it back; None for an unset setting."""
    if value is None:
        return None
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return repr(value)
    if isinstance(value, list | tuple):
        items = [toml_value(v) for v in value]
        return "[" + ", ".join(i for i in items if i is not None) + "]"
    return json.dumps(str(value))


def describe(cls: type, section: str) -> list[tuple[str, str, str, str]]:
    """(env name, file key, default, help) for every setting of a section: docs and --help."""
    rows = []
    for f in dataclasses.fields(cls):
        default = f.default if f.default is not dataclasses.MISSING else "-"
        rows.append(
            (
                env_name(section, f.name),
                f"[{section}] {f.name}",
                repr(default),
                f.metadata.get("help", ""),
            )
        )
    return rows
