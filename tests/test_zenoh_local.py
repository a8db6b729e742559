"""Served heads in this process (HeadServer on embedded emulators), on loopback only: explicit
tcp/127.0.0.1 endpoints on free ports, multicast scouting off. Every wait has a deadline."""
import json
import math
import re
import socket
import threading
import time

import numpy as np
import pytest
import waiting

zenoh = pytest.importorskip("zenoh")

from pantilt.controller.errors import MotionError, PortError, TargetError, UsageError  # noqa: E402
from pantilt.controller.network import wire  # noqa: E402
from pantilt.controller.network.remote import RemoteHead, list_heads, open_remote_head  # noqa: E402
from pantilt.controller.network.server import LINK_CHECK_PERIOD_S, HeadServer  # noqa: E402
from pantilt.controller.network.zenoh_setup import NetworkOptions, open_session  # noqa: E402
from pantilt.controller.runtime.head import Head  # noqa: E402
from pantilt.controller.settings.model import DEFAULT_HEAD  # noqa: E402

pytestmark = pytest.mark.slow
DEADLINE_S = 30.0


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_for(condition, what: str, timeout_s: float = DEADLINE_S):
    return waiting.wait_for(condition, what, timeout_s, every_s=0.02)


class Served:
    def __init__(self, name, prefix="pantilt", config=DEFAULT_HEAD):
        self.port = free_port()
        self.endpoint = f"tcp/127.0.0.1:{self.port}"
        self.log: list[str] = []
        self.server = HeadServer(config, name, NetworkOptions(listen=(self.endpoint,), prefix=prefix),
                                 log=self.log.append)


@pytest.fixture
def two_heads():
    heads = [Served("a"), Served("b")]
    started = []
    try:
        for h in heads:
            h.server.start()
            started.append(h)
        yield heads
    finally:
        for h in started:
            h.server.close()


def client_session(*endpoints, prefix="pantilt"):
    return open_session(NetworkOptions(connect=tuple(endpoints), prefix=prefix), serving=False)


def test_a_head_obeys_only_its_own_name(two_heads):
    a, b = two_heads
    session = client_session(a.endpoint, b.endpoint)
    try:
        wait_for(lambda: len(session.info.peers_zid()) == 2, "both heads connected")
        session.put("pantilt/b/target", json.dumps({"pan": 15, "tilt": 5}))
        session.put("pantilt/*/target", json.dumps({"pan": -30, "tilt": 0}))   # a wildcard: nobody's name
        wait_for(lambda: b.server.counters["commands"] == 1, "b took its command")
        with RemoteHead("b", session=session) as remote_b:
            wait_for(lambda: remote_b.state()["settled"] and abs(remote_b.state()["pan"] - 15) < 0.5, "b at pan 15")
        wait_for(lambda: a.server.counters["foreign"] >= 1 and b.server.counters["foreign"] >= 1,
                 "the wildcard put refused by both")
        assert a.server.counters["commands"] == 0
        assert a.server.state_document()["pan"] == pytest.approx(0.0, abs=0.5)
        assert b.server.state_document()["pan"] == pytest.approx(15.0, abs=0.5)   # the wildcard's -30 not obeyed
        # a motion query on a wildcard is refused by every head; only describe answers it
        replies = []
        done = threading.Event()
        session.get("pantilt/*/cmd", zenoh.handlers.Callback(
            lambda r: replies.append(wire.decode(r.ok.payload.to_bytes())), done.set),
            payload=wire.encode({"op": "home"}), target=zenoh.QueryTarget.ALL,
            consolidation=zenoh.ConsolidationMode.NONE, timeout=10)
        assert done.wait(DEADLINE_S)
        assert len(replies) == 2 and all(not r["ok"] and r["exit_code"] == 2 for r in replies)
        assert all("must name the head" in r["error"] for r in replies)
        assert [h["name"] for h in list_heads(session, "pantilt")] == ["a", "b"]
    finally:
        session.close()


def test_without_endpoints_two_sessions_never_find_each_other():
    """Scouting is off by default: a served head (listening on loopback) and a client on one
    machine, with no endpoint given, stay alone (the control: with an endpoint the same messages
    arrive). The head listens on a free port, not on its default 7447: a test running alongside
    (or another user's) may hold that one; the default itself is test_zenoh_exposure's."""
    port = free_port()
    received = []
    listener = open_session(NetworkOptions(listen=(f"tcp/127.0.0.1:{free_port()}",)), serving=True)
    talker = None
    try:
        talker = open_session(NetworkOptions(), serving=False)
        listener.declare_subscriber("pantilt/x/target", lambda s: received.append(s))
        for _ in range(20):
            talker.put("pantilt/x/target", b"{}")
            time.sleep(0.05)
        assert talker.info.peers_zid() == [] and listener.info.peers_zid() == []
        assert received == []
    finally:
        listener.close()
        if talker is not None:
            talker.close()
    # the control: an explicit endpoint, and the same put arrives
    served = open_session(NetworkOptions(listen=(f"tcp/127.0.0.1:{port}",)), serving=True)
    client = client_session(f"tcp/127.0.0.1:{port}")
    try:
        served.declare_subscriber("pantilt/x/target", lambda s: received.append(s))
        wait_for(lambda: client.info.peers_zid(), "the client connected")

        def put_and_check():
            client.put("pantilt/x/target", b"{}")
            return received
        wait_for(put_and_check, "a put over the explicit endpoint")
    finally:
        client.close()
        served.close()


def test_two_prefixes_on_one_machine_never_see_each_other():
    g1, g2 = Served("cam", prefix="studio1"), Served("cam", prefix="studio2")
    g1.server.start()
    try:
        g2.server.start()
        try:
            session = client_session(g1.endpoint, g2.endpoint)
            try:
                wait_for(lambda: len(session.info.peers_zid()) == 2, "both connected")
                assert [h["prefix"] for h in list_heads(session, "studio1")] == ["studio1"]
                with RemoteHead("cam", NetworkOptions(prefix="studio2"), session=session) as cam2:
                    result = cam2.move_to(pan_deg=10, tilt_deg=0)
                assert result.final_reading.pan_deg == pytest.approx(10, abs=0.5)
                assert g2.server.state_document()["pan"] == pytest.approx(10, abs=0.5)
                assert g1.server.state_document()["pan"] == pytest.approx(0, abs=0.5)   # same name, other group
            finally:
                session.close()
        finally:
            g2.server.close()
    finally:
        g1.server.close()


def test_malformed_payloads_are_counted_and_logged_with_their_key_and_refusals_are_replies(two_heads):
    a, _ = two_heads
    session = client_session(a.endpoint)
    try:
        wait_for(lambda: session.info.peers_zid(), "connected")
        session.put("pantilt/a/target", b"\xff not json")
        session.put("pantilt/a/target", json.dumps({"pan": 10}))       # valid JSON, not a command
        wait_for(lambda: a.server.counters["malformed"] == 1 and a.server.counters["refused"] == 1, "counted")
        assert any(line.startswith("pantilt/a/target: malformed payload") for line in a.log)
        assert any("pantilt/a/target: refused: pan and tilt go together" in line for line in a.log)
        with RemoteHead("a", session=session) as head:
            with pytest.raises(TargetError) as refused:
                head.move_to(pan_deg=500, tilt_deg=0)
            assert refused.value.exit_code == 2 and type(refused.value) is TargetError
            assert "above the pan limit 180.0 deg" in str(refused.value)
            with pytest.raises(UsageError) as unknown:
                head.request("move_to", {"pan": 1, "tilt": 1, "sped_dps": 3})
            assert "unknown key 'sped_dps'" in str(unknown.value) and unknown.value.exit_code == 2
            result = head.move_to(pan_deg=5, tilt_deg=2)   # still serving, unchanged by the refusals
            assert (result.final_reading.pan_deg, result.final_reading.tilt_deg) == pytest.approx((5, 2), abs=0.5)
    finally:
        session.close()


def test_remote_head_has_the_local_heads_methods(two_heads):
    a, _ = two_heads
    public = {n for n in dir(Head) if not n.startswith("_") and callable(getattr(Head, n))}
    api = public - {"open", "plan_move", "plan_sequence", "close"}   # dry runs need no network
    assert api <= set(dir(RemoteHead))
    with open_remote_head("a", connect=[a.endpoint]) as head:
        head.look_at(1.0, 1.0, 0.0)
        assert head.state()["pan"] == pytest.approx(45.0, abs=0.5)
        home = head.home()
        assert (home.final_reading.pan_deg, home.final_reading.tilt_deg) == pytest.approx((0, 0), abs=0.5)
        status = head.status()
        assert [s.joint for s in status.servos] == ["pan", "tilt"] and status.ok
        with head.follow() as live:
            live.target(-20, 10)
            wait_for(lambda: head.state()["settled"] and abs(head.state()["pan"] + 20) < 0.5, "followed to -20")
            live.by(5.0, 0.0)   # as LiveSession.by: an offset from the current target
            wait_for(lambda: head.state()["settled"] and abs(head.state()["pan"] + 15) < 0.5, "offset to -15")
        head.torque(False)
        assert head.state()["torque"] is False
    with pytest.raises(PortError, match="no head named zz answers"):
        with open_remote_head("zz", connect=[a.endpoint]) as nobody:
            nobody.status()


def test_world_frame_targets_use_the_mount(tmp_path):
    """A world point is pointed at from where the head is mounted: checked against scipy's rotation."""
    from scipy.spatial.transform import Rotation

    from pantilt.controller.settings.head_file import load_config

    path = tmp_path / "head.yaml"
    path.write_text("name: m\nmount:\n  position_m: [1.0, -2.0, 0.5]\n  yaw_deg: 120\n  pitch_deg: 10\n"
                    "  roll_deg: -5\n")
    config = load_config(str(path))
    served = Served("m", config=config)
    served.server.start()
    try:
        point = np.array([4.0, 1.0, 2.0])
        rotation = Rotation.from_euler("ZYX", [120, 10, -5], degrees=True)   # intrinsic z-y'-x''
        local = rotation.inv().apply(point - np.array([1.0, -2.0, 0.5]))
        pan = math.degrees(math.atan2(local[1], local[0]))
        tilt = math.degrees(math.atan2(local[2], math.hypot(local[0], local[1])))
        with open_remote_head("m", connect=[served.endpoint]) as head:
            result = head.look_at(*point, frame="world")
            assert (result.final_reading.pan_deg, result.final_reading.tilt_deg) == pytest.approx((pan, tilt), abs=0.3)
            with head.follow() as live:
                live.look_at(*(point + [0, 0, 1.0]), frame="world")
                local2 = rotation.inv().apply(point + [0, 0, 1.0] - np.array([1.0, -2.0, 0.5]))
                tilt2 = math.degrees(math.atan2(local2[2], math.hypot(local2[0], local2[1])))
                wait_for(lambda: head.state()["settled"] and abs(head.state()["tilt"] - tilt2) < 0.5,
                         "followed the world point")
            with pytest.raises(UsageError, match="frame world goes with look_at"):
                head.move_to(pan_deg=1, tilt_deg=1, frame="world")
    finally:
        served.server.close()


def test_bad_network_flags_are_one_line_usage_errors(tmp_path):
    with pytest.raises(UsageError, match="--connect 'localhost:7447': not an endpoint"):
        NetworkOptions(connect=("localhost:7447",))
    with pytest.raises(UsageError, match="--prefix 'a/\\*'"):
        NetworkOptions(prefix="a/*")
    with pytest.raises(UsageError, match="--zenoh-config .*missing.json5"):
        open_session(NetworkOptions(config_file=str(tmp_path / "missing.json5")), serving=False)
    with pytest.raises(UsageError, match="--name: 'a/b' is not a head name"):
        HeadServer(DEFAULT_HEAD, "a/b", NetworkOptions())


def test_remote_follow_streams_stdin_lines_to_the_heads_target(two_heads, monkeypatch, capsys):
    """The `--remote` branch for `pantilt follow` (controller/cli/commands/remote.follow)."""
    import argparse
    import io

    from pantilt.controller.cli.commands import remote

    a, b = two_heads
    monkeypatch.setattr("sys.stdin", io.StringIO('{"pan": 12, "tilt": 3}\nnot json\n\n'))
    args = argparse.Namespace(remote="a", connect=[a.endpoint], zenoh_config=None, scout=False, mode="peer",
                              prefix="pantilt")
    assert remote.follow(args) == 0                         # as locally: a bad line is skipped
    out, err = capsys.readouterr()
    assert "pantilt follow: warning: stdin:2: not JSON" in err and err.rstrip().endswith("line skipped")
    assert re.fullmatch(r"followed 1 command, 1 bad line skipped; settled at pan 1[12]\.\d\d deg, "
                        r"tilt [23]\.\d\d deg\n", out), out
    assert a.server.state_document()["pan"] == pytest.approx(12, abs=0.5)
    assert b.server.counters["commands"] == 0


def test_group_follow_sends_one_world_target_to_every_head(monkeypatch, tmp_path):
    import io

    from pantilt.controller.cli.commands.group import _follow
    from pantilt.controller.settings.head_file import load_config

    path = tmp_path / "east.yaml"
    path.write_text("mount:\n  position_m: [0.0, 2.0, 0.0]\n  yaw_deg: -90\n")
    heads = [Served("west"), Served("east", config=load_config(str(path)))]
    for h in heads:
        h.server.start()
    try:
        session = client_session(*(h.endpoint for h in heads))
        try:
            monkeypatch.setattr("sys.stdin", io.StringIO('{"look_at": [2.0, 2.0, 0.0]}\n'))
            assert _follow(session, "pantilt", ["west", "east"]) == 0
            # west at the origin sees (2, 2, 0) at 45 deg left; east, at (0, 2) facing -y, at 90 deg... left
            for h, pan in zip(heads, (45.0, 90.0)):
                wait_for(lambda h=h, pan=pan: h.server.state_document()["settled"]
                         and abs(h.server.state_document()["pan"] - pan) < 0.5, f"{h.server.name} at pan {pan}")
        finally:
            session.close()
    finally:
        for h in heads:
            h.server.close()


def test_endpoints_from_a_zenoh_configuration_file(tmp_path):
    """The file's settings are Zenoh's own (TLS, access control, ... the same way): here its listen
    endpoint, which a client then reaches."""
    port = free_port()
    path = tmp_path / "zenoh.json5"
    path.write_text('{ // JSON5, as Zenoh reads it\n  listen: { endpoints: ["tcp/127.0.0.1:%d"] },\n}\n' % port)
    server = HeadServer(DEFAULT_HEAD, "filed", NetworkOptions(config_file=str(path)))
    server.start()
    try:
        with open_remote_head("filed", connect=[f"tcp/127.0.0.1:{port}"]) as head:
            assert head.describe()["name"] == "filed"
    finally:
        server.close()


def test_the_live_sessions_bus_errands_and_planned_paths():
    """The two hooks the server uses: `on_bus` runs in the loop thread between ticks (its result or
    its exception comes back), `follow_path` runs a plan's samples as they are."""
    from pantilt.controller.live.generator import PlannedPath

    with Head.open() as head:
        with head.follow() as live:
            names = live.on_bus(lambda bus: threading.current_thread().name)
            assert names == "pantilt-live"
            with pytest.raises(ZeroDivisionError):
                live.on_bus(lambda bus: 1 / 0)
            plan = head.plan_move(pan_deg=10, tilt_deg=-5)
            live.follow_path(PlannedPath(plan.pan_deg, plan.tilt_deg))
            assert live.wait_settled(DEADLINE_S)
            state = live.state()
            assert (state.pan_cmd_deg, state.tilt_cmd_deg) == (plan.pan_deg[-1], plan.tilt_deg[-1])
        with pytest.raises(UsageError, match="ended"):
            live.on_bus(lambda bus: None)


def test_state_is_published_at_the_configured_rate_with_its_fields():
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    server = HeadServer(DEFAULT_HEAD, "rated", NetworkOptions(listen=(endpoint,)), state_rate_hz=20)
    server.start()
    states = []
    session = client_session(endpoint)
    try:
        session.declare_subscriber("pantilt/rated/state", lambda s: states.append(json.loads(s.payload.to_bytes())))
        wait_for(lambda: len(states) >= 21, "21 states")
    finally:
        session.close()
        server.close()
    # the median interval of the head's own timestamps: robust to a stalled machine
    assert np.median(np.diff([s["time"] for s in states[:21]])) == pytest.approx(0.05, abs=0.01)
    assert {"time", "pan", "tilt", "pan_cmd", "tilt_cmd", "pan_dps", "tilt_dps", "target", "mode", "settled",
            "faults", "counters", "torque", "deadman", "name"} <= set(states[-1])
    with pytest.raises(UsageError, match="--state-rate 0"):
        HeadServer(DEFAULT_HEAD, "x", NetworkOptions(), state_rate_hz=0)


def test_remote_status_prints_the_table_local_status_prints(two_heads, capsys):
    from pantilt.controller.cli import app

    def table(out: str) -> list[dict]:
        lines = out.splitlines()   # "bus ...", the header, one row per servo
        header = lines[1].split()
        return [dict(zip(header, line.split())) for line in lines[2:]]

    assert app.main(["status", "--remote", "a", "--connect", two_heads[0].endpoint]) == 0
    remote = table(capsys.readouterr().out)
    assert app.main(["status"]) == 0   # the packaged head, as served: the embedded emulator
    local = table(capsys.readouterr().out)
    same = ("ID", "joint", "model", "fw", "hw_error")   # not its limits: serving writes them
    assert [{k: row[k] for k in same} for row in remote] == [{k: row[k] for k in same} for row in local]
    assert [list(row) for row in remote] == [list(row) for row in local] and len(remote) == 2


def test_status_json_of_a_head_nobody_serves_is_still_a_document(capsys):
    from pantilt.controller.cli import app

    code = app.main(["status", "--json", "--remote", "nobody", "--connect", f"tcp/127.0.0.1:{free_port()}"])
    out, err = capsys.readouterr()
    assert code == 1
    assert json.loads(out) == {"remote": "nobody", "ok": False, "exit_code": 1,
                               "error": json.loads(out)["error"]} and "no head named nobody" in out
    assert err.strip().splitlines() == [f"pantilt status: error: {json.loads(out)['error']}"]


def test_remote_follow_holds_a_moving_target_at_the_end_of_input(two_heads, monkeypatch, capsys):
    import argparse
    import io

    from pantilt.controller.cli.commands import remote

    _, b = two_heads
    monkeypatch.setattr("sys.stdin", io.StringIO('{"pan": 0, "tilt": 0, "pan_rate": 10}\n'))
    args = argparse.Namespace(remote="b", connect=[b.endpoint], zenoh_config=None, scout=False, mode="peer",
                              prefix="pantilt")
    assert remote.follow(args) == 0
    settled_pan = float(re.search(r"settled at pan (-?[\d.]+) deg", capsys.readouterr().out).group(1))
    state = b.server.state_document()
    assert state["settled"] and state["pan_dps"] == 0.0 and state["pan"] == pytest.approx(settled_pan, abs=0.5), \
        (state, b.log[-10:])     # the server's last lines: a dead-man or a fault would be there
    time.sleep(0.3)   # not moving on with the target's rate
    assert b.server.state_document()["pan"] == pytest.approx(settled_pan, abs=0.5)


def test_a_move_superseded_by_a_stop_replies_so_and_the_head_stops(two_heads):
    a, _ = two_heads
    with open_remote_head("a", connect=[a.endpoint]) as head:
        outcome = {}

        def long_move():
            try:
                head.move_to(pan_deg=170, tilt_deg=0, speed_dps=5)    # ~34 s
            except MotionError as err:
                outcome["error"] = err
        mover = threading.Thread(target=long_move)
        mover.start()
        wait_for(lambda: head.state()["mode"] == "planned" and abs(head.state()["pan"]) > 0.5, "moving")
        with open_remote_head("a", connect=[a.endpoint]) as other:
            other.stop()
        mover.join(DEADLINE_S)
        assert "superseded by a stop command before it arrived" in str(outcome["error"])
        assert outcome["error"].exit_code == 1
        state = head.state()
        assert state["mode"] == "hold" and state["pan"] < 10


def linked_session(served, head_name):
    """A client session of `served`, returned once the head has seen the link: the states it got over
    it span several of the head's link checks (both run in the head's publishing loop)."""
    session = client_session(served.endpoint)
    seen_s: list[float] = []
    session.declare_subscriber(f"pantilt/{head_name}/state",
                               lambda s: seen_s.append(json.loads(s.payload.to_bytes())["time"]))
    wait_for(lambda: seen_s and seen_s[-1] - seen_s[0] > 5 * LINK_CHECK_PERIOD_S, "the head to have seen the link")
    return session


def test_losing_the_last_link_stops_a_jog_and_holds_a_plain_target():
    """The service's dead-man through the Zenoh adapter: the last link gone while a jog runs on
    stops it (said on `events` once a link is back); a plain target is held."""
    a = Served("dm")
    a.server.start()
    try:
        session = linked_session(a, "dm")
        session.put("pantilt/dm/target", json.dumps({"jog": {"pan": 20}, "timeout": 30}))
        wait_for(lambda: (a.server.state_document().get("pan_dps") or 0) > 10, "the jog")
        session.close()
        wait_for(lambda: a.server.counters["deadman_stops"] == 1, "the dead-man")
        wait_for(lambda: a.server.state_document()["mode"] == "hold", "the head at rest")
        assert "lost every Zenoh link while in jog mode" in a.server.state_document()["deadman"]
        other = linked_session(a, "dm")
        try:
            wait_for(lambda: any(line.startswith("event deadman: why=lost every Zenoh link") for line in a.log),
                     "the deadman event once a link is back")
            other.put("pantilt/dm/target", json.dumps({"pan": -10, "tilt": 4}))
            wait_for(lambda: a.server.state_document()["target"] == [-10, 4], "the plain target taken")
        finally:
            other.close()
        wait_for(lambda: not a.server._session.info.peers_zid(), "the last link gone")
        ticks = a.server.state_document()["ticks"]
        wait_for(lambda: a.server.state_document()["ticks"] > ticks + 50, "a few link checks")
        doc = a.server.state_document()
        assert a.server.counters["deadman_stops"] == 1 and doc["target"] == [-10, 4] and doc["mode"] != "stop"
        assert doc["deadman"] is None        # cleared by the command after it
    finally:
        a.server.close()
