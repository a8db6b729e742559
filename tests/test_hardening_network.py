"""Hostile numbers and nesting on every server (issue 22, items 4 and 7): Zenoh `target` puts are
counted as malformed and never raise in the callback, every Zenoh query gets a reply, a `dry_run`
that is not a JSON boolean is refused (nothing moves); the web console answers 400, never 500,
on every body route, and its WebSocket answers an error and keeps the connection (a binary
frame too). Loopback only; every wait has a deadline; what moved is read back from the emulator.
"""
from __future__ import annotations

import json

import httpx
import pytest
from test_web_api import settle, ws_url
from test_zenoh_local import Served, client_session, wait_for
from web_support import served
from websockets.sync.client import connect

from pantilt.controller.network import wire
from pantilt.controller.network.remote import PendingQuery, zenoh_module

pytestmark = [pytest.mark.slow, pytest.mark.module_owned_resources]   # the module-scoped web console
BIG = "9" * 400
DEEP = "[" * 5000 + "]" * 5000      # deeper than the json module recurses; under every size cap
HOSTILE = [('{"pan": ' + BIG + ', "tilt": 0}', "400-digit integer"), (DEEP, "nested deeper than"),
           ('{"pan": 1, "tilt": ' + DEEP + '}', "nested deeper than")]


@pytest.fixture(scope="module")
def web():
    with served() as s:
        yield s


@pytest.fixture
def head_a():
    a = Served("a")
    a.server.start()
    try:
        yield a
    finally:
        a.server.close()


def raw_query(session, key: str, payload: bytes, timeout_s: float = 30.0) -> list[dict]:
    """Every reply to one query with this exact payload (the client's own encoder bypassed)."""
    pending = PendingQuery()
    zenoh = zenoh_module()
    session.get(key, zenoh.handlers.Callback(pending.on_reply, pending.on_done), payload=payload,
                consolidation=zenoh.ConsolidationMode.NONE, timeout=timeout_s)
    replies = []
    while (reply := pending.replies.get(timeout=timeout_s + 5)) is not None:
        replies.append(reply)
    return replies


def test_target_puts_with_huge_numbers_or_deep_nesting_are_counted_as_malformed(head_a):
    a = head_a
    session = client_session(a.endpoint)
    try:
        wait_for(lambda: session.info.peers_zid(), "connected")
        for payload, _ in HOSTILE:
            session.put("pantilt/a/target", payload.encode())
        wait_for(lambda: a.server.counters["malformed"] == len(HOSTILE), "every hostile put counted")
        assert any("400-digit integer" in line for line in a.log)
        session.put("pantilt/a/target", json.dumps({"pan": 12, "tilt": 3}).encode())   # still taken
        wait_for(lambda: a.server.counters["commands"] == 1, "the good target taken")
        assert a.server.counters["refused"] == 0
    finally:
        session.close()


@pytest.mark.parametrize("request_text, words", HOSTILE + [
    ('{"op": ["move_to"]}', "op ['move_to']: give one of"),
    ('{"op": {"x": 1}}', "give one of"),
    ('{"op": "move_to", "pan": 10, "tilt": 0, "dry_run": "yes"}', "dry_run: expected true or false, got 'yes'"),
    ('{"op": "move_to", "pan": 10, "tilt": 0, "dry_run": "no"}', "dry_run: expected true or false"),
    ('{"op": "move_to", "pan": 10, "tilt": 0, "dry_run": 1}', "dry_run: expected true or false, got 1"),
    ('{"op": "move_to", "pan": 10, "tilt": 0, "speed_dps": ' + BIG + '}', "speed_dps: a 400-digit integer"),
])
def test_every_query_gets_an_error_reply_and_nothing_moves(head_a, request_text, words):
    a = head_a
    session = client_session(a.endpoint)
    try:
        wait_for(lambda: session.info.peers_zid(), "connected")
        before = a.server.state_document()
        replies = raw_query(session, "pantilt/a/cmd", request_text.encode())
        assert len(replies) == 1 and replies[0]["ok"] is False and replies[0]["exit_code"] == 2, replies
        assert words in replies[0]["error"]
        after = a.server.state_document()
        assert after["pan_cmd"] == before["pan_cmd"] and after["mode"] == "hold"   # a refusal moved nothing
        assert wire.raise_for(raw_query(session, "pantilt/a/cmd", b'{"op": "describe"}')[0])["result"]
    finally:
        session.close()


@pytest.mark.parametrize("route", ["api/move_to", "api/home", "api/torque", "api/command"])
@pytest.mark.parametrize("body, words", HOSTILE)
def test_every_body_route_answers_400_never_500_on_huge_numbers_and_deep_nesting(web, route, body, words):
    settle(web)
    r = httpx.post(web.url + route, content=body.encode(), headers={"content-type": "application/json"})
    assert r.status_code == 400, r.text
    assert words in r.json()["error"]


def test_the_websocket_answers_an_error_and_keeps_the_connection(web):
    settle(web)
    with connect(ws_url(web), max_size=None, open_timeout=10) as ws:
        for text, words in HOSTILE[:1] + [('{"pan": 1, "tilt": ' + "[" * 100 + "]" * 100 + "}",
                                           "nested deeper than")]:
            ws.send(text)
            assert words in _next_error(ws)["error"]
        ws.send(b'{"pan": 10, "tilt": 0}')          # a binary frame: KeyError 'text' before
        assert "binary frame" in _next_error(ws)["error"]
        ws.send(json.dumps({"pan": -8.0, "tilt": 4.0}))   # the same connection still steers the head
        wait_for(lambda: abs(web.servo_deg(1) + 8.0) < 0.3 and abs(web.servo_deg(2) - 4.0) < 0.3, "the target", 30)


def _next_error(ws) -> dict:
    for _ in range(1000):
        message = json.loads(ws.recv(timeout=30))
        if message.get("type") == "error":
            return message
    raise AssertionError("no error message")
