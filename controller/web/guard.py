"""The checks every request passes before the API: Host (loopback binds), Origin (scheme and host),
the token, JSON posts, and the body read as it streams (refused once over MAX_BODY_BYTES)."""
from __future__ import annotations

import contextlib
import json
import secrets
from http.cookies import SimpleCookie
from urllib.parse import parse_qs, urlsplit

from starlette.responses import JSONResponse

from .limits import MAX_BODY_BYTES

TOKEN_COOKIE = "pantilt_token"
LOOPBACK_NAMES = ("127.0.0.1", "localhost", "[::1]", "::1")


class Guard:
    """The checks every request passes first: Host (loopback binds), Origin, the token, JSON posts."""

    def __init__(self, app, *, token: str | None, loopback: bool):
        self.app, self.token, self.loopback = app, token, loopback

    async def __call__(self, scope, receive, send) -> None:
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        problem = self._problem(scope)
        if problem is None and scope["type"] == "http":
            body, problem = await _bounded_body(scope, receive)
            if problem is None:
                receive = _replay(body, receive)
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
        if origin is not None and unsafe and not _same_origin(origin, scope, host):
            return 403, f"Origin {origin!r} is not this console's ({_scheme(scope)}://{host}): refused"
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
        query = parse_qs(scope.get("query_string", b"").decode("latin-1"))
        if "token" in query:    # a token in the URL must be the right one (the page would keep it as the cookie)
            return all(token_matches(g, self.token) for g in query["token"])
        given = []
        auth = headers.get("authorization", "")
        if auth.lower().startswith("bearer "):
            given.append(auth[7:].strip())
        if "cookie" in headers:
            jar: SimpleCookie = SimpleCookie()
            with contextlib.suppress(Exception):
                jar.load(headers["cookie"])
            if TOKEN_COOKIE in jar:
                given.append(jar[TOKEN_COOKIE].value)
        return any(token_matches(g, self.token) for g in given)


def token_matches(given: str, token: str) -> bool:
    return secrets.compare_digest(given.encode(), token.encode())


def _scheme(scope) -> str:
    return {"ws": "http", "wss": "https"}.get(scope.get("scheme", "http"), scope.get("scheme", "http"))


def _same_origin(origin: str, scope, host: str) -> bool:
    """The Origin names this console: its scheme (http for http and ws) and its Host."""
    parts = urlsplit(origin)
    return parts.scheme == _scheme(scope) and parts.netloc == host


async def _bounded_body(scope, receive) -> tuple[bytes, tuple[int, str] | None]:
    """The request body, read as it streams and refused (413) once over MAX_BODY_BYTES: a chunked
    or over-long body is never held whole (uvicorn stops reading the socket until asked for more)."""
    headers = dict(scope.get("headers", []))
    declared = headers.get(b"content-length")
    if declared is not None:
        if not declared.isdigit():
            return b"", (400, f"Content-Length {declared.decode('latin-1')!r} is not a byte count")
        if int(declared) > MAX_BODY_BYTES:
            return b"", (413, f"request body of {int(declared)} bytes: at most {MAX_BODY_BYTES}")
    body = bytearray()
    while True:
        message = await receive()
        if message["type"] != "http.request":     # the client went away
            return bytes(body), None
        body += message.get("body", b"")
        if len(body) > MAX_BODY_BYTES:
            return b"", (413, f"request body over {MAX_BODY_BYTES} bytes: at most {MAX_BODY_BYTES}")
        if not message.get("more_body", False):
            return bytes(body), None


def _replay(body: bytes, receive):
    """A `receive` that hands the app the body read already, then the server's own messages."""
    sent = [False]

    async def replayed():
        if not sent[0]:
            sent[0] = True
            return {"type": "http.request", "body": body, "more_body": False}
        return await receive()
    return replayed


def _hostname(host: str) -> str:
    if host.startswith("["):
        return host[:host.find("]") + 1] if "]" in host else host
    return host.rsplit(":", 1)[0] if host.count(":") == 1 else host

