"""The web console's HTTP/WebSocket API, with a plain HTTP client and a WebSocket client (no page):
what moves is read back from the emulator itself."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import httpx
import pytest
from web_support import at_rest, served, wait_for
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

pytestmark = [pytest.mark.slow, pytest.mark.module_owned_resources]   # the console keeps its head open
# A request waits this long for its answer (httpx's default is 5 s): a loaded machine can take longer
# than that for one (the first plot imports matplotlib, ~3.5 s there). Not a bound on the server.
PATIENT_S = 60.0


def http_get(url: str, **kwargs) -> httpx.Response:
    return httpx.get(url, **{"timeout": PATIENT_S, **kwargs})


def http_post(url: str, **kwargs) -> httpx.Response:
    return httpx.post(url, **{"timeout": PATIENT_S, **kwargs})


@pytest.fixture(scope="module")
def web():
    with served() as s:
        yield s


def ws_url(s, query: str = "") -> str:
    return s.url.replace("http://", "ws://") + "api/live" + query


def settle(s):
    """Nothing running, the head at rest: every test starts from there."""
    http_post(s.url + "api/stop")
    wait_for(lambda: s.console.snapshot()["job"] is None, 30, "the job to end")
    wait_for(lambda: at_rest(s), 30, "the head to rest")


def test_state_reads_back_what_the_emulator_says(web):
    settle(web)
    state = wait_for(lambda: (st := http_get(web.url + "api/state").json())["pan"] is not None and st, 10, "a reading")
    assert abs(state["pan"] - web.servo_deg(1)) < 0.2 and abs(state["tilt"] - web.servo_deg(2)) < 0.2
    assert {s["id"] for s in state["servos"]} == {1, 2}


def test_move_to_moves_the_head_there(web):
    settle(web)
    r = http_post(web.url + "api/move_to", json={"pan": -25.0, "tilt": 12.5, "speed": 60})
    assert r.status_code == 202, r.text
    wait_for(lambda: abs(web.servo_deg(1) + 25.0) < 0.3 and abs(web.servo_deg(2) - 12.5) < 0.3, 30, "the move")
    wait_for(lambda: web.console.snapshot()["job"] is None, 30, "the job to end")
    assert any("done" in n for n in web.console.snapshot()["notes"])


@pytest.mark.parametrize("body, content_type, status, reason", [
    (b'{"pan": 10, "tilt": ', "application/json", 400, "not JSON"),
    (b'{"pan": NaN, "tilt": 5}', "application/json", 400, "NaN is not a number"),
    (b'{"pan": 10, "tilt": Infinity}', "application/json", 400, "Infinity is not a number"),
    (b'{"pan": 10, "tilt": 120}', "application/json", 400, "above the tilt limit 90"),
    (b'{"pan": 10, "tilt": 5, "sped": 3}', "application/json", 400, "unknown key 'sped'"),
    (b'{"pan": "10", "tilt": 5}', "application/json", 400, "pan_deg: expected a number"),
    (b'{"pan": 10, "tilt": 5, "speed": -4}', "application/json", 400, "speed -4"),
    (b'[10, 5]', "application/json", 400, "expected a JSON object"),
    (b'pan=10&tilt=5', "application/x-www-form-urlencoded", 415, "application/json"),
])
def test_a_bad_move_is_refused_with_its_reason_and_nothing_moves(web, body, content_type, status, reason):
    settle(web)
    goals = [web.sim.servo(i).read_register("Goal Position") for i in (1, 2)]
    r = http_post(web.url + "api/move_to", content=body, headers={"Content-Type": content_type})
    assert r.status_code == status and reason in r.json()["error"], r.text
    assert web.console.snapshot()["job"] is None
    assert [web.sim.servo(i).read_register("Goal Position") for i in (1, 2)] == goals


def test_a_foreign_origin_is_refused_on_posts_and_the_websocket(web):
    r = http_post(web.url + "api/stop", headers={"Origin": "http://evil.example"})
    assert r.status_code == 403 and "Origin" in r.json()["error"]
    with pytest.raises(InvalidStatus) as refused:
        connect(ws_url(web), origin="http://evil.example").close()
    assert refused.value.response.status_code == 403
    r = http_get(web.url + "api/state", headers={"Host": "evil.example:8000"})   # DNS rebinding
    assert r.status_code == 403


def test_the_websocket_takes_follow_commands_and_pushes_state_rate_limited(web):
    settle(web)
    start = web.servo_deg(1)
    with connect(ws_url(web)) as ws:
        ws.send(json.dumps({"bogus": 1}))
        error = None
        deadline = time.monotonic() + 30
        while error is None and time.monotonic() < deadline:
            msg = json.loads(ws.recv(timeout=10))
            error = msg["error"] if msg["type"] == "error" else None
        assert error is not None and "unknown key 'bogus'" in error
        # jogging, renewed as the page does, until pan moved and state was pushed while it moved (a
        # condition: a loaded machine may let a 0.3 s dead-man lapse between two renewals)
        sent_at_s = []     # each state message's server_time: when the server took it (its clock)
        deadline = time.monotonic() + 60
        while not (len(sent_at_s) >= 10 and web.servo_deg(1) > start + 5):
            assert time.monotonic() < deadline, f"no 5 deg jog with 10 states pushed in 60 s ({len(sent_at_s)})"
            ws.send(json.dumps({"jog": {"pan": 30}, "timeout": 0.3}))
            with_deadline = time.monotonic() + 0.1
            while time.monotonic() < with_deadline:
                try:
                    msg = json.loads(ws.recv(timeout=max(0.0, with_deadline - time.monotonic())))
                except TimeoutError:
                    break
                if msg["type"] == "state":
                    sent_at_s.append(msg["server_time"])
        ws.send(json.dumps({"stop": True}))
    # at most 25 a second, in the server's own clock (the client's arrival times bunch up when the
    # machine or the network stalls): each state was taken at least a period after the one before
    gaps_s = [b - a for a, b in zip(sent_at_s, sent_at_s[1:])]
    assert min(gaps_s) >= 1 / 25 - 0.001, sorted(gaps_s)[:5]
    wait_for(lambda: at_rest(web), 30, "the stop")


def test_losing_the_websocket_mid_jog_stops_the_head(web):
    settle(web)
    with connect(ws_url(web)) as ws:
        ws.send(json.dumps({"jog": {"pan": -40}, "timeout": 30}))   # a long dead-man: only the disconnect stops it
        wait_for(lambda: abs(web.console.snapshot()["pan_dps"] or 0) > 20, 15, "the jog to be under way")
    closed_at = time.monotonic()
    wait_for(lambda: at_rest(web), 15, "the head to stop after the disconnect")
    assert time.monotonic() - closed_at < 10


def test_a_socket_that_closes_after_another_took_over_does_not_stop_the_head(web):
    """The dead-man is the owner's: the jogger's socket closing after another socket sent a target
    leaves that target to be reached."""
    settle(web)
    with connect(ws_url(web)) as other:
        with connect(ws_url(web)) as jogger:
            jogger.send(json.dumps({"jog": {"pan": 30}, "timeout": 30}))
            wait_for(lambda: abs(web.console.snapshot()["pan_dps"] or 0) > 10, 15, "the jog to be under way")
            other.send(json.dumps({"pan": -30, "tilt": 8}))
            wait_for(lambda: (web.console.snapshot().get("live") or {}).get("target") == [-30, 8], 15,
                     "the other socket's target taken")
        wait_for(lambda: abs(web.servo_deg(1) + 30) < 0.3 and abs(web.servo_deg(2) - 8) < 0.3, 30,
                 "the target reached after the jogger left")


def test_stop_ends_a_running_sequence(web):
    settle(web)
    r = http_post(web.url + "api/sequences/patrol/run")
    assert r.status_code == 202, r.text
    wait_for(lambda: not at_rest(web, 0.1, 0.2), 30, "the sequence to move the head")
    assert http_post(web.url + "api/move_to", json={"pan": 0, "tilt": 0}).status_code == 409   # only STOP is taken
    assert http_post(web.url + "api/stop").json()["stopped"] == "sequence"
    wait_for(lambda: web.console.snapshot()["job"] is None, 15, "the sequence to end")
    wait_for(lambda: at_rest(web), 15, "the head to rest")
    state = web.console.snapshot()
    assert state["fault"] is None and any(n.startswith("STOP: sequence patrol") for n in state["notes"])


def test_sequences_list_dry_run_and_plot_only_from_the_folder(web):
    names = {s["name"] for s in http_get(web.url + "api/sequences").json()["sequences"]}
    assert {"demo", "patrol"} <= names
    plan = http_get(web.url + "api/sequences/demo").json()
    assert plan["steps"] and plan["duration_s"] > 0
    png = http_get(web.url + "api/sequences/demo/plot.png")
    assert png.status_code == 200 and png.content.startswith(b"\x89PNG")
    for name in ("..%2F..%2Fpantilt", "%2Fetc%2Fpasswd", "nope"):
        r = http_get(web.url + f"api/sequences/{name}")
        assert r.status_code in (400, 404) and "passwd" not in r.text.split("known")[-1]


def test_a_hardware_error_is_shown_as_the_cli_words_it(tmp_path):
    with served() as s:
        with connect(ws_url(s)) as ws:
            ws.send(json.dumps({"jog": {"tilt": 10}, "timeout": 5}))
            wait_for(lambda: s.console.snapshot()["mode"] == "live", 15, "the live session")
            s.sim.servo(1).inject_hardware_error("overheat")
            fault = wait_for(lambda: s.console.snapshot()["fault"], 15, "the fault")
        assert fault["text"].startswith("servo 1 (pan): hardware error: ") and fault["servo_id"] == 1
        assert "pantilt reboot 1" in fault["text"] and fault["kind"] == "ServoHardwareError"
        wait_for(lambda: at_rest(s), 15, "the head to rest after the fault")


def test_a_token_is_required_when_given():
    with served(token="s3cret-token", loopback=False) as s:
        assert http_get(s.url + "api/state").status_code == 401
        assert http_get(s.url).status_code == 401
        assert http_get(s.url + "static/console.js").status_code == 401
        assert http_get(s.url + "api/state", headers={"Authorization": "Bearer wrong-token"}).status_code == 401
        assert http_get(s.url + "api/state", headers={"Authorization": "Bearer s3cret-token"}).status_code == 200
        page = http_get(s.url + "?token=s3cret-token")
        assert page.status_code == 200 and "pantilt_token" in page.headers["set-cookie"]
        assert http_get(s.url + "static/console.js", cookies={"pantilt_token": "s3cret-token"}).status_code == 200
        with pytest.raises(InvalidStatus) as refused:
            connect(ws_url(s)).close()
        assert refused.value.response.status_code == 401
        with connect(ws_url(s, "?token=s3cret-token")) as ws:
            assert json.loads(ws.recv(timeout=10))["type"] == "state"


def pantilt_web(*args):
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    return subprocess.Popen([sys.executable, "-m", "pantilt.controller", "web", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env)


def test_the_cli_makes_a_token_for_a_non_loopback_address_and_warns():
    proc = pantilt_web("--sim", "--listen", "0.0.0.0:0")
    try:
        first = proc.stdout.readline()
        assert first.strip() == "pantilt: on the embedded simulated bus (port: sim), not a real head", first
        line = proc.stdout.readline()
        assert "?token=" in line, line + proc.stderr.read() if proc.poll() is not None else line
        url = line.split("open ", 1)[1].split()[0]
        token = url.split("?token=")[1]
        port = url.split(":")[2].split("/")[0]
        wait_for(lambda: _answers(f"http://127.0.0.1:{port}/api/state"), 30, "the server to listen")
        assert http_get(f"http://127.0.0.1:{port}/api/state").status_code == 401
        assert http_get(f"http://127.0.0.1:{port}/api/state?token={token}").status_code == 200
    finally:
        proc.terminate()
        _, err = proc.communicate(timeout=30)
    assert "warning: listening on 0.0.0.0" in err and "not the loopback" in err


def _answers(url: str) -> bool:
    try:
        http_get(url, timeout=5)
    except httpx.TransportError:
        return False
    return True


@pytest.mark.parametrize("args, message", [
    (["--listen", "8000"], "--listen '8000': expected HOST:PORT"),
    (["--listen", "127.0.0.1:8000", "--token", "short"], "--token: at least 8 characters"),
])
def test_bad_web_flags_are_one_line_and_exit_2(args, message):
    done = subprocess.run([sys.executable, "-m", "pantilt.controller", "web", "--sim", *args],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and message in done.stderr and "Traceback" not in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1


def test_a_sequence_that_cannot_run_is_refused_before_anything_moves(tmp_path):
    (tmp_path / "too_high.yaml").write_text("speed: 30\nsteps:\n  - move: {pan: 0, tilt: 120}\n", encoding="utf-8")
    (tmp_path / "fine.yaml").write_text("speed: 30\nsteps:\n  - move: {pan: 5, tilt: 0}\n", encoding="utf-8")
    (tmp_path / "notes.txt").write_text("not a sequence", encoding="utf-8")
    with served(sequences_dir=str(tmp_path)) as s:
        listed = {q["name"]: q for q in http_get(s.url + "api/sequences").json()["sequences"]}
        assert set(listed) == {"too_high", "fine"}
        r = http_post(s.url + "api/sequences/too_high/run")
        assert r.status_code == 400 and "too_high.yaml" in r.json()["error"] and "tilt" in r.json()["error"]
        assert s.sim.servo(2).read_register("Torque Enable") == 0      # nothing was written
        assert http_post(s.url + "api/sequences/fine/run").status_code == 202
        wait_for(lambda: abs(s.servo_deg(1) - 5) < 0.3, 30, "the sequence of the folder to run")
