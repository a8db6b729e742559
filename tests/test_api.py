"""The public Python API (`pantilt.controller.Head` and friends) against the emulator: results
and read-back, status, one bus session for several moves, closing (exit policy, twice), errors as
exceptions, nothing printed, planning without a bus.

The emulator's own registers are the independent reference: what a servo says it holds, in raw
ticks (4096 per turn, 2048 at 0 deg), not what the API computed."""
from __future__ import annotations

import dataclasses
import os
import signal
import subprocess
import sys
import textwrap

import pytest

import pantilt.controller as api
from pantilt.controller import Head
from pantilt.controller.runtime import sim_factory
from pantilt.controller.settings.model import DEFAULT_HEAD
from pantilt.drivers.head_bus import HeadBus

CENTRE_TICKS = 2048
TICKS_PER_DEG = 4096 / 360
TICK_DEG = 1 / TICKS_PER_DEG


@pytest.fixture
def sim():
    """One emulator on virtual time behind port `sim` for the whole test (every Head.open)."""
    with sim_factory.virtual_sim(sim_factory.VirtualSim(shared=True)) as virtual:
        yield virtual.build(DEFAULT_HEAD)


def config_on(path, on_exit="hold"):
    """DEFAULT_HEAD on `path` with the slack a loaded machine needs (the emulator shares two busy
    cores; missed replies and an expired Bus Watchdog have their own tests)."""
    bus = dataclasses.replace(DEFAULT_HEAD.bus, port=path, watchdog_ms=0, max_consecutive_failures=100)
    return dataclasses.replace(DEFAULT_HEAD, bus=bus,
                               pan=dataclasses.replace(DEFAULT_HEAD.pan, on_exit=on_exit),
                               tilt=dataclasses.replace(DEFAULT_HEAD.tilt, on_exit=on_exit))


def servo_deg(sim, servo_id: int) -> float:
    return (sim.servo(servo_id).read_register("Present Position") - CENTRE_TICKS) / TICKS_PER_DEG


def count_calls(monkeypatch, cls, name):
    calls = []
    original = getattr(cls, name)

    def counted(self, *args, **kwargs):
        calls.append(name)
        return original(self, *args, **kwargs)

    monkeypatch.setattr(cls, name, counted)
    return calls


def test_move_to_arrives_where_the_servos_say_and_reports_it(sim):
    with Head.open(config_on("sim")) as head:
        result = head.move_to(pan_deg=20, tilt_deg=-10, speed_dps=90)
        assert abs(servo_deg(sim, 1) - 20) <= TICK_DEG and abs(servo_deg(sim, 2) + 10) <= TICK_DEG
        tolerance_deg = DEFAULT_HEAD.motion.settle_tolerance_deg
        assert result.final_reading.pan_deg == pytest.approx(servo_deg(sim, 1), abs=tolerance_deg)
        assert (result.plan.pan_deg[-1], result.plan.tilt_deg[-1]) == (20.0, -10.0)
        assert result.plan.pan_deg[0] == pytest.approx(0.0, abs=TICK_DEG)   # from the read-back start
        # 20 deg of boresight travel at up to 90 deg/s takes more than 0.22 s, and ramps add to it
        assert 20 / 90 < result.duration_s < result.plan.duration_s + 1.0
        assert result.stop_reason == "done" and result.settled and result.ticks_sent >= result.plan.n_samples - 1


def test_several_moves_share_one_bus_session_and_plan_from_the_last(sim, monkeypatch):
    opened = count_calls(monkeypatch, HeadBus, "__init__")   # one HeadBus: one port opened
    started = count_calls(monkeypatch, HeadBus, "start")
    with Head.open(config_on("sim")) as head:
        head.move_to(15, 5, speed_dps=120)
        second = head.look_at(1.0, 0.0, 0.0, speed_dps=120)    # straight ahead: pan 0, tilt 0
        third = head.home()
    assert opened == ["__init__"] and started == ["start"]
    assert second.plan.pan_deg[0] == pytest.approx(15, abs=DEFAULT_HEAD.motion.settle_tolerance_deg)
    assert (second.plan.pan_deg[-1], second.plan.tilt_deg[-1]) == pytest.approx((0.0, 0.0), abs=1e-9)
    assert third.plan.n_samples == 1                               # already home: nothing to do
    assert abs(servo_deg(sim, 1)) <= TICK_DEG and abs(servo_deg(sim, 2)) <= TICK_DEG


def test_status_reads_what_the_servos_hold(sim):
    with Head.open(config_on("sim")) as head:
        before = head.status()
        head.move_to(pan_deg=-30, tilt_deg=12, speed_dps=120)
        status = head.status()
    assert before.joints["pan"].torque_on is False               # status alone switched nothing on
    assert status.ok and status.problems == () and status.port == "sim"
    assert set(status.joints) == {"pan", "tilt"}
    pan, tilt = status.joints["pan"], status.joints["tilt"]
    assert (pan.servo_id, tilt.servo_id) == (DEFAULT_HEAD.pan.servo_id, DEFAULT_HEAD.tilt.servo_id)
    assert pan.angle_deg == pytest.approx(servo_deg(sim, 1), abs=TICK_DEG / 2)
    assert tilt.angle_deg == pytest.approx(servo_deg(sim, 2), abs=TICK_DEG / 2)
    assert pan.torque_on and tilt.torque_on
    assert pan.hardware_errors == ()


def test_closing_applies_the_exit_policy_once_and_twice_is_safe(sim, monkeypatch):
    applied = count_calls(monkeypatch, HeadBus, "apply_exit_policy")
    head = Head.open(config_on("sim", on_exit="torque_off"))
    head.move_to(10, 0, speed_dps=120)
    assert sim.servo(1).read_register("Torque Enable") == 1
    head.close()
    head.close()
    assert applied == ["apply_exit_policy"]
    assert sim.servo(1).read_register("Torque Enable") == 0 and sim.servo(2).read_register("Torque Enable") == 0
    assert abs(servo_deg(sim, 1) - 10) <= TICK_DEG                 # limp where it arrived
    with pytest.raises(api.UsageError, match="closed"):
        head.move_to(0, 0)


def test_hold_keeps_the_torque_on_after_close_and_a_with_block_closes(sim):
    with Head.open(config_on("sim", on_exit="hold")) as head:
        head.move_to(-5, 5, speed_dps=120)
    assert head.closed
    assert sim.servo(1).read_register("Torque Enable") == 1


def test_the_exit_policy_applies_when_a_with_block_raises(sim):
    with pytest.raises(RuntimeError, match="script bug"):
        with Head.open(config_on("sim", on_exit="torque_off")) as head:
            head.move_to(8, 0, speed_dps=120)
            raise RuntimeError("script bug")
    assert sim.servo(1).read_register("Torque Enable") == 0


def test_torque_only_is_left_as_switched(sim):
    with Head.open(config_on("sim", on_exit="torque_off")) as head:
        head.torque(True)
    assert sim.servo(1).read_register("Torque Enable") == 1       # as `pantilt torque on` leaves it
    with Head.open(config_on("sim")) as head:
        head.torque(False)
    assert sim.servo(1).read_register("Torque Enable") == 0


def test_errors_are_exceptions_of_the_tree_and_a_refusal_changes_nothing(sim):
    with Head.open(config_on("sim")) as head:
        with pytest.raises(api.TargetError, match="pan"):
            head.move_to(pan_deg=500, tilt_deg=0)
        with pytest.raises(api.UsageError, match="exactly one target"):
            head.move_to(pan_deg=10, tilt_deg=0, look_at=(1, 0, 0))
        with pytest.raises(api.UsageError, match="go together"):
            head.move_to(pan_deg=10)
        with pytest.raises(api.UsageError, match="speed_dps -1"):
            head.move_to(10, 0, speed_dps=-1)
        with pytest.raises(api.UsageError, match="speed_dps or duration_s"):
            head.move_to(10, 0, speed_dps=30, duration_s=2)
        with pytest.raises(api.UsageError, match="jerk_dps3 needs a finite accel_dps2"):
            head.move_to(10, 0, accel_dps2=float("inf"), jerk_dps3=100)
        with pytest.raises(api.UsageError, match="norm"):
            head.move_to(quat=(2, 0, 0, 0))
        assert sim.servo(1).read_register("Torque Enable") == 0       # nothing was written
        assert sim.servo(1).read_register("Goal Position") == CENTRE_TICKS


def test_a_port_that_is_not_there_is_a_bus_error(tmp_path):
    with Head.open(port=str(tmp_path / "ttyUSB9")) as head:
        with pytest.raises(api.BusError):
            head.status()
        with pytest.raises(api.BusError):
            head.move_to(10, 0)


def test_a_bad_config_or_sequence_is_a_usage_error(tmp_path):
    bad = tmp_path / "head.yaml"
    bad.write_text("motion:\n  speed_dps: -3\n", encoding="utf-8")
    with pytest.raises(api.ConfigError, match="head.yaml"):
        Head.open(str(bad))
    sequence = tmp_path / "s.yaml"
    sequence.write_text("steps:\n  - move: {pan: 10, tilt: 0}\n  - wiat: 1\n", encoding="utf-8")
    with Head.open() as head:
        with pytest.raises(api.SequenceError, match="s.yaml:3"):
            head.plan_sequence(str(sequence))


def test_nothing_is_printed(sim, tmp_path, capsys):
    sequence = tmp_path / "two.yaml"
    sequence.write_text("loop: forever\nsteps:\n  - move: {pan: 12, tilt: 4}\n    speed: 120\n"
                        "  - move: {pan: -6, tilt: 0}\n    speed: 120\n", encoding="utf-8")
    passes = []
    with Head.open(config_on("sim", on_exit="torque_off")) as head:
        head.plan_move(5, 5)
        head.move_to(5, 5, speed_dps=120, trace=str(tmp_path / "t.csv"))
        result = head.run(str(sequence), passes=2, on_pass_done=passes.append)
        head.status()
        with pytest.raises(api.TargetError):
            head.move_to(500, 0)
    assert capsys.readouterr() == ("", "")
    assert passes == [1]
    assert (result.plan.pan_deg[-1], result.plan.tilt_deg[-1]) == (-6.0, 0.0)
    assert abs(servo_deg(sim, 1) + 6) <= TICK_DEG


def test_plan_move_needs_no_bus(monkeypatch):
    monkeypatch.setattr(HeadBus, "open", lambda self: pytest.fail("a dry run opened the bus"))
    from pantilt.controller import JointTarget, load_config, plan_move

    head = load_config("config/pantilt.yaml")
    plan = plan_move(head, 0.0, 0.0, JointTarget(30.0, 10.0), speed_dps=45.0, accel_dps2=180.0, rate_hz=100.0)
    assert (plan.pan_deg[-1], plan.tilt_deg[-1]) == (30.0, 10.0)
    with Head.open(port="/dev/does-not-exist") as offline:
        same = offline.plan_move(30, 10, speed_dps=45, accel_dps2=180, rate_hz=100)
        timeline = offline.plan_sequence("config/sequences/patrol.yaml", from_pan_deg=10)
    assert same.duration_s == plan.duration_s
    assert timeline.plan.pan_deg[0] == 10 and timeline.n_moves == 3


@pytest.mark.slow      # over a second of CPU: `make test` runs it, `make test-fast` does not
def test_importing_the_package_is_cheap_and_planning_needs_no_driver():
    code = textwrap.dedent("""
        import sys
        import pantilt.controller
        heavy = [m for m in sys.modules if m.startswith(("numpy", "pantilt.drivers", "matplotlib"))]
        assert not heavy, heavy
        from pantilt.controller import plan_move, load_config, JointTarget
        head = load_config("config/pantilt.yaml")
        plan = plan_move(head, 0, 0, JointTarget(10, 0), speed_dps=30, accel_dps2=120, rate_hz=100)
        loaded = [m for m in sys.modules if m.startswith(("matplotlib", "pantilt.drivers.head_bus", "pantilt.sim"))]
        print(plan.n_samples, loaded)
    """)
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    samples, loaded = done.stdout.split(maxsplit=1)
    assert int(samples) > 1 and loaded.strip() == "[]"


def test_all_lists_names_that_exist_and_the_errors_are_the_tree():
    from pantilt.controller import errors

    for name in api.__all__:
        assert getattr(api, name) is not None
    for name in ("Head", "plan_move", "plan_sequence", "load_config", "load_sequence", "JointTarget",
                 "QuatTarget", "LookAtTarget", "Plan", "RunResult", "Status", "PantiltError", "UsageError",
                 "BusError", "ServoError", "MotionInterrupted"):
        assert name in api.__all__
    assert api.BusError is errors.BusError and issubclass(api.MotionInterrupted, api.PantiltError)
    with pytest.raises(AttributeError):
        api.no_such_name


def test_a_stop_signal_mid_move_raises_and_applies_the_exit_policy_at_once(sim):
    # Ctrl-C during a move of a head asked to take the signals: the head decelerates,
    # MotionInterrupted (not KeyboardInterrupt), and the exit policy is applied before the error
    # reaches the script, even one that catches it.
    def escaped(signum, _frame):
        raise AssertionError("the signal escaped the head")

    previous = signal.signal(signal.SIGINT, escaped)
    try:
        with Head.open(config_on("sim", on_exit="torque_off"), handle_signals=True) as head:
            with pytest.raises(api.MotionInterrupted) as info:
                head.move_to(90, 0, speed_dps=45, on_planned=lambda plan: os.kill(os.getpid(), signal.SIGINT))
            assert info.value.exit_code == 130
            assert sim.servo(1).read_register("Torque Enable") == 0        # already limp
            stopped_deg = servo_deg(sim, 1)
            assert 0 <= stopped_deg < 45                                   # stopped well short of 90
            again = head.move_to(5, 0, speed_dps=120)                       # the head is usable again
            assert again.plan.pan_deg[0] == pytest.approx(stopped_deg, abs=DEFAULT_HEAD.motion.settle_tolerance_deg)
            assert abs(servo_deg(sim, 1) - 5) <= TICK_DEG
    finally:
        signal.signal(signal.SIGINT, previous)


@pytest.mark.parametrize("flags, keywords", [
    (["--pan", "30", "--tilt", "10", "--speed", "45"], dict(pan_deg=30, tilt_deg=10, speed_dps=45)),
    (["--look-at", "1", "0.5", "0.3", "--accel", "inf"], dict(look_at=(1, 0.5, 0.3), accel_dps2=float("inf"))),
    (["--quat", "0.9239", "0", "-0.3827", "0", "--path", "joint", "--jerk", "900", "--rate", "50"],
     dict(quat=(0.9239, 0, -0.3827, 0), path="joint", jerk_dps3=900, rate_hz=50)),
    (["--pan", "-60", "--tilt", "20", "--duration", "2.5", "--from-pan", "40"],
     dict(pan_deg=-60, tilt_deg=20, duration_s=2.5, from_pan_deg=40)),
])
def test_the_command_line_plans_what_the_api_plans(tmp_path, capsys, flags, keywords):
    # `pantilt move-to --dry-run --trace` writes the planned samples; Head.plan_move must give the same
    from pantilt.controller.cli import app
    from pantilt.controller.runtime.trace import read_trace

    trace = tmp_path / "plan.csv"
    assert app.main(["move-to", "--dry-run", "--trace", str(trace), *flags]) == 0
    columns, _ = read_trace(str(trace))
    with Head.open() as head:
        plan = head.plan_move(**keywords)
    assert columns["pan_cmd"].size == plan.n_samples
    assert columns["pan_cmd"] == pytest.approx(plan.pan_deg, abs=1e-6)
    assert columns["tilt_cmd"] == pytest.approx(plan.tilt_deg, abs=1e-6)
    capsys.readouterr()


def test_run_takes_a_packaged_sequence_by_name(sim):
    with Head.open(config_on("sim")) as head:
        timeline = head.plan_sequence("patrol")          # by name, as `pantilt run patrol`
        assert timeline.duration_s > 0
        with pytest.raises(api.UsageError, match="nor a packaged sequence of that name"):
            head.run("no-such-sequence")
