"""A service's web page: static files and one WebSocket, served from a thread of its own.

The face (``huggiebot face``) and the operator's console (``huggiebot console``) are ordinary
bus services whose users look at a browser. :class:`PageServer` serves a folder of plain HTML,
CSS and JavaScript at ``/`` and ``/static/``, and pushes JSON messages to every open page over
``/ws``. Service logic stays on the runtime's worker: :meth:`PageServer.send` may be called from
any thread (the message is handed to the server's event loop), and what pages send arrives in
a queue that the worker drains (:meth:`PageServer.take`).

Safety of the socket, because a page can ask the robot to move:

- it binds to a loopback address unless told otherwise (:func:`parse_listen`), and a service
  that can be commanded refuses any other address without a token;
- with a token, ``/`` and ``/ws`` need ``?token=`` (compared in constant time);
- a WebSocket whose ``Origin`` is not the page's own host is refused, so another web site open
  in the operator's browser cannot talk to the robot (cross-site WebSocket hijacking);
- a message that is not a JSON object with a ``type`` is answered with an error and counted.

The latest message of each *kept* type (a state, a position) is sent to a page when it
connects, so a page opened late is complete at once. A page that cannot keep up loses its
oldest messages (counted), never the service its time.
"""

from __future__ import annotations

import asyncio
import contextlib
import hmac
import ipaddress
import json
import logging
import queue
import socket
import threading
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

from aiohttp import WSMsgType, web

log = logging.getLogger("huggiebot.web")

CLIENT_QUEUE = 256  # messages waiting for one page before its oldest are dropped
INBOX = 256  # page messages waiting for the worker
MAX_MESSAGE = 4096  # bytes of one message from a page
_POLL_S = 0.1


class ListenError(ValueError):
    """A listen address that cannot be used; the message says why."""


def parse_listen(text: str) -> tuple[str, int]:
    """``HOST:PORT`` (``[v6]:PORT`` for IPv6) → (host, port); port 0 picks a free one."""
    host, sep, port = text.rpartition(":")
    host = host.removeprefix("[").removesuffix("]")
    if not sep or not host or not port.isdigit() or int(port) > 65535:
        raise ListenError(f"expected HOST:PORT such as 127.0.0.1:8470, not {text!r}")
    return host, int(port)


def check_listen(text: str) -> str:
    """A settings check: ``text`` parses as ``HOST:PORT``."""
    parse_listen(text)
    return text


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def bind(host: str, port: int) -> socket.socket:
    """A listening socket, bound before the service starts, so a port in use is a clear error
    at start rather than a failed thread later."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind((host, port))
    except OSError as exc:
        sock.close()
        raise ListenError(f"cannot listen on {host}:{port}: {exc.strerror or exc}") from None
    sock.listen(16)
    sock.setblocking(False)
    return sock


@dataclass
class PageCounters:
    pages: int = 0  # open WebSockets now
    connections: int = 0  # WebSockets accepted so far
    refused: int = 0  # bad token or foreign origin
    bad_messages: int = 0  # page messages that were not a JSON object with a type
    dropped: int = 0  # messages a slow page never got
    inbox_full: int = 0  # page messages the worker had no room for


@dataclass(eq=False)
class _Page:
    ws: web.WebSocketResponse
    outbox: asyncio.Queue[str] = field(default_factory=lambda: asyncio.Queue(CLIENT_QUEUE))


class PageServer:
    """Serves ``folder`` (its ``index.html`` at ``/``) and a WebSocket at ``/ws``."""

    def __init__(
        self,
        folder: Path,
        sock: socket.socket,
        *,
        token: str = "",
        keep: Iterable[str] = (),
        greeting: dict[str, Any] | None = None,
        takes_messages: bool = True,
    ) -> None:
        """``keep``: the message types a page gets the latest of when it connects;
        ``takes_messages`` False: a page that only shows (what it sends is refused)."""
        self.folder = folder
        self.sock = sock
        self.token = token
        self.keep = frozenset(keep)
        self.takes_messages = takes_messages
        self.counters = PageCounters()
        self._latest: dict[str, str] = {}
        if greeting is not None:
            self._latest["hello"] = json.dumps(greeting)
        self._pages: set[_Page] = set()
        self._inbox: queue.Queue[dict[str, Any]] = queue.Queue(INBOX)
        self._loop: asyncio.AbstractEventLoop | None = None
        self._lock = threading.Lock()

    @property
    def address(self) -> tuple[str, int]:
        host, port = self.sock.getsockname()[:2]
        return str(host), int(port)

    def url(self, host: str | None = None) -> str:
        bound, port = self.address
        shown = host or ("127.0.0.1" if bound in ("0.0.0.0", "::") else bound)
        shown = f"[{shown}]" if ":" in shown else shown
        query = f"?token={self.token}" if self.token else ""
        return f"http://{shown}:{port}/{query}"

    # any thread ------------------------------------------------------------------------------
    def send(self, message: dict[str, Any]) -> None:
        """Push ``message`` (with a ``type``) to every page; kept types also to later pages.
        With no page open, a message that is not kept costs nothing (the console forwards
        every chest sample)."""
        kept = message["type"] in self.keep or message["type"] == "hello"
        if not kept and self.counters.pages == 0:
            return
        text = json.dumps(message, allow_nan=False)
        with self._lock:
            if kept:
                self._latest[message["type"]] = text
            loop = self._loop
        if loop is not None:
            with contextlib.suppress(RuntimeError):  # the loop closed meanwhile
                loop.call_soon_threadsafe(self._fan_out, text)

    def take(self) -> list[dict[str, Any]]:
        """The page messages that arrived since the last call, oldest first."""
        out: list[dict[str, Any]] = []
        with contextlib.suppress(queue.Empty):
            while True:
                out.append(self._inbox.get_nowait())
        return out

    # the server's thread ------------------------------------------------------------------
    def serve(self, stop: threading.Event) -> None:
        """Run until ``stop`` is set (the runtime's thread target)."""
        asyncio.run(self._serve(stop))

    async def _serve(self, stop: threading.Event) -> None:
        app = web.Application()
        app.router.add_get("/", self._index)
        app.router.add_get("/ws", self._socket)
        app.router.add_static("/static/", self.folder, show_index=False)
        runner = web.AppRunner(app, access_log=None, handle_signals=False)
        await runner.setup()
        await web.SockSite(runner, self.sock).start()
        with self._lock:
            self._loop = asyncio.get_running_loop()
        try:
            while not stop.is_set():
                await asyncio.sleep(_POLL_S)
        finally:
            with self._lock:
                self._loop = None
            for page in list(self._pages):
                await page.ws.close()
            await runner.cleanup()

    def _allowed(self, request: web.Request) -> bool:
        if not self.token:
            return True
        return hmac.compare_digest(request.query.get("token", ""), self.token)

    async def _index(self, request: web.Request) -> web.StreamResponse:
        if not self._allowed(request):
            self.counters.refused += 1
            return web.Response(status=403, text="this page needs its token: ?token=...")
        return web.FileResponse(self.folder / "index.html", headers={"Cache-Control": "no-store"})

    def _same_origin(self, request: web.Request) -> bool:
        origin = request.headers.get("Origin")
        if origin is None:  # not a browser (a script, a test): nothing to hijack
            return True
        return urlsplit(origin).netloc == request.host

    async def _socket(self, request: web.Request) -> web.StreamResponse:
        if not self._allowed(request) or not self._same_origin(request):
            self.counters.refused += 1
            log.warning(
                "WebSocket refused from %s (origin %s): %s",
                request.remote,
                request.headers.get("Origin", "-"),
                "bad token" if not self._allowed(request) else "another site's page",
            )
            return web.Response(status=403, text="refused")
        ws = web.WebSocketResponse(heartbeat=10.0, max_msg_size=MAX_MESSAGE)
        await ws.prepare(request)
        page = _Page(ws)
        with self._lock:
            latest = list(self._latest.values())
        for text in latest:
            page.outbox.put_nowait(text)
        self._pages.add(page)
        self.counters.connections += 1
        self.counters.pages = len(self._pages)
        sender = asyncio.create_task(self._drain(page))
        try:
            async for frame in ws:
                if frame.type == WSMsgType.TEXT:
                    await self._received(page, frame.data)
        finally:
            self._pages.discard(page)
            self.counters.pages = len(self._pages)
            sender.cancel()
        return ws

    async def _received(self, page: _Page, data: str) -> None:
        try:
            message = json.loads(data)
        except ValueError:
            message = None
        if not isinstance(message, dict) or not isinstance(message.get("type"), str):
            self.counters.bad_messages += 1
            self._offer(page, {"type": "error", "reason": "expected a JSON object with a type"})
            return
        if not self.takes_messages:
            self.counters.bad_messages += 1
            self._offer(page, {"type": "error", "reason": "this page takes no messages"})
            return
        try:
            self._inbox.put_nowait(message)
        except queue.Full:
            self.counters.inbox_full += 1
            self._offer(page, {"type": "error", "reason": "the service is busy; try again"})

    def _fan_out(self, text: str) -> None:
        for page in self._pages:
            self._offer_text(page, text)

    def _offer(self, page: _Page, message: dict[str, Any]) -> None:
        self._offer_text(page, json.dumps(message))

    def _offer_text(self, page: _Page, text: str) -> None:
        if page.outbox.full():
            page.outbox.get_nowait()
            self.counters.dropped += 1
        page.outbox.put_nowait(text)

    async def _drain(self, page: _Page) -> None:
        with contextlib.suppress(ConnectionError, RuntimeError):
            while not page.ws.closed:
                await page.ws.send_str(await page.outbox.get())
