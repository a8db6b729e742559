"""The rotctld server over raw sockets, on a live session on the embedded emulator: every command
(short and long form), the Extended Response Protocol, errors that never move the head, several
clients, disconnects, limits on clients and lines, and the az/el conventions."""
from __future__ import annotations

import dataclasses
import ipaddress
import math
import socket
import time

import pytest
from rotctld_helpers import DEADLINE_S, Client, Served, with_rotator

from pantilt.controller.settings.head_file import load_default_config
from pantilt.controller.settings.model import JointConfig

pytestmark = pytest.mark.slow

SETTLE_DEG = 0.6        # the read-back on a target: the configured settle tolerance plus rounding


@pytest.fixture
def served():
    server = Served()
    yield server
    server.close()


def _position(client) -> tuple[float, float]:
    az, el = client.ask("p", 2)
    return float(az), float(el)


def _arrive(served, client, az, el):
    """Poll `p` until the head reports (az, el)."""
    deadline = time.monotonic() + DEADLINE_S
    while time.monotonic() < deadline:
        now = _position(client)
        if abs(now[0] - az) < SETTLE_DEG and abs(now[1] - el) < SETTLE_DEG:
            return now
        time.sleep(0.02)
    raise AssertionError(f"the head never reported {az}, {el}: last {now}")


def test_set_and_get_position_short_and_long(served):
    c = served.client()
    assert c.ask("P 20 10") == ["RPRT 0"]
    _arrive(served, c, 20.0, 10.0)
    # compass bearing 20 (clockwise) is pan -20 (pan counter-clockwise), north at pan 0
    state = served.wait_for(lambda s: s.settled and s.last_command == 1, "the head at rest")
    assert (state.pan_deg, state.tilt_deg) == pytest.approx((-20.0, 10.0), abs=SETTLE_DEG)
    assert c.ask("\\set_pos -30.5 5") == ["RPRT 0"]
    az, el = _arrive(served, c, -30.5, 5.0)
    long_az, long_el = (float(v) for v in c.ask("\\get_pos", 2))
    assert (long_az, long_el) == pytest.approx((az, el), abs=SETTLE_DEG)
    assert all(len(v.split(".")[1]) == 2 for v in c.ask("p", 2)), "values as Hamlib 4.5 prints them: %.2f"


def test_extended_response_protocol(served):
    c = served.client()
    assert c.ask("+P 10 20", 2) == ["set_pos: 10 20", "RPRT 0"]
    _arrive(served, c, 10.0, 20.0)
    lines = c.ask("+\\get_pos", 4)
    assert lines[0] == "get_pos:" and lines[3] == "RPRT 0"
    assert lines[1].startswith("Azimuth: ") and lines[2].startswith("Elevation: ")
    assert float(lines[1].split(": ")[1]) == pytest.approx(10.0, abs=SETTLE_DEG)
    one_line = c.ask(";p")[0].split(";")
    assert one_line[0] == "get_pos:" and one_line[-1] == "RPRT 0" and one_line[1].startswith("Azimuth: ")
    assert c.ask("|S") == ["stop:|RPRT 0"]
    assert c.ask("+_", 3)[1].startswith("Info: pantilt")
    assert c.ask("+P abc 10", 2) == ["set_pos: abc 10", "RPRT -1"]


def test_dump_state_reports_the_joint_limits_as_azimuth_and_elevation(served):
    c = served.client()
    # the default head: pan -180..180 (north at pan 0, window -180..180), tilt -90..90
    assert c.ask("\\dump_state", 9) == ["1", "1", "min_az=-180.000000", "max_az=180.000000", "min_el=-90.000000",
                                        "max_el=90.000000", "south_zero=0", "rot_type=AzEl", "done"]
    c.send(b"+\\dump_state\n")
    erp = c.read_until("RPRT")
    assert erp[0] == "dump_state:" and "Minimum Azimuth: -180.000000" in erp and erp[-1] == "RPRT 0"
    for line in (b"1\n", b"\\dump_caps\n"):
        c.send(line)
        caps = c.read_until("RPRT")
        assert caps[0].startswith("Caps dump for model:") and "Max Elevation:\t\t90.00" in caps and caps[-1] == "RPRT 0"


def test_info_and_status(served):
    c = served.client()
    assert c.ask("_")[0].startswith("pantilt pan-tilt head")
    assert c.ask("\\get_info")[0].startswith("pantilt pan-tilt head")
    assert c.ask("M 16 50") == ["RPRT 0"]    # right = clockwise = pan decreasing
    served.wait_for(lambda s: s.pan_dps < -1.0, "pan moving clockwise")
    flags = c.ask("s")[0].split()
    assert {"MOVING", "MOVING_AZ", "MOVING_RIGHT"} <= set(flags)
    assert c.ask("\\stop") == ["RPRT 0"]


@pytest.mark.parametrize("direction, pan_sign, tilt_sign", [
    ("2", 0, 1), ("4", 0, -1), ("8", 1, 0), ("16", -1, 0), ("32", 1, 1), ("64", -1, 1), ("128", 1, -1),
    ("256", -1, -1), ("UP", 0, 1), ("CCW", 1, 0)])
def test_move_directions_and_speed_share(served, direction, pan_sign, tilt_sign):
    c = served.client()
    assert c.ask(f"M {direction} 20") == ["RPRT 0"]
    # 20 % of each joint's 180 deg/s limit, in the direction's sense
    state = served.wait_for(lambda s: abs(s.pan_dps - pan_sign * 36.0) < 0.5
                            and abs(s.tilt_dps - tilt_sign * 36.0) < 0.5, f"M {direction} at 20 %")
    assert state.mode == "jog"
    assert c.ask("\\move 2 -1") == ["RPRT 0"]          # -1: the same speed as before
    served.wait_for(lambda s: abs(s.tilt_dps - 36.0) < 0.5 and abs(s.pan_dps) < 0.5, "M 2 -1 at the last speed")
    assert c.ask("S") == ["RPRT 0"]
    served.wait_for(lambda s: s.mode == "hold" and s.pan_dps == 0.0 and s.tilt_dps == 0.0, "a stop")


def test_jog_stops_at_its_safety_timeout():
    served = Served(jog_timeout_s=0.3)
    try:
        c = served.client()
        assert c.ask("M 8 10") == ["RPRT 0"]
        served.wait_for(lambda s: s.mode == "jog", "the jog")
        state = served.wait_for(lambda s: s.mode == "hold", "the jog timing out")
        assert state.pan_dps == 0.0
    finally:
        served.close()


def test_stop_decelerates_short_of_the_target(served):
    c = served.client()
    assert c.ask("P -170 0") == ["RPRT 0"]        # pan 170: a few seconds at 45 deg/s
    served.wait_for(lambda s: s.pan_cmd_deg > 20.0, "the move under way")
    assert c.ask("S") == ["RPRT 0"]
    state = served.wait_for(lambda s: s.mode == "hold", "the stop")
    assert 20.0 < state.pan_cmd_deg < 165.0


def test_park_and_reset(served):
    c = served.client()
    assert c.ask("P 40 30") == ["RPRT 0"]
    _arrive(served, c, 40.0, 30.0)
    assert c.ask("K") == ["RPRT 0"]                 # no park configured: pan 0, tilt 0
    _arrive(served, c, 0.0, 0.0)
    assert c.ask("P 40 30") == ["RPRT 0"]
    served.wait_for(lambda s: s.pan_cmd_deg < -5.0, "the move under way")
    assert c.ask("\\reset 1") == ["RPRT 0"]          # stops, as S does
    served.wait_for(lambda s: s.mode == "hold", "the reset's stop")
    assert c.ask("R 1") == ["RPRT 0"] and c.ask("\\park") == ["RPRT 0"]
    _arrive(served, c, 0.0, 0.0)


def test_configured_park_pose():
    config = with_rotator(load_default_config(), north_pan_deg=30.0, azimuth="0..360", park=(180.0, 20.0))
    served = Served(config)
    try:
        c = served.client()
        assert c.ask("K") == ["RPRT 0"]
        state = served.wait_for(lambda s: s.settled and s.last_command >= 1, "the park pose")
        assert state.pan_deg == pytest.approx(-150.0, abs=SETTLE_DEG)     # 30 - 180
        assert _position(c) == pytest.approx((180.0, 20.0), abs=SETTLE_DEG)
    finally:
        served.close()


def test_quit_closes_only_that_connection(served):
    a, b = served.client(), served.client()
    a.send(b"q\n")
    assert a.closed_by_server()
    b.send(b"Q\n")
    assert b.closed_by_server()
    assert served.client().ask("S") == ["RPRT 0"]


BAD_LINES = [
    (b"P abc 10", -1), (b"P 10", -1), (b"P 10 20 30", -1), (b"P", -1), (b"P nan 0", -1), (b"P 0 nan", -1),
    (b"P inf 0", -1), (b"P 1e400 0", -1), (b"P 10 95", -1), (b"P 10 -95", -1), (b"P 1000 0", -1),
    (b"P 0x10 0", -1), (b"P 1_0 0", -1), (b"P 10,5 0", -1), (b"M 3 50", -1), (b"M 8 0", -1), (b"M 8 101", -1),
    (b"M x 5", -1), (b"M 8 fast", -1), (b"M 8", -1), (b"R -1", -1), (b"R x", -1), (b"R", -1), (b"Z", -1),
    (b"\\foo", -1), (b"pp", -1), (b"+", -1), (b"C a b", -4), (b"\\set_conf a b", -4), (b"w x", -4),
    (b"L 1 2 3", -4), (b"\\get_level x", -4), (b"\x00\x01\x02", -1), (b"\xff\xfe\x80 P 10 10", -1),
    (b"P \xc3\xa910 10", -1), (b"P 10\x0720 10", -1),
]


def test_bad_lines_get_an_error_and_never_move_the_head(served):
    c = served.client()
    before = served.live.state()
    for line, code in BAD_LINES:
        assert c.ask(line) == [f"RPRT {code}"], line
    assert c.ask(b"P " + b"1" * 2000) == ["RPRT -1"]       # over 1 KiB: refused, skipped to its end
    c.send(b"9" * 5000)                                      # no newline in sight: refused once
    assert c.read_line() == "RPRT -1"
    c.send(b"9" * 3000 + b"\n")                             # ... up to its end, silently
    assert served.live.state().commands == before.commands, "a refused line sent something to the head"
    assert c.ask("P 5 5") == ["RPRT 0"], "the server serves on after garbage"
    _arrive(served, c, 5.0, 5.0)
    assert served.live.state().commands == before.commands + 1


def test_empty_lines_and_comments_get_no_reply_and_crlf_is_accepted(served):
    c = served.client()
    c.send(b"\n  \n# a comment\r\n")
    assert c.ask(b"S\r") == ["RPRT 0"]        # the first reply is the stop's: nothing came before it
    assert c.ask(b"  p  ", 2)[0]


def test_several_clients_commands_applied_in_arrival_order(served):
    clients = [served.client() for _ in range(4)]
    targets = [(10.0, 5.0), (-20.0, 15.0), (35.0, 25.0), (-5.0, 40.0)]
    for client, (az, el) in zip(clients, targets):
        assert client.ask(f"P {az} {el}") == ["RPRT 0"]       # each reply to its own client
    az, el = targets[-1]
    _arrive(served, clients[0], az, el)        # the last command wins
    for client in clients:
        assert _position(client) == pytest.approx((az, el), abs=SETTLE_DEG)


def test_a_client_that_disconnects_leaves_the_head_on_its_last_target(served):
    c = served.client()
    c.send(b"P 60 30\n")
    c.close()                                  # without waiting for the reply
    state = served.wait_for(lambda s: s.settled and s.last_command >= 1, "the head on the target")
    assert (state.pan_deg, state.tilt_deg) == pytest.approx((-60.0, 30.0), abs=SETTLE_DEG)
    served.wait_for(lambda s: s.ticks > state.ticks + 20, "a few more ticks")
    held = served.live.state()
    assert (held.pan_cmd_deg, held.tilt_cmd_deg) == pytest.approx((-60.0, 30.0), abs=1e-6) and held.mode != "stop"
    assert served.client().ask("S") == ["RPRT 0"], "the server serves the next client"


def test_a_client_that_disconnects_mid_jog_stops_it(served):
    c = served.client()
    assert c.ask("M 8 10") == ["RPRT 0"]
    served.wait_for(lambda s: s.mode == "jog", "the jog")
    c.close()
    served.wait_for(lambda s: s.mode == "hold", "the jog stopped when its client left")


def test_at_most_max_clients():
    served = Served(max_clients=2)
    try:
        a, b = served.client(), served.client()
        assert a.ask("S") == ["RPRT 0"] and b.ask("S") == ["RPRT 0"]
        third = served.client()
        assert third.closed_by_server()
        a.close()
        served.wait_for(lambda s: served.server.clients == 1, "the first client gone")
        assert served.client().ask("S") == ["RPRT 0"]
    finally:
        served.close()


def test_idle_clients_are_dropped():
    served = Served(idle_timeout_s=0.3)
    try:
        quiet = served.client()
        assert quiet.closed_by_server()
        served.wait_for(lambda s: any("silent for 0.3 s" in note for note in served.notes), "the note")
    finally:
        served.close()


def test_a_client_that_never_reads_cannot_stall_the_others(served):
    hog = socket.create_connection(("127.0.0.1", served.port))
    hog.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    hog.sendall(b"\\dump_caps\n" * 20000)       # megabytes of replies it never reads
    c = served.client()
    assert c.ask("S") == ["RPRT 0"]
    assert c.ask("p", 2)
    hog.close()


def test_tolerance_ignores_tiny_updates():
    served = Served(tolerance_deg=2.0)
    try:
        c = served.client()
        assert c.ask("P 10 10") == ["RPRT 0"]
        served.wait_for(lambda s: s.settled and s.last_command == 1, "the first target")
        assert c.ask("P 11 10.5") == ["RPRT 0"]            # 1.1 deg away: accepted, ignored
        assert served.live.state().commands == 1 and served.service.ignored_steps == 1
        assert c.ask("P 13 10") == ["RPRT 0"]              # 3 deg away: moves
        state = served.wait_for(lambda s: s.settled and s.last_command == 2, "the second target")
        assert state.pan_deg == pytest.approx(-13.0, abs=SETTLE_DEG)
    finally:
        served.close()


def test_regular_steps_are_fed_forward_and_the_head_moves_between_them():
    """Three steps 1 s apart (on the service's clock) at 2 deg/s: from the third the head moves on
    at the estimated rate instead of stopping on it."""
    now = [100.0]
    served = Served(clock=lambda: now[0])
    try:
        c = served.client()
        for i, az in enumerate((10.0, 12.0, 14.0)):
            assert c.ask(f"P {az} 20") == ["RPRT 0"]
            if i < 2:
                served.wait_for(lambda s, n=i + 1: s.settled and s.last_command == n, f"step {i + 1} reached")
            now[0] += 1.0
        # bearing +2 deg/s is pan -2 deg/s
        state = served.wait_for(lambda s: s.target is not None and s.target[0] < -14.5
                                and abs(s.pan_dps + 2.0) < 0.2, "the head moving on with the steps' rate")
        assert not state.settled and state.mode == "track"
        now[0] += 30.5                       # no step for longer than the horizon (30 s at least)
        served.wait_for(lambda s: s.mode == "hold", "the feed-forward ending at its horizon")
        for az in (20.0, 22.0, 24.0):        # tracking again; then the client leaves
            assert c.ask(f"P {az} 20") == ["RPRT 0"]
            now[0] += 1.0
        served.wait_for(lambda s: s.mode == "track" and abs(s.pan_dps + 2.0) < 0.2, "tracking again")
        c.close()
        served.wait_for(lambda s: s.mode == "hold", "the head at rest once its tracking client left")
    finally:
        served.close()


def test_bearing_convention_north_offset_and_0_360_window():
    config = with_rotator(load_default_config(), north_pan_deg=30.0, azimuth="0..360")
    served = Served(config)
    try:
        c = served.client()
        assert c.ask("\\dump_state", 9)[2:4] == ["min_az=0.000000", "max_az=360.000000"]
        assert c.ask("P 350 10") == ["RPRT 0"]              # pan 30 - 350 = -320, a turn from 40
        state = served.wait_for(lambda s: s.settled and s.last_command == 1, "the target")
        assert state.pan_deg == pytest.approx(40.0, abs=SETTLE_DEG)
        assert _position(c) == pytest.approx((350.0, 10.0), abs=SETTLE_DEG)
        assert c.ask("P -10 10") == ["RPRT 0"]              # the same bearing from a -180..180 client
        state = served.wait_for(lambda s: s.last_command == 2 and s.settled, "no move")
        assert state.pan_deg == pytest.approx(40.0, abs=SETTLE_DEG)
    finally:
        served.close()


def test_elevation_above_90_takes_the_flipped_solution_when_the_tilt_range_allows():
    base = load_default_config()
    config = dataclasses.replace(base, tilt=JointConfig("tilt", 2, min_deg=-10.0, max_deg=180.0))
    served = Served(config)
    try:
        c = served.client()
        assert c.ask("\\dump_state", 9)[4:6] == ["min_el=-10.000000", "max_el=180.000000"]
        assert c.ask("P 10 120") == ["RPRT 0"]
        state = served.wait_for(lambda s: s.settled and s.last_command == 1, "the flipped pose")
        assert (state.pan_deg, state.tilt_deg) == pytest.approx((-10.0, 120.0), abs=SETTLE_DEG)
        # over the top: the boresight points at bearing 190, 60 deg up
        pan, tilt = math.radians(state.pan_deg), math.radians(state.tilt_deg)
        d = (math.cos(tilt) * math.cos(pan), math.cos(tilt) * math.sin(pan), math.sin(tilt))
        assert math.degrees(math.asin(d[2])) == pytest.approx(60.0, abs=SETTLE_DEG)
        assert (-math.degrees(math.atan2(d[1], d[0]))) % 360 == pytest.approx(190.0, abs=SETTLE_DEG)
        assert c.ask("P 10 -20") == ["RPRT -1"]             # below the tilt limit -10
    finally:
        served.close()


def _own_address(family: int, probe: str) -> str | None:
    """A non-loopback address of this machine: the source it would use towards `probe` (no packet
    is sent), or None when it has none."""
    with socket.socket(family, socket.SOCK_DGRAM) as probe_sock:
        try:
            probe_sock.connect((probe, 9))
        except OSError:
            return None
        address = ipaddress.ip_address(probe_sock.getsockname()[0])
    return None if address.is_loopback or address.is_unspecified or address.is_link_local else str(address)


@pytest.mark.parametrize("listen, family, probe", [("0.0.0.0", socket.AF_INET, "192.0.2.1"),
                                                   ("::", socket.AF_INET6, "2001:db8::1")], ids=["ipv4", "ipv6"])
def test_a_client_outside_the_allowed_networks_is_refused_and_loopback_is_always_served(listen, family, probe):
    """The rotctld protocol has no credentials: a non-loopback server checks each client's address.
    Real connections: from this machine's own non-loopback address (to itself, over loopback
    routing, but with that source address) and from loopback addresses other than 127.0.0.1."""
    own = _own_address(family, probe)
    if own is None:
        pytest.skip(f"this machine has no non-loopback {'IPv6' if family == socket.AF_INET6 else 'IPv4'} address")
    elsewhere = next(ipaddress.ip_network(n) for n in ("198.51.100.0/24", "203.0.113.0/24", "2001:db8:1::/48",
                                                       "2001:db8:2::/48")
                     if ipaddress.ip_network(n).version == ipaddress.ip_address(own).version
                     and ipaddress.ip_address(own) not in ipaddress.ip_network(n))
    try:
        served = Served(host=listen, allowed=[elsewhere])
    except OSError as err:
        pytest.skip(f"cannot listen on {listen}: {err}")
    try:
        refused = Client(served.port, own, source=own)
        try:
            refused.send(b"P 30 10\n")
        except OSError:
            pass                                           # already closed by the server
        assert refused.closed_by_server()
        refused.close()
        assert served.server.refused == 1 and served.server.accepted == 0
        port_of = own if ":" not in own else f"[{own}]"
        assert any(note.startswith(f"refused {port_of}:") or note.startswith(f"refused [::ffff:{own}]:")
                   for note in served.notes if "not loopback and not in --allow-from" in note), served.notes
        assert served.live.state().last_command == 0      # the refusal changed nothing on the head
        loop_host = "::1" if family == socket.AF_INET6 else "127.0.0.1"
        for source in (("::1",) if family == socket.AF_INET6 else ("127.0.0.1", "127.0.0.2", "127.3.4.5")):
            c = Client(served.port, loop_host, source=source)   # loopback: served whatever --allow-from says
            assert c.ask("P 0 5") == ["RPRT 0"]
            c.close()
        served.server.allowed = (ipaddress.ip_network(own),)    # now its network is allowed: served
        c = Client(served.port, own, source=own)
        assert c.ask("P 10 5") == ["RPRT 0"]
        assert _position(c) is not None and served.server.refused == 1
        c.close()
    finally:
        served.close()
