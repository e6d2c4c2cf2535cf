"""The console's settings (section ``[console]``, env ``HUGGIEBOT_CONSOLE_<FIELD>``) and the
command-line options that set them."""

from __future__ import annotations

from dataclasses import dataclass

from common.config import setting
from common.options import Option
from common.web import check_listen


@dataclass(frozen=True)
class ConsoleSettings:
    http: str = setting(
        "127.0.0.1:8471",
        "HOST:PORT of the page; any address but loopback needs a token",
        check=check_listen,
    )
    token: str = setting(
        "", "the page's token (?token=...); 'auto' makes a fresh one; empty: none (loopback only)"
    )
    operator: str = setting("", "the operator's name in each request (default: user@console)")


OPTIONS = (
    Option(
        "--http",
        "http",
        "where the page is served (default 127.0.0.1:8471; another address needs --token)",
        metavar="HOST:PORT",
    ),
    Option("--token", "token", "the page's token, or 'auto' for a fresh one"),
    Option("--operator", "operator", "the operator's name in each request"),
)
