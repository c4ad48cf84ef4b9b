"""The web side of the study service: an aiohttp app on its own thread and event loop.

Why aiohttp: HTTP and WebSocket in one well-kept asyncio library with no
build step and no further server dependency (the stdlib's ``http.server``
has no WebSocket). The protocol engine (:class:`StudyApp`) lives on the same
loop, so requests from browsers, bus messages (handed over with
``call_soon_threadsafe``) and timers are applied one at a time by one thread;
what a session returns is published on the bus from that thread.

Routes:

- ``GET /`` experimenter console, ``GET /participant`` participant display,
  ``GET /review`` model review; ``/static/...`` their scripts and styles.
- ``GET /ws?role=console|participant``: the live feed (JSON frames) and the
  request channel. The participant page may only send participant requests
  (keys, phase 1 answers, questionnaires).
- ``POST /api`` one request as JSON (same types as over the socket);
  ``GET /api/state``, ``/api/review``, ``/api/participants``, ``/api/health``.

Every request is validated (:mod:`.requests`) and applied by the session, which
rejects what does not fit; a rejection is a frame ``{"type": "error",
"message": ...}`` (HTTP 400 with ``{"ok": false, "error": ...}``) and changes
nothing. Cross-origin requests (an ``Origin`` that is not this server) are
refused, so another web page open in the same browser cannot drive a session.
"""

from __future__ import annotations

import asyncio
import logging
import threading
from collections.abc import Callable
from importlib import resources
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

import msgspec
from aiohttp import WSMsgType, web

from teleassist.errors import TeleassistError
from teleassist.services.study.engine import StudyApp

STATIC = Path(str(resources.files("teleassist.services.study").joinpath("static")))
PAGES = {"/": "console.html", "/participant": "participant.html", "/review": "review.html"}
_json = msgspec.json.Encoder()


def _same_origin(request: web.Request) -> bool:
    origin = request.headers.get("Origin")
    if not origin or origin == "null":
        return origin is None
    return urlsplit(origin).netloc == request.host


class WebServer:
    """Runs the app on a thread of its own; ``start`` returns once it listens and gives the bound port."""

    def __init__(self, app: StudyApp, *, host: str, port: int, log: logging.Logger) -> None:
        self.engine = app
        self.host, self.port = host, port
        self.log = log
        self.loop = asyncio.new_event_loop()
        self._thread = threading.Thread(target=self._run, name="study-web", daemon=True)
        self._ready = threading.Event()
        self._failed: BaseException | None = None
        self._runner: web.AppRunner | None = None
        self._stopped: asyncio.Event | None = None

    def start(self, timeout_s: float = 10.0) -> int:
        self._thread.start()
        if not self._ready.wait(timeout_s):
            raise TeleassistError(f"the study web app did not start on {self.host}:{self.port} within {timeout_s:g} s")
        if self._failed is not None:
            raise TeleassistError(f"the study web app cannot listen on {self.host}:{self.port}: {self._failed}")
        return self.port

    def call(self, fn: Callable[..., Any], *args: Any) -> None:
        """Run ``fn(*args)`` on the web loop (from the bus thread)."""
        if not self.loop.is_closed():
            self.loop.call_soon_threadsafe(fn, *args)

    def stop(self) -> None:
        if self._stopped is not None and not self.loop.is_closed():
            self.loop.call_soon_threadsafe(self._stopped.set)
        self._thread.join(10.0)

    def _run(self) -> None:
        asyncio.set_event_loop(self.loop)
        try:
            self.loop.run_until_complete(self._serve())
        finally:
            self.loop.close()

    async def _serve(self) -> None:
        self._stopped = asyncio.Event()
        app = web.Application(client_max_size=256 * 1024, middlewares=[self._guard])
        for path, page in PAGES.items():
            app.router.add_get(path, self._page(page))
        app.router.add_static("/static", STATIC, show_index=False)
        app.router.add_get("/ws", self._ws)
        app.router.add_post("/api", self._post)
        app.router.add_get("/api/state", lambda r: self._json(self.engine.state_view()))
        app.router.add_get("/api/review", lambda r: self._json(self.engine.review_view()))
        app.router.add_get("/api/participants", lambda r: self._json(self.engine.participants_view()))
        app.router.add_get("/api/health", lambda r: self._json(self.engine.health_view()))
        self._runner = web.AppRunner(app, access_log=None)
        try:
            await self._runner.setup()
            site = web.TCPSite(self._runner, self.host, self.port)
            await site.start()
            sockets = getattr(site._server, "sockets", None) or []  # the bound port when 0 was asked
            if sockets:
                self.port = sockets[0].getsockname()[1]
            self.engine.attach(self.loop)
        except OSError as exc:
            self._failed = exc
            self._ready.set()
            await self._runner.cleanup()
            return
        self._ready.set()
        await self._stopped.wait()
        await self.engine.close()
        await self._runner.cleanup()

    @web.middleware
    async def _guard(self, request: web.Request, handler: Callable[[web.Request], Any]) -> web.StreamResponse:
        if (request.method != "GET" or request.path == "/ws") and not _same_origin(request):
            return web.json_response({"ok": False, "error": "cross-origin request refused"}, status=403)
        response = await handler(request)
        response.headers.setdefault("X-Content-Type-Options", "nosniff")
        response.headers.setdefault("Referrer-Policy", "no-referrer")
        response.headers.setdefault(
            "Content-Security-Policy", "default-src 'self'; connect-src 'self'; img-src 'self' data:; style-src 'self'; script-src 'self'"
        )
        return response

    def _page(self, name: str) -> Callable[[web.Request], Any]:
        async def page(request: web.Request) -> web.FileResponse:
            return web.FileResponse(STATIC / name, headers={"Cache-Control": "no-store"})

        return page

    async def _json(self, data: Any) -> web.Response:
        return web.Response(body=_json.encode(data), content_type="application/json", headers={"Cache-Control": "no-store"})

    async def _post(self, request: web.Request) -> web.Response:
        if request.content_type != "application/json":
            return web.json_response({"ok": False, "error": "send the request as application/json"}, status=415)
        body = await request.read()
        ok, message = self.engine.submit(body, role="console", client=None)
        return web.json_response({"ok": ok, "error": "" if ok else message, "state": self.engine.state_view()}, status=200 if ok else 400)

    async def _ws(self, request: web.Request) -> web.WebSocketResponse:
        role = request.query.get("role", "console")
        if role not in ("console", "participant"):
            raise web.HTTPBadRequest(text="role must be console or participant")
        ws = web.WebSocketResponse(heartbeat=10.0, max_msg_size=65536)
        await ws.prepare(request)
        client = self.engine.connect(ws, role)
        try:
            async for frame in ws:
                if frame.type == WSMsgType.TEXT:
                    ok, message = self.engine.submit(frame.data, role=role, client=client)
                    if not ok:
                        await client.send({"type": "error", "message": message})
                elif frame.type == WSMsgType.BINARY:
                    await client.send({"type": "error", "message": "send requests as JSON text frames"})
                elif frame.type == WSMsgType.ERROR:
                    break
        finally:
            self.engine.disconnect(client)
        return ws
