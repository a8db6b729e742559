"""The one arbitration of a served head (controller/service/), tested once here; the adapters'
own tests (test_web*, test_zenoh*, test_rotctld*, test_hardening_*) run the same rules through
their wires.

The rules alone on the pure `Arbiter`; then on a `HeadService` over a live session on the emulator
(a pty: the live session runs on the wall clock, so a planned path cannot run on virtual time yet),
where the emulator's own registers say whether the head moved or rests. Deadlines are generous
conditions, never fixed sleeps.
"""
from __future__ import annotations

import dataclasses
import threading
import time

import pytest
import waiting

from pantilt.controller.errors import MotionError
from pantilt.controller.live.commands import parse_command
from pantilt.controller.runtime.head import make_target, move_motion, move_planner
from pantilt.controller.service import Arbiter, Busy, HeadService, MoveRequest
from pantilt.controller.settings.model import DEFAULT_HEAD
from pantilt.sim.bus import SimBus

PATIENT_S = 60.0
TICKS_PER_DEG = 4096 / 360          # X-series, the e-Manual
CENTRE_TICKS = 2048


# ------------------------------------------------------------------ the rules, pure
def test_the_latest_command_wins_and_owns_the_head():
    arbiter = Arbiter()
    first = arbiter.claim("a", runs=True)
    second = arbiter.claim("b", runs=False)
    assert not arbiter.current(first) and arbiter.current(second)
    assert arbiter.owner.client == "b"
    assert arbiter.superseded_by.startswith("a later command")


def test_an_exclusive_move_refuses_others_until_it_ends_and_stop_always_wins():
    arbiter = Arbiter()
    move = arbiter.claim("web", runs=True, exclusive="sequence patrol is running: press STOP first")
    with pytest.raises(Busy, match="sequence patrol is running"):
        arbiter.claim("someone", runs=False)
    assert arbiter.current(move)                       # the refusal changed nothing
    arbiter.stop()                                     # from anyone, never refused
    assert not arbiter.current(move) and arbiter.owner is None and not arbiter.busy
    assert arbiter.superseded_by == "a stop command"
    arbiter.claim("someone", runs=False)               # taken again
    later = arbiter.claim("web", runs=True, exclusive="move is running")
    arbiter.release(later)                             # it ended: nothing refused any more
    arbiter.claim("someone", runs=False)


def test_the_dead_man_stops_only_a_motion_that_runs_on_without_its_owner():
    arbiter = Arbiter()
    arbiter.claim("jogger", runs=True)
    assert arbiter.left("bystander") is False          # not the owner: nothing happens
    assert arbiter.left("jogger") is True and arbiter.owner is None
    arbiter.claim("pointer", runs=False)               # a plain target: the head goes there and stays
    assert arbiter.left("pointer") is False


# ------------------------------------------------------------------ on a served head
@pytest.fixture
def served():
    with SimBus() as sim:
        bus = dataclasses.replace(DEFAULT_HEAD.bus, port=str(sim.port_path), watchdog_ms=0,
                                  max_consecutive_failures=100)
        service = HeadService(dataclasses.replace(DEFAULT_HEAD, bus=bus))
        events: list[tuple[str, dict]] = []
        service.subscribe_events(lambda name, fields: events.append((name, fields)))
        service.start()
        try:
            yield service, sim, events
        finally:
            service.close(raise_errors=False)


def servo_deg(sim, servo_id):
    return (sim.servo(servo_id).read_register("Present Position") - CENTRE_TICKS) / TICKS_PER_DEG


def wait_until(condition, what):
    waiting.wait_for(condition, what, PATIENT_S)


def at_rest(sim) -> bool:
    before = servo_deg(sim, 1), servo_deg(sim, 2)
    time.sleep(0.2)
    return abs(servo_deg(sim, 1) - before[0]) < 0.05 and abs(servo_deg(sim, 2) - before[1]) < 0.05


def move_request(pan_deg, tilt_deg, **options):
    target = make_target(pan_deg, tilt_deg)
    return MoveRequest(move_planner(DEFAULT_HEAD, target, move_motion(DEFAULT_HEAD, speed_dps=20)), **options)


def run_in_thread(service, client, request):
    outcome: dict = {}

    def work():
        try:
            outcome["result"] = service.run_plan(client, request)
        except BaseException as err:   # handed to the test
            outcome["error"] = err
    thread = threading.Thread(target=work)
    thread.start()
    return thread, outcome


@pytest.mark.slow
def test_a_planned_move_runs_in_the_live_session_and_arrives(served):
    service, sim, events = served
    result = service.run_plan("a", move_request(15.0, -5.0))
    assert abs(servo_deg(sim, 1) - 15.0) < 0.5 and abs(servo_deg(sim, 2) + 5.0) < 0.5   # the emulator's word
    assert result.final.mode == "hold" and ("arrived", {"pan": result.final.pan_deg,
                                                        "tilt": result.final.tilt_deg}) in events
    assert ("ended", {"kind": "move", "name": "", "outcome": "arrived"}) in events


@pytest.mark.slow
def test_stop_from_anyone_ends_an_exclusive_move_that_refuses_every_other_command(served):
    service, sim, events = served
    thread, outcome = run_in_thread(service, "web", move_request(80.0, 0.0, exclusive="move is running"))
    wait_until(lambda: service.state().move is not None and abs(servo_deg(sim, 1)) > 3, "the move under way")
    with pytest.raises(Busy, match="move is running"):
        service.command("other", parse_command({"pan": -30, "tilt": 0}))
    assert service.stop() == "move"
    thread.join(PATIENT_S)
    assert isinstance(outcome.get("error"), MotionError) and "superseded by a stop command" in str(outcome["error"])
    wait_until(lambda: at_rest(sim), "the head to rest")
    assert 3 < servo_deg(sim, 1) < 79                  # stopped short of the target: braked, not finished
    assert service.state().owner is None and service.state().move is None
    service.command("other", parse_command({"pan": 0, "tilt": 0}))   # no longer busy


@pytest.mark.slow
def test_a_later_command_supersedes_a_planned_move(served):
    service, sim, events = served
    thread, outcome = run_in_thread(service, "a", move_request(60.0, 0.0))
    wait_until(lambda: service.state().move is not None and abs(servo_deg(sim, 1)) > 2, "the move under way")
    service.command("b", parse_command({"pan": -10, "tilt": 5}))
    thread.join(PATIENT_S)
    assert "superseded by a later command" in str(outcome.get("error"))
    assert ("ended", {"kind": "move", "name": "", "outcome": str(outcome["error"])}) in events
    wait_until(lambda: abs(servo_deg(sim, 1) + 10) < 0.5 and abs(servo_deg(sim, 2) - 5) < 0.5, "b's target")
    assert service.state().owner == "b" and ("owner", {"client": "b", "number": service.arbiter.number}) in events


@pytest.mark.slow
def test_the_dead_man_brings_a_jog_to_rest_and_holds_a_plain_target(served):
    service, sim, events = served
    service.command("jogger", parse_command({"jog": {"pan": 30}, "timeout": 30}))
    wait_until(lambda: service.state().live.pan_dps > 20, "the jog")
    assert service.client_left("bystander", "not it") is None          # not the owner: it jogs on
    why = service.client_left("jogger", lambda state: f"left in {state.mode} mode")
    assert why == "left in jog mode" and service.state().deadman == why and ("deadman", {"why": why}) in events
    wait_until(lambda: at_rest(sim), "the jog to stop")
    service.command("pointer", parse_command({"pan": -20, "tilt": 10}))
    assert service.client_left("pointer", "not this") is None           # a plain target is held
    wait_until(lambda: abs(servo_deg(sim, 1) + 20) < 0.5 and abs(servo_deg(sim, 2) - 10) < 0.5, "the target")
    assert service.state().deadman is None                             # cleared by the next command


@pytest.mark.slow
def test_a_fault_that_ends_the_session_is_an_event_naming_the_servo(served):
    service, sim, events = served
    service.command("a", parse_command({"jog": {"tilt": 10}, "timeout": 5}))
    wait_until(lambda: service.state().live.tilt_dps > 5, "the jog")
    sim.servo(1).inject_hardware_error("overheat")
    wait_until(lambda: not service.running, "the fault to end the session")
    service.collect()
    faults = [fields for name, fields in events if name == "fault"]
    assert len(faults) == 1 and faults[0]["servo_id"] == 1 and faults[0]["kind"] == "ServoHardwareError"
    assert faults[0]["error"].startswith("servo 1 (pan): hardware error: ")
    state = service.state()
    assert state.live is None and str(state.fault) == faults[0]["error"] and state.faults[-1] == faults[0]["error"]
    wait_until(lambda: at_rest(sim), "the head at rest")


@pytest.mark.slow
def test_a_service_that_does_not_restart_refuses_commands_once_its_session_ended():
    with SimBus() as sim:
        bus = dataclasses.replace(DEFAULT_HEAD.bus, port=str(sim.port_path), watchdog_ms=0)
        service = HeadService(dataclasses.replace(DEFAULT_HEAD, bus=bus), restart=False)
        live = service.start()
        live.end()                                   # as a stop signal would end it
        wait_until(lambda: not service.running, "the session to end")
        with pytest.raises(MotionError, match="live session has ended"):
            service.command("a", parse_command({"pan": 5, "tilt": 0}))
        with pytest.raises(MotionError, match="decelerated to a stop"):
            service.close()                          # what ended it, raised once
        assert sim.servo(1).read_register("Goal Position") == CENTRE_TICKS   # nothing moved after it
