"""The view's layout and command line: the blueprint builds, windows, the default sink."""

from __future__ import annotations

import argparse
from collections.abc import Iterator
from pathlib import Path

import pytest
import rerun as rr

from common.tools import view
from common.view import layout, text
from common.view.sinks import web_url

pytestmark = pytest.mark.unit


@pytest.fixture(autouse=True)
def strict_rerun() -> Iterator[None]:
    rr.set_strict_mode(True)
    yield
    rr.set_strict_mode(False)


def test_the_blueprint_builds_live_and_for_a_recording() -> None:
    assert layout.blueprint() is not None
    assert layout.blueprint(span=(1.8e9, 1.8e9 + 60.0)) is not None


def test_windows_follow_the_cursor_live_and_cover_a_recording() -> None:
    live = layout.time_range(30.0, None)
    assert live.start.kind == "cursor_relative" and live.end.kind == "cursor_relative"
    whole = layout.time_range(30.0, (1.8e9, 1.8e9 + 60.0))
    assert whole.start.kind == "absolute" and whole.end.kind == "absolute"


def _args(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    view.configure(parser)
    return parser.parse_args(list(argv))


def test_the_default_sink_is_a_window_with_a_display_and_the_web_without() -> None:
    assert view.sink_of(_args(), display=True) == "spawn"
    assert view.sink_of(_args(), display=False) == "web"
    assert view.sink_of(_args("--web"), display=True) == "web"
    assert view.sink_of(_args("--save", "x.rrd"), display=True) == "save"
    assert view.sink_of(_args("--spawn", "--file", "x.mcap"), display=False) == "spawn"
    with pytest.raises(SystemExit):
        _args("--save", "x.rrd", "--web")
    assert _args("--file", "a.mcap").file == Path("a.mcap")


def test_the_web_url_points_the_viewer_at_the_loopback_server() -> None:
    assert web_url(9090, 9876) == (
        "http://127.0.0.1:9090/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A9876%2Fproxy"
    )


def test_probabilities_read_as_class_and_value() -> None:
    assert text.probabilities((0.11, 0.22, 0.1, 0.57)) == "hold .11 rub .22 pat .10 squeeze .57"
    assert text.probabilities((1.0, 0.0, 0.0, 0.0)) == "hold 1.00 rub .00 pat .00 squeeze .00"
