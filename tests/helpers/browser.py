"""A real Chromium (Debian's ``chromium``) driven by Playwright, for the web pages' tests.

Playwright never downloads a browser here: it is pointed at the system's Chromium. Every
console message and page error is collected, so a test can demand that there were none.
"""

from __future__ import annotations

import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

import pytest

FLAGS = (
    "--no-sandbox",  # needed as root
    "--disable-gpu",
    "--disable-dev-shm-usage",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
)


def chromium_path() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser")


@dataclass
class Console:
    """What the page said in the browser's console, and the errors it threw."""

    messages: list[tuple[str, str]] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)

    def problems(self) -> list[str]:
        said = [f"{kind}: {text}" for kind, text in self.messages if kind in ("error", "warning")]
        return said + [f"page error: {e}" for e in self.errors]


@contextmanager
def chromium() -> Iterator[Any]:
    """A headless Chromium (a Playwright Browser); the test is skipped if none is installed."""
    path = chromium_path()
    if path is None:
        pytest.skip("no chromium installed (apt-get install chromium; scripts/check does it)")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=path, headless=True, args=list(FLAGS))
        try:
            yield browser
        finally:
            browser.close()


def watch_console(page: Any) -> Console:
    console = Console()
    page.on("console", lambda m: console.messages.append((m.type, m.text)))
    page.on("pageerror", lambda e: console.errors.append(str(e)))
    return console


SAMPLE_JS = """([selector, attr, ms, every]) => new Promise((done) => {
  const el = document.querySelector(selector);
  const out = [];
  const t0 = performance.now();
  const timer = setInterval(() => {
    out.push([performance.now() - t0, el.getAttribute(attr)]);
    if (performance.now() - t0 >= ms) { clearInterval(timer); done(out); }
  }, every);
})"""
"""Samples an attribute every ``every`` ms for ``ms`` ms inside the page: [[t_ms, value], ...]."""


def sample(
    page: Any, selector: str, attr: str, ms: int, every: int = 20
) -> list[tuple[float, str]]:
    return [(float(t), str(v)) for t, v in page.evaluate(SAMPLE_JS, [selector, attr, ms, every])]
