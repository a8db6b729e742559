"""The web console's HTTP and WebSocket API (Starlette), over a `Console`; the page in `static/`.

    GET  /                         the page (no build step, no CDN: every file ships in the wheel)
    GET  /api/state                the state (as each WebSocket message carries it)
    POST /api/move_to              {"pan": deg, "tilt": deg, "speed": deg/s (optional)}
    POST /api/stop                 decelerate whatever moves (a jog, a target, a move, a sequence)
    POST /api/home                 {"speed": deg/s (optional)}
    POST /api/torque               {"on": true | false}
    POST /api/command              one live command (the JSON of `pantilt follow`)
    GET  /api/sequences            the sequences of the folder
    GET  /api/sequences/{name}     its dry-run plan; .../plot.png its plot; POST .../run runs it
    WS   /api/live                 state pushed (batched, at most STATE_HZ a second, newest only);
                                   send the JSON commands of `pantilt follow` on it
    GET  /api/openapi.json         this API as OpenAPI

A refusal is a 4xx with {"error": reason} and changes nothing on the head: 400 bad input (not JSON,
NaN, unknown key, out of limits), 401 no or a wrong token, 403 a foreign Origin or Host, 409 a job
runs (only STOP is taken), 415 a POST that is not application/json (so a foreign page cannot post
a plain form). A fault on the bus answers 503 with the error as the CLI words it.
"""
from __future__ import annotations

import asyncio
import contextlib
import json
import secrets
import time
from http.cookies import SimpleCookie
from importlib import resources
from typing import Any
from urllib.parse import parse_qs, urlsplit

from starlette.applications import Starlette
from starlette.concurrency import run_in_threadpool
from starlette.requests import Request
from starlette.responses import FileResponse, JSONResponse, Response
from starlette.routing import Mount, Route, WebSocketRoute
from starlette.schemas import SchemaGenerator
from starlette.staticfiles import StaticFiles
from starlette.websockets import WebSocket, WebSocketDisconnect

from ..errors import PantiltError, UsageError
from ..live.wire_json import MessageError, loads
from .console import Busy, Console

STATE_HZ = 25.0              # WebSocket state messages a second, at most (each carries the newest state)
HEARTBEAT_S = 1.0            # a state message at least this often, even at rest
MAX_BODY_BYTES = 16_384
TOKEN_COOKIE = "pantilt_token"
LOOPBACK_NAMES = ("127.0.0.1", "localhost", "[::1]", "::1")
STATIC = resources.files("pantilt.controller.web") / "static"


class BadRequest(UsageError):
    """A request body that is not what the endpoint takes."""


def create_app(console: Console, *, token: str | None = None, loopback: bool = True,
               state_hz: float = STATE_HZ) -> Starlette:
    """The app over `console`. `token`: required on every request and the WebSocket (None: none
    needed; only for a loopback bind). `loopback`: the Host header must name the loopback (so a
    foreign page cannot reach it by DNS rebinding)."""
    api = _Api(console, state_hz)
    routes = [
        Route("/", api.page, include_in_schema=False),
        Route("/api/state", api.state, methods=["GET"]),
        Route("/api/move_to", api.move_to, methods=["POST"]),
        Route("/api/stop", api.stop, methods=["POST"]),
        Route("/api/home", api.home, methods=["POST"]),
        Route("/api/torque", api.torque, methods=["POST"]),
        Route("/api/command", api.command, methods=["POST"]),
        Route("/api/sequences", api.sequences, methods=["GET"]),
        Route("/api/sequences/{name}", api.dry_run, methods=["GET"]),
        Route("/api/sequences/{name}/plot.png", api.plot, methods=["GET"]),
        Route("/api/sequences/{name}/run", api.run, methods=["POST"]),
        Route("/api/openapi.json", api.openapi, methods=["GET"], include_in_schema=False),
        WebSocketRoute("/api/live", api.live),
        Mount("/static", app=StaticFiles(directory=str(STATIC)), name="static"),
    ]
    app = Starlette(routes=routes)
    api.routes = routes
    return _Guard(app, token=token, loopback=loopback)  # type: ignore[return-value]


class _Api:
    def __init__(self, console: Console, state_hz: float):
        self.console = console
        self.period_s = 1.0 / state_hz
        self.routes: list = []
        self.schemas = SchemaGenerator({"openapi": "3.0.0", "info": {"title": "pantilt web console", "version": "1"}})

    async def page(self, request: Request) -> Response:
        response = FileResponse(str(STATIC / "index.html"), headers={"Cache-Control": "no-store"})
        given = request.query_params.get("token")
        if given:   # checked by the guard: the page's own requests (and the WebSocket) carry it as a cookie
            response.set_cookie(TOKEN_COOKIE, given, httponly=True, samesite="strict")
        return response

    async def openapi(self, request: Request) -> Response:
        return JSONResponse(self.schemas.get_schema(self.routes))

    async def state(self, request: Request) -> Response:
        """
        summary: The head's state (angles read back and commanded, servos, fault, job)
        responses:
          200: {description: "the state, as each WebSocket message carries it"}
        """
        return JSONResponse(self.console.snapshot())

    async def move_to(self, request: Request) -> Response:
        """
        summary: Plan and make one move, as `pantilt move-to` does
        requestBody:
          content:
            application/json:
              schema: {type: object, required: [pan, tilt],
                       properties: {pan: {type: number}, tilt: {type: number}, speed: {type: number}}}
        responses:
          202: {description: "started; the state shows the job"}
          400: {description: "not JSON, not a number, out of limits: the reason (nothing moved)"}
          409: {description: "a job runs: STOP first"}
        """
        return await self._call(request, self.console.move_to, status=202)

    async def stop(self, request: Request) -> Response:
        """
        summary: Decelerate whatever moves to rest within the limits (never refused)
        responses:
          200: {description: "what was stopped: live, move, home, sequence or nothing"}
        """
        return JSONResponse({"stopped": await run_in_threadpool(self.console.stop)})

    async def home(self, request: Request) -> Response:
        """
        summary: Move to pan 0, tilt 0 (optional body {"speed": deg/s})
        responses:
          202: {description: started}
        """
        return await self._call(request, self.console.home, status=202, empty_ok=True)

    async def torque(self, request: Request) -> Response:
        """
        summary: Torque on or off for both joints ({"on": true})
        responses:
          200: {description: done}
        """
        return await self._call(request, lambda body: self.console.torque(
            body.get("on") if isinstance(body, dict) else body))

    async def command(self, request: Request) -> Response:
        """
        summary: One live command, the JSON of `pantilt follow` (as on WS /api/live)
        responses:
          200: {description: taken}
          400: {description: the key at fault}
        """
        return await self._call(request, self.console.command)

    async def sequences(self, request: Request) -> Response:
        """
        summary: The sequences of the configured folder
        responses:
          200: {description: "[{name, description, problem}]"}
        """
        return JSONResponse({"folder": self.console.sequences_dir,
                             "sequences": await run_in_threadpool(self.console.sequences)})

    async def dry_run(self, request: Request) -> Response:
        """
        summary: A sequence's dry-run plan from where the head is
        responses:
          200: {description: "steps, duration, peak speeds"}
          400: {description: "no such sequence, or it does not plan"}
        """
        name = request.path_params["name"]
        return await self._respond(lambda: self.console.dry_run(name))

    async def plot(self, request: Request) -> Response:
        """
        summary: A sequence's dry-run plot (PNG: angles, speeds, sky chart)
        responses:
          200: {description: image/png}
        """
        name = request.path_params["name"]
        try:
            png = await run_in_threadpool(self.console.plot_png, name)
        except PantiltError as err:
            return _error(err)
        return Response(png, media_type="image/png")

    async def run(self, request: Request) -> Response:
        """
        summary: Run a sequence of the folder (STOP stops it)
        responses:
          202: {description: started}
          409: {description: a job runs}
        """
        name = request.path_params["name"]
        return await self._respond(lambda: self.console.run_sequence(name), status=202)

    async def _call(self, request: Request, method, *, status: int = 200, empty_ok: bool = False) -> Response:
        try:
            body = await _json_body(request, empty_ok=empty_ok)
        except BadRequest as err:
            return _error(err)
        return await self._respond(lambda: method(body), status=status)

    async def _respond(self, work, *, status: int = 200) -> Response:
        try:
            result = await run_in_threadpool(work)
        except PantiltError as err:
            return _error(err)
        return JSONResponse(result if isinstance(result, dict) else {"ok": True}, status_code=status)

    # ------------------------------------------------------------------ the WebSocket
    async def live(self, ws: WebSocket) -> None:
        await ws.accept()
        loop = asyncio.get_running_loop()
        wake = asyncio.Event()
        armed = [False]
        send_lock = asyncio.Lock()

        def poke() -> None:   # any thread, up to every control tick: one wake-up per message at most
            if armed[0]:
                armed[0] = False
                loop.call_soon_threadsafe(wake.set)

        async def send(obj: dict) -> None:
            async with send_lock:
                await ws.send_text(json.dumps(obj))

        async def push() -> None:
            version = None
            while True:
                state = self.console.snapshot()
                if state["version"] != version:
                    version = state["version"]
                    sent_s = time.monotonic()
                    await send({"type": "state", **state})
                    await asyncio.sleep(max(0.0, self.period_s - (time.monotonic() - sent_s)))   # the rate limit
                    continue
                wake.clear()
                armed[0] = True
                if self.console.snapshot()["version"] != version:   # came in while arming
                    continue
                with contextlib.suppress(asyncio.TimeoutError):
                    await asyncio.wait_for(wake.wait(), HEARTBEAT_S)
                if not wake.is_set():
                    version = None    # a heartbeat: send the state again

        self.console.add_listener(poke)
        pusher = asyncio.create_task(push())
        jogging = False
        try:
            while True:
                message = await ws.receive()     # not receive_text(): a binary frame is answered, not a KeyError
                if message["type"] == "websocket.disconnect":
                    break
                text = message.get("text")
                try:
                    if text is None:
                        raise BadRequest("a binary frame: send each command as a JSON text message")
                    obj = _loads(text)
                    await run_in_threadpool(self.console.command, obj)
                    jogging = isinstance(obj, dict) and "jog" in obj
                except PantiltError as err:
                    await send({"type": "error", "error": str(err), "status": _status_of(err)})
        except (WebSocketDisconnect, RuntimeError):
            pass
        finally:
            self.console.remove_listener(poke)
            pusher.cancel()
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await pusher
            if jogging:   # the connection went away mid-jog: stop now, not at the jog's timeout
                await run_in_threadpool(self.console.stop)


async def _json_body(request: Request, *, empty_ok: bool = False) -> Any:
    body = await request.body()
    if len(body) > MAX_BODY_BYTES:
        raise BadRequest(f"request body of {len(body)} bytes: at most {MAX_BODY_BYTES}")
    if not body.strip():
        if empty_ok:
            return {}
        raise BadRequest("empty request body: expected a JSON object")
    return _loads(body)


def _loads(text: str | bytes, max_bytes: int = MAX_BODY_BYTES) -> Any:
    """The strict reader of live/wire_json.py: bounded size and nesting, numbers a float holds."""
    try:
        return loads(text, max_bytes=max_bytes)
    except MessageError as err:
        raise BadRequest(str(err)) from None


def _status_of(err: PantiltError) -> int:
    if isinstance(err, Busy):
        return 409
    if isinstance(err, UsageError):
        return 400
    return 503


def _error(err: PantiltError) -> JSONResponse:
    return JSONResponse({"error": str(err), "kind": type(err).__name__}, status_code=_status_of(err))


class _Guard:
    """The checks every request passes first: Host (loopback binds), Origin, the token, JSON posts."""

    def __init__(self, app, *, token: str | None, loopback: bool):
        self.app, self.token, self.loopback = app, token, loopback

    async def __call__(self, scope, receive, send) -> None:
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        problem = self._problem(scope)
        if problem is None:
            await self.app(scope, receive, send)
            return
        status, text = problem
        if scope["type"] == "websocket":
            await send({"type": "websocket.http.response.start", "status": status,
                        "headers": [(b"content-type", b"application/json")]})
            await send({"type": "websocket.http.response.body", "body": json.dumps({"error": text}).encode()})
            return
        await JSONResponse({"error": text}, status_code=status)(scope, receive, send)

    def _problem(self, scope) -> tuple[int, str] | None:
        headers = {k.decode("latin-1").lower(): v.decode("latin-1") for k, v in scope.get("headers", [])}
        host = headers.get("host", "")
        if self.loopback and _hostname(host) not in LOOPBACK_NAMES:
            return 403, f"Host {host!r} is not a loopback name: this console listens on the loopback only"
        origin = headers.get("origin")
        unsafe = scope["type"] == "websocket" or scope.get("method", "GET") not in ("GET", "HEAD")
        if origin is not None and unsafe and urlsplit(origin).netloc != host:
            return 403, f"Origin {origin!r} is not this console's ({host}): refused"
        if self.token is not None and not self._token_ok(scope, headers):
            return 401, "a token is needed: open the URL `pantilt web` printed (…/?token=…)"
        if scope["type"] == "http" and scope.get("method") == "POST":
            kind = headers.get("content-type", "").split(";")[0].strip().lower()
            has_body = headers.get("content-length", "0") != "0" or "transfer-encoding" in headers
            if kind != "application/json" and (kind or has_body):
                return 415, f"POST bodies are application/json, not {kind or 'untyped'}"
        return None

    def _token_ok(self, scope, headers: dict) -> bool:
        assert self.token is not None
        given = []
        query = parse_qs(scope.get("query_string", b"").decode("latin-1"))
        given += query.get("token", [])
        auth = headers.get("authorization", "")
        if auth.lower().startswith("bearer "):
            given.append(auth[7:].strip())
        if "cookie" in headers:
            jar: SimpleCookie = SimpleCookie()
            with contextlib.suppress(Exception):
                jar.load(headers["cookie"])
            if TOKEN_COOKIE in jar:
                given.append(jar[TOKEN_COOKIE].value)
        return any(secrets.compare_digest(g.encode(), self.token.encode()) for g in given)


def _hostname(host: str) -> str:
    if host.startswith("["):
        return host[:host.find("]") + 1] if "]" in host else host
    return host.rsplit(":", 1)[0] if host.count(":") == 1 else host

