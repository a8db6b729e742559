"""The JSON on the wire: requests to a head's `cmd` queryable, its replies, and errors both ways.

    request  {"op": "move_to", "pan": 10, "tilt": 5, "speed_dps": 30}
    reply    {"phase": "planned" | "done", "ok": true, "lines": [["stdout", "..."], ...], "result": {...}}
    error    {"phase": "done", "ok": false, "error": "...", "kind": "TargetError", "exit_code": 2,
              "lines": [...]}

A query may get several replies: "planned" (what the command prints when it has planned) then
one "done". `lines` are what the same command prints locally, so `--remote` prints the same.
"""
from __future__ import annotations

import json
from typing import Any

from ..errors import EXIT_FAILURE, PantiltError
from ..live.wire_json import MAX_DEPTH, MessageError, describe, loads

MAX_PAYLOAD_BYTES = 64 * 1024


class RemoteError(PantiltError):
    """An error a served head replied with: its message, kind and exit code, as raised there."""

    def __init__(self, message: str, exit_code: int = EXIT_FAILURE, kind: str = "PantiltError"):
        super().__init__(message)
        self.exit_code = exit_code
        self.kind = kind


class PayloadError(MessageError):
    """A payload that is not one JSON object (within the bounds of live/wire_json.py)."""


def decode(payload: bytes) -> dict:
    """One JSON object from a payload, read by the strict reader (at most MAX_PAYLOAD_BYTES,
    MAX_DEPTH levels, numbers a float holds); PayloadError saying what it was otherwise."""
    if len(payload) > MAX_PAYLOAD_BYTES:
        raise PayloadError(f"payload of {len(payload)} bytes is over {MAX_PAYLOAD_BYTES}")
    try:
        obj = loads(payload, max_bytes=MAX_PAYLOAD_BYTES, max_depth=MAX_DEPTH)
    except MessageError as err:
        raise PayloadError(str(err)) from None
    if not isinstance(obj, dict):
        raise PayloadError(f"expected a JSON object, got {describe(obj)}")
    return obj


def encode(obj: dict) -> bytes:
    return json.dumps(obj, allow_nan=False, default=_plain).encode("utf-8")


def _plain(value: Any):
    if hasattr(value, "tolist"):      # numpy numbers and arrays
        return value.tolist()
    if isinstance(value, tuple):
        return list(value)
    raise TypeError(f"{type(value).__name__} is not JSON")


def error_reply(err: BaseException, lines: list | None = None) -> dict:
    exit_code = getattr(err, "exit_code", EXIT_FAILURE)
    kind = getattr(err, "kind", type(err).__name__)
    return {"phase": "done", "ok": False, "error": str(err), "kind": kind, "exit_code": exit_code,
            "lines": lines or []}


def raise_for(reply: dict) -> dict:
    """`reply` when it is a success; its error raised as RemoteError otherwise."""
    if reply.get("ok", False):
        return reply
    raise RemoteError(str(reply.get("error", "the head replied with an error")),
                      int(reply.get("exit_code", EXIT_FAILURE)), str(reply.get("kind", "PantiltError")))

