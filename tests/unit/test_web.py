"""The page server on a real loopback socket: what a page gets, and what it may not do."""

from __future__ import annotations

import asyncio
import json
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import aiohttp
import pytest

from common.web import ListenError, PageServer, bind, is_loopback, parse_listen
from tests.helpers.procs import wait_until

pytestmark = pytest.mark.unit


@pytest.fixture
def folder(tmp_path: Path) -> Path:
    (tmp_path / "index.html").write_text("<html>the page</html>")
    (tmp_path / "page.js").write_text("'use strict';")
    (tmp_path.parent / "secret.txt").write_text("not for pages")
    return tmp_path


def serve(folder: Path, **kwargs: Any) -> Iterator[PageServer]:
    server = PageServer(folder, bind("127.0.0.1", 0), **kwargs)
    stop = threading.Event()
    thread = threading.Thread(target=server.serve, args=(stop,), daemon=True)
    thread.start()
    try:
        yield server
    finally:
        stop.set()
        thread.join(timeout=5)


@pytest.fixture
def server(folder: Path) -> Iterator[PageServer]:
    yield from serve(folder, keep=("state",), greeting={"type": "hello", "robot": "huggie"})


def run(coro: Any) -> Any:
    return asyncio.run(asyncio.wait_for(coro, 10))


async def fetch(url: str) -> tuple[int, str]:
    async with aiohttp.ClientSession() as s, s.get(url) as r:
        return r.status, await r.text()


async def received(url: str, n: int, send: list[str] | None = None, **kw: Any) -> list[Any]:
    async with aiohttp.ClientSession() as s, s.ws_connect(url, **kw) as ws:
        for text in send or []:
            await ws.send_str(text)
        return [json.loads((await ws.receive()).data) for _ in range(n)]


def base(server: PageServer) -> str:
    return server.url().rstrip("/")


def test_listen_addresses_are_checked() -> None:
    assert parse_listen("127.0.0.1:8470") == ("127.0.0.1", 8470)
    assert parse_listen("[::1]:80") == ("::1", 80)
    for bad in ("8470", "host:", ":80", "h:99999", "h:x"):
        with pytest.raises(ListenError):
            parse_listen(bad)
    assert is_loopback("127.0.0.2") and is_loopback("::1") and is_loopback("localhost")
    assert not is_loopback("0.0.0.0") and not is_loopback("10.0.0.1") and not is_loopback("robot")


def test_a_port_in_use_is_a_clear_error() -> None:
    held = bind("127.0.0.1", 0)
    with pytest.raises(ListenError, match=r"cannot listen on 127\.0\.0\.1"):
        bind("127.0.0.1", held.getsockname()[1])
    held.close()


def test_the_page_and_its_files_are_served_and_nothing_else(server: PageServer) -> None:
    assert run(fetch(base(server) + "/")) == (200, "<html>the page</html>")
    assert run(fetch(base(server) + "/static/page.js"))[0] == 200
    assert run(fetch(base(server) + "/static/"))[0] in (403, 404)  # no listing
    assert run(fetch(base(server) + "/static/../secret.txt"))[0] in (403, 404)
    assert run(fetch(base(server) + "/static/%2e%2e/secret.txt"))[0] in (403, 404)


def test_a_page_gets_the_latest_kept_messages_when_it_connects(server: PageServer) -> None:
    server.send({"type": "state", "state": "inviting"})
    server.send({"type": "state", "state": "hugging"})
    server.send({"type": "speech", "text": "not kept"})
    hello, latest = run(received(base(server) + "/ws", 2))
    assert hello == {"type": "hello", "robot": "huggie"}
    assert latest == {"type": "state", "state": "hugging"}


def test_page_messages_reach_the_worker_and_garbage_is_answered(server: PageServer) -> None:
    got = run(received(base(server) + "/ws", 3, send=["{bad json", "[1]", '{"type": "request"}']))
    errors = [m for m in got if m["type"] == "error"]
    assert len(errors) == 2 and server.counters.bad_messages == 2
    assert wait_until(server.take, 5) == [{"type": "request"}]


def test_another_sites_page_cannot_open_the_socket(server: PageServer) -> None:
    with pytest.raises(aiohttp.WSServerHandshakeError) as refused:
        run(received(base(server) + "/ws", 1, headers={"Origin": "http://evil.example"}))
    assert refused.value.status == 403 and server.counters.refused == 1
    own = {"Origin": base(server)}
    assert run(received(base(server) + "/ws", 1, headers=own))[0]["type"] == "hello"


def test_with_a_token_the_page_and_socket_need_it(folder: Path) -> None:
    for server in serve(folder, token="s3cret"):
        assert server.url().endswith("/?token=s3cret")
        plain = server.url().split("?")[0]
        assert run(fetch(plain))[0] == 403
        assert run(fetch(plain + "?token=wrong"))[0] == 403
        assert run(fetch(server.url()))[0] == 200
        with pytest.raises(aiohttp.WSServerHandshakeError):
            run(received(plain + "ws", 1))
        server.send({"type": "x"})
        assert run(received(plain + "ws?token=s3cret", 0)) == []


def test_a_display_only_page_refuses_messages(folder: Path) -> None:
    for server in serve(folder, takes_messages=False):
        [answer] = run(received(base(server) + "/ws", 1, send=['{"type": "request"}']))
        assert answer == {"type": "error", "reason": "this page takes no messages"}
        assert server.take() == []


def test_with_no_page_open_only_kept_messages_are_made(server: PageServer) -> None:
    server.send({"type": "chest", "t": [float("nan")]})  # not kept, nobody listens: not encoded
    server.send({"type": "state", "state": "idle"})
    _hello, latest = run(received(base(server) + "/ws", 2))
    assert latest == {"type": "state", "state": "idle"}
