"""The web console's camera endpoints (with `pantilt web --camera SOURCE`; app.py mounts them):

    GET  /api/camera          {"enabled": bool, "source", "detect", "status", "width", "height"}: the
                              pictures' size (px) whether or not a page watches (CameraFeed.size_px)
    POST /api/camera/click    {"pixel": [u, v], "frame": N}: centre that point (camera_click.py);
                              200 {"pan", "tilt", "from": {...}}, 400 naming the field, 409 a job runs
    WS   /api/camera/live     the picture: one binary message a frame, a 4-byte big-endian length,
                              that many bytes of JSON ({"type": "frame", "number", "width", "height",
                              "detection"}) and the JPEG; {"type": "camera", "status": text|null}
                              as text when the camera stops or comes back. The client answers each
                              frame with {"ack": number}; at most IN_FLIGHT frames go unanswered;
                              anything else is answered {"type": "error", "error": ...}

Why frames over a WebSocket rather than an MJPEG relay in an <img>: the page knows which picture it
shows (its number, so a click is aimed with the pose of *that* picture's moment, and its detection
drawn with it), and a slow browser gets the newest frame when it is ready instead of a queue in a
socket's buffers (the acks: nothing is sent that the page has not asked for). Frames never share
the command socket (/api/live), so a picture never delays STOP or a jog's renewal.
"""
from __future__ import annotations

import asyncio
import collections
import contextlib
import json
import struct

from starlette.responses import JSONResponse, Response
from starlette.websockets import WebSocket, WebSocketDisconnect

from .camera_click import click_target, frame_pose
from .camera_feed import CameraFeed
from .limits import MAX_CAMERA_VIEWERS

IN_FLIGHT = 2              # frames sent and not yet acknowledged, at most
MAX_CLIENT_MESSAGE = 256   # bytes: the page only ever says {"ack": N}
NO_CAMERA = "no camera: start the console with pantilt web --camera SOURCE"


class CameraEndpoints:
    """The handlers over `feed` (None: the console has no camera: 404 for each)."""

    def __init__(self, console, feed: CameraFeed | None, call):
        self.console, self.feed, self._call = console, feed, call
        self.viewers = 0
        if feed is not None:      # each frame shown keeps the pose it was taken from (what a click is aimed with)
            feed.attach_pose(lambda frame: frame_pose(console, frame))

    async def info(self, request) -> Response:
        """
        summary: Whether the console shows a camera, and its state
        responses:
          200: {description: "enabled, source, detect, status, width, height"}
        """
        feed = self.feed
        if feed is None:
            return JSONResponse({"enabled": False})
        size = feed.size_px()
        return JSONResponse({"enabled": True, "source": feed.name, "detect": feed.detect_kind, "status": feed.status,
                             "width": None if size is None else size[0], "height": None if size is None else size[1]})

    async def click(self, request) -> Response:
        """
        summary: 'Centre the point clicked on frame N of the live picture ({"pixel": [u, v], "frame": N})'
        responses:
          200: {description: "the pose commanded"}
          400: {description: "the field at fault (nothing moved)"}
          404: {description: "the console has no camera"}
          409: {description: "a job runs: STOP first"}
        """
        if self.feed is None:
            return JSONResponse({"error": NO_CAMERA}, status_code=404)
        feed = self.feed
        return await self._call(request, lambda body: click_target(self.console, feed, body))

    async def live(self, ws: WebSocket) -> None:
        if self.feed is None:
            await ws.send_denial_response(JSONResponse({"error": NO_CAMERA}, status_code=404))
            return
        if self.viewers >= MAX_CAMERA_VIEWERS:
            await ws.send_denial_response(JSONResponse(
                {"error": f"already {MAX_CAMERA_VIEWERS} camera viewers: at most {MAX_CAMERA_VIEWERS}"},
                status_code=503))
            return
        self.viewers += 1
        try:
            await ws.accept()
            await _stream(ws, self.feed)
        except (WebSocketDisconnect, RuntimeError):
            pass
        finally:
            self.viewers -= 1


async def _stream(ws: WebSocket, feed: CameraFeed) -> None:
    """Frames out as the feed prepares them and the page acknowledges them; acks in."""
    await _FrameStream(ws, feed).run()


class _FrameStream:
    """One page's picture socket: at most IN_FLIGHT frames sent and not yet acknowledged."""

    def __init__(self, ws: WebSocket, feed: CameraFeed):
        self.ws, self.feed = ws, feed
        self.loop = asyncio.get_running_loop()
        self.wake = asyncio.Event()
        self.unacked: collections.deque[int] = collections.deque()   # numbers sent, not yet acknowledged
        self.sending = asyncio.Lock()      # the frames and the answers to a bad message share the socket

    def poke(self) -> None:                # the feed's thread: a new frame or status
        self.loop.call_soon_threadsafe(self.wake.set)

    async def send(self, data: str | bytes) -> None:
        async with self.sending:
            await (self.ws.send_text(data) if isinstance(data, str) else self.ws.send_bytes(data))

    async def read_acks(self) -> None:
        while True:
            message = await self.ws.receive()
            if message["type"] == "websocket.disconnect":
                return
            try:
                acked = _ack_of(message.get("text"))
            except ValueError as err:        # answered; the picture goes on
                await self.send(json.dumps({"type": "error", "error": str(err)}))
                continue
            while self.unacked and self.unacked[0] <= acked:
                self.unacked.popleft()
            self.wake.set()

    async def run(self) -> None:
        self.feed.watch(self.poke)
        reader = asyncio.create_task(self.read_acks())
        try:
            await self._send_frames(reader)
        finally:
            self.feed.unwatch(self.poke)
            reader.cancel()
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await reader

    async def _send_frames(self, reader: asyncio.Task) -> None:
        sent, status = 0, self.feed.status
        await self.send(json.dumps({"type": "camera", "status": status}))
        while not reader.done():
            if self.feed.status != status:
                status = self.feed.status
                await self.send(json.dumps({"type": "camera", "status": status}))
            newest = self.feed.newest()
            if newest is not None and newest.number > sent and len(self.unacked) < IN_FLIGHT:
                header = json.dumps(newest.header()).encode()
                await self.send(struct.pack(">I", len(header)) + header + newest.jpeg)
                sent = newest.number
                self.unacked.append(sent)
                continue
            waiting = asyncio.ensure_future(self.wake.wait())
            await asyncio.wait({reader, waiting}, return_when=asyncio.FIRST_COMPLETED)
            waiting.cancel()
            self.wake.clear()


def _ack_of(text: str | None) -> int:
    """N of a client's {"ack": N}; ValueError saying what is taken for anything else."""
    expected = 'this socket takes {"ack": N} only (N: the number of the frame shown)'
    if text is None:
        raise ValueError(f"a binary message: {expected}")
    if len(text) > MAX_CLIENT_MESSAGE:
        raise ValueError(f"a message of {len(text)} characters: {expected}")
    try:
        obj = json.loads(text)
    except ValueError:
        raise ValueError(f"not JSON: {expected}") from None
    if not (isinstance(obj, dict) and list(obj) == ["ack"] and isinstance(obj["ack"], int)
            and not isinstance(obj["ack"], bool)):
        raise ValueError(f"{text[:60]!r}: {expected}")
    return obj["ack"]

