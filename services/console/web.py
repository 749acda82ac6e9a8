"""The console's web side: the page, its login and its WebSocket, on a thread of their own.

An aiohttp server runs its event loop on one thread. It serves ``static/`` (the page, no CDN),
answers ``/api/session``, ``/api/login`` and ``/api/logout``, and keeps one WebSocket per page
at ``/ws``: every update the service broadcasts goes to every page in order (each page has a
queue and a writer; a page that falls :data:`QUEUE_LENGTH` updates behind is closed, and
reconnects), and every text a page sends goes to ``on_text(text, role, reply)``.

Requests that carry an ``Origin`` other than the console's own are refused (403), and so is a
WebSocket without one, so that no other site's page can drive the console from a browser.
With a :class:`~.sessions.Sessions`, the page and WebSocket need a session cookie (HttpOnly,
SameSite=Strict), whose role decides what the page may do; without, every page has the
console's anonymous role, or ``viewer`` when its address asks for it (``/?role=viewer``).
"""

from __future__ import annotations

import asyncio
import json
import logging
import threading
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from aiohttp import WSMsgType, web

from .errors import LoginError
from .sessions import Sessions

log = logging.getLogger("tandem.console")

STATIC = Path(__file__).with_name("static")
COOKIE = "tandem_console"
QUEUE_LENGTH = 2000
"""Updates a page may fall behind before it is closed (it reconnects and gets a snapshot)."""

Reply = Callable[[dict[str, Any]], None]
"""Sends one JSON object to the page that sent a control (from any thread)."""


@dataclass(frozen=True)
class WebOptions:
    """How the page is served.

    Attributes:
        host: Address to listen on.
        port: Port to listen on (0: any free one).
        origins: Origins allowed besides the console's own (``http://host:port``).
        anonymous_role: The role of a page when there is no login.
        test_cell: The page may inject gestures (it shows their control).
    """

    host: str = "127.0.0.1"
    port: int = 8080
    origins: tuple[str, ...] = ()
    anonymous_role: str = "operator"
    test_cell: bool = False


class WebServer:
    """The page's server.

    Args:
        options: Where and how to serve.
        sessions: Logins (``None``: no login; :attr:`WebOptions.anonymous_role` for all).
        clock: Monotonic seconds, for the sessions' expiry.
        snapshot: The updates a page gets on connecting (called on the server's thread;
            it must be safe there).
        on_text: ``(text, role, reply)`` for every message a page sends.
    """

    def __init__(
        self,
        options: WebOptions,
        sessions: Sessions | None,
        clock: Callable[[], float],
        snapshot: Callable[[], list[dict[str, Any]]],
        on_text: Callable[[str, str, Reply], None],
    ) -> None:
        self.options = options
        self.sessions = sessions
        self.clock = clock
        self.snapshot = snapshot
        self.on_text = on_text
        self.loop = asyncio.new_event_loop()
        self.port = options.port
        self._pages: set[asyncio.Queue[str | None]] = set()
        self._ready = threading.Event()
        self._failure: BaseException | None = None
        self._thread = threading.Thread(target=self._serve, name="console-web", daemon=True)
        self._runner: web.AppRunner | None = None
        self._files = {path.name: path for path in STATIC.iterdir() if path.is_file()}

    # --- lifetime (from the service thread) -------------------------------------------------

    def start(self, timeout_s: float = 10.0) -> None:
        """Starts serving; raises OSError when the port cannot be had."""
        self._thread.start()
        self._ready.wait(timeout_s)
        if self._failure is not None:
            raise OSError(f"cannot serve on {self.address}: {self._failure}")

    def stop(self) -> None:
        if self._thread.is_alive():
            asyncio.run_coroutine_threadsafe(self._shutdown(), self.loop).result(timeout=5)
            self.loop.call_soon_threadsafe(self.loop.stop)
            self._thread.join(timeout=5)

    @property
    def pages(self) -> int:
        """Pages connected now."""
        return len(self._pages)

    @property
    def address(self) -> str:
        return f"http://{self.options.host}:{self.port}"

    def broadcast(self, updates: list[dict[str, Any]]) -> None:
        """Sends ``updates`` to every page, in order (from any thread)."""
        if updates:
            text = json.dumps({"updates": updates})
            self.loop.call_soon_threadsafe(self._enqueue_all, text)

    # --- the server's thread ----------------------------------------------------------------

    def _serve(self) -> None:
        asyncio.set_event_loop(self.loop)
        try:
            self.loop.run_until_complete(self._start())
        except OSError as error:
            self._failure = error
            self._ready.set()
            return
        self._ready.set()
        self.loop.run_forever()

    async def _start(self) -> None:
        app = web.Application(middlewares=[self._origin_check])
        app.router.add_get("/", self._index)
        app.router.add_get("/ws", self._websocket)
        app.router.add_get("/api/session", self._session)
        app.router.add_post("/api/login", self._login)
        app.router.add_post("/api/logout", self._logout)
        app.router.add_get("/static/{name}", self._static)
        app.router.add_get("/favicon.ico", self._no_icon)
        self._runner = web.AppRunner(app, access_log=None)
        await self._runner.setup()
        site = web.TCPSite(self._runner, self.options.host, self.options.port)
        await site.start()
        server = site._server  # the port actually bound, when asked for 0
        sockets = getattr(server, "sockets", None) or ()
        if sockets:
            self.port = sockets[0].getsockname()[1]

    async def _shutdown(self) -> None:
        for queue in list(self._pages):
            queue.put_nowait(None)
        if self._runner is not None:
            await self._runner.cleanup()

    def _enqueue_all(self, text: str) -> None:
        for queue in list(self._pages):
            if queue.qsize() >= QUEUE_LENGTH:
                log.warning("a page fell %d updates behind: closing it", QUEUE_LENGTH)
                self._pages.discard(queue)
                queue.put_nowait(None)
            else:
                queue.put_nowait(text)

    def _allowed_origins(self, request: web.Request) -> set[str]:
        own = {f"http://{self.options.host}:{self.port}"}
        if self.options.host in ("127.0.0.1", "localhost", "::1", "0.0.0.0", "::"):
            own |= {f"http://localhost:{self.port}", f"http://127.0.0.1:{self.port}"}
        return own | set(self.options.origins)

    @web.middleware
    async def _origin_check(self, request: web.Request, handler: Any) -> web.StreamResponse:
        origin = request.headers.get("Origin")
        if origin is not None and origin not in self._allowed_origins(request):
            log.warning("refused a request from origin %s", origin)
            return web.json_response({"error": f"origin {origin} refused"}, status=403)
        if request.path == "/ws" and origin is None:
            return web.json_response({"error": "a WebSocket needs an Origin"}, status=403)
        response: web.StreamResponse = await handler(request)
        return response

    def _role(self, request: web.Request) -> str:
        """The role of the request's page; raises LoginError without a valid session."""
        return self._access(request)[0]

    def _access(self, request: web.Request) -> tuple[str, float | None]:
        """The role of the request's page and when its session expires [s, monotonic;
        ``None``: never]; raises LoginError without a valid session."""
        if self.sessions is None:
            asked = request.query.get("role", "")
            return ("viewer" if asked == "viewer" else self.options.anonymous_role), None
        session = self.sessions.check(request.cookies.get(COOKIE), self.clock())
        return session.role, session.expires

    async def _index(self, request: web.Request) -> web.StreamResponse:
        return web.FileResponse(STATIC / "index.html", headers={"Cache-Control": "no-store"})

    async def _no_icon(self, request: web.Request) -> web.Response:
        return web.Response(status=204)

    async def _static(self, request: web.Request) -> web.StreamResponse:
        """One of the page's files, by name (no paths: nothing else is reachable)."""
        path = self._files.get(request.match_info["name"])
        if path is None:
            raise web.HTTPNotFound()
        return web.FileResponse(path, headers={"Cache-Control": "no-cache"})

    async def _session(self, request: web.Request) -> web.Response:
        login = self.sessions is not None
        try:
            role = self._role(request)
        except LoginError as error:
            return web.json_response({"login": login, "error": str(error)}, status=401)
        return web.json_response(
            {"login": login, "role": role, "test_cell": self.options.test_cell}
        )

    async def _login(self, request: web.Request) -> web.Response:
        if self.sessions is None:
            return web.json_response({"error": "this console has no login"}, status=400)
        try:
            data = await request.json()
            name, password = data["user"], data["password"]
            if not isinstance(name, str) or not isinstance(password, str):
                raise TypeError
        except (ValueError, KeyError, TypeError):
            return web.json_response({"error": "expected {user, password}"}, status=400)
        try:
            token, session = await asyncio.get_running_loop().run_in_executor(
                None, self.sessions.login, name, password, self.clock()
            )
        except LoginError as error:
            log.warning("login refused for %r", name)
            return web.json_response({"error": str(error)}, status=401)
        log.info("%s logged in as %s", session.user, session.role)
        response = web.json_response({"role": session.role})
        response.set_cookie(COOKIE, token, httponly=True, samesite="Strict")
        return response

    async def _logout(self, request: web.Request) -> web.Response:
        if self.sessions is not None:
            self.sessions.logout(request.cookies.get(COOKIE))
        response = web.json_response({})
        response.del_cookie(COOKIE)
        return response

    async def _websocket(self, request: web.Request) -> web.StreamResponse:
        try:
            role, expires = self._access(request)
        except LoginError as error:
            return web.json_response({"error": str(error)}, status=401)
        socket = web.WebSocketResponse(heartbeat=10.0, max_msg_size=1 << 16)
        await socket.prepare(request)
        queue: asyncio.Queue[str | None] = asyncio.Queue()
        if expires is not None:  # the page is closed when its session ends, and asks again
            asyncio.get_running_loop().call_later(
                max(0.0, expires - self.clock()), queue.put_nowait, None
            )
        queue.put_nowait(json.dumps({"hello": {"role": role, "login": bool(self.sessions)}}))
        queue.put_nowait(json.dumps({"updates": self.snapshot()}))
        self._pages.add(queue)
        writer = asyncio.ensure_future(self._write(socket, queue))
        loop = asyncio.get_running_loop()

        def reply(message: dict[str, Any]) -> None:
            loop.call_soon_threadsafe(queue.put_nowait, json.dumps({"reply": message}))

        try:
            async for message in socket:
                if message.type != WSMsgType.TEXT:
                    reply({"ok": False, "error": "expected a text message"})
                    continue
                try:
                    role = self._role(request)  # a session may expire while the page is open
                except LoginError as error:
                    reply({"ok": False, "error": str(error), "login": True})
                    break
                self.on_text(message.data, role, reply)
        finally:
            self._pages.discard(queue)
            queue.put_nowait(None)
            await writer
        return socket

    async def _write(self, socket: web.WebSocketResponse, queue: asyncio.Queue[str | None]) -> None:
        while (text := await queue.get()) is not None:
            try:
                await socket.send_str(text)
            except (ConnectionError, RuntimeError):
                break
        await socket.close()
