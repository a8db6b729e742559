"""Issue 22 (hard-a): the API's trace checks, the one duration cap, memory of long paths, paths that
graze a pole or go the other way round pan, and the planner/CLI "Low" items. Dry runs and the
embedded emulator only; no timed assertions."""
import math
import os
import shutil
import tracemalloc

import numpy as np
import pytest

from pantilt.controller.cli.app import main as _main
from pantilt.controller.cli.commands import common
from pantilt.controller.errors import InputValueError, PantiltError, TargetError, UsageError
from pantilt.controller.motion.plan import hold_plan
from pantilt.controller.motion.planner import plan_move
from pantilt.controller.motion.targets import JointTarget
from pantilt.controller.motion.through import MAX_WAYPOINTS, plan_through
from pantilt.controller.runtime import output_paths
from pantilt.controller.runtime.head import Head
from pantilt.controller.settings.model import DEFAULT_HEAD, MAX_DURATION_S, HeadConfig, JointConfig

CONFIG = os.path.join(os.path.dirname(__file__), "..", "config", "pantilt.yaml")
SEQUENCE = "name: t\nsteps:\n  - move: {pan: 5, tilt: 0}\n"
MOTION = dict(speed_dps=45.0, accel_dps2=180.0, rate_hz=100.0)


def main(argv) -> int:
    """The CLI in this process: its exit code (argparse's refusals exit)."""
    try:
        return _main(argv)
    except SystemExit as done:
        return int(done.code)


@pytest.fixture
def files(tmp_path):
    config = tmp_path / "head.yaml"
    shutil.copy(CONFIG, config)
    sequence = tmp_path / "seq.yaml"
    sequence.write_text(SEQUENCE)
    return config, sequence


# ------------------------------------------------------------------ item 1: the API's trace checks
def test_the_api_refuses_a_trace_over_its_inputs_as_the_cli_does(files, capsys):
    config, sequence = files
    before = config.read_bytes(), sequence.read_bytes()
    with Head.open(str(config), port="sim") as head:
        with pytest.raises(UsageError, match=r"^trace .*head\.yaml is the configuration file; refusing to overwrite"):
            head.move_to(10, 0, trace=str(config))
        with pytest.raises(UsageError, match=r"^trace .*seq\.yaml is the sequence file; refusing to overwrite it$"):
            head.run(str(sequence), trace=str(sequence))
        with pytest.raises(UsageError, match=r"^trace .*head\.yaml is the configuration file"):
            head.run(str(sequence), trace=config)          # an os.PathLike too
        with pytest.raises(UsageError, match=r"^trace /dev/null: is a device, not a file"):
            head.move_to(10, 0, trace="/dev/null")
        with pytest.raises(UsageError, match=r"^trace .*head\.yaml is the configuration file"):
            head.home(trace=str(config))
        assert head.last_heard_deg() == (None, None)       # refused before the bus opened: nothing moved
    assert (config.read_bytes(), sequence.read_bytes()) == before
    # the CLI's words, from the same function
    assert common.check_output_paths is output_paths.check_output_paths
    argv = ["move-to", "--config", str(config), "--sim", "--pan", "10", "--tilt", "0", "--trace", str(config)]
    assert main(argv) == 2
    assert f"--trace {config} is the configuration file; refusing to overwrite it" in capsys.readouterr().err
    assert config.read_bytes() == before[0]


def test_a_rotated_trace_on_an_input_is_refused_too(files):
    config, _ = files
    link = config.parent / "trace.csv.1"
    os.symlink(config, link)
    with Head.open(str(config), port="sim") as head:
        with pytest.raises(UsageError, match=r"^trace \(rotated\) .*trace\.csv\.1 is the configuration file"):
            head.move_to(10, 0, trace=str(config.parent / "trace.csv"), trace_max_bytes=100_000)
    assert not (config.parent / "trace.csv").exists()


# ------------------------------------------------------------------ item 5: one duration cap
def _peak_bytes(call):
    tracemalloc.start()
    try:
        try:
            result = call()
        except Exception as err:   # noqa: BLE001 - returned for the caller's assertions
            result = err
        return result, tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def test_every_duration_is_capped_at_four_hours_before_anything_is_allocated():
    assert MAX_DURATION_S == 4 * 3600.0
    far = JointTarget(10.0, 60.0)
    cases = {
        "plan_move duration": lambda: plan_move(DEFAULT_HEAD, 0.0, 0.0, far, **MOTION | {"duration_s": 1e9}),
        "through duration": lambda: plan_through(DEFAULT_HEAD, 0.0, 0.0, [JointTarget(30.0, 20.0), far],
                                                 **MOTION | {"duration_s": 1e6}),
        "hold": lambda: hold_plan(DEFAULT_HEAD, 0.0, 0.0, 1e9, 100.0),
        # 60 swings of ~120 deg of tilt at 0.1 deg/s: ~70,000 s timed by speed, no duration given
        "slow through": lambda: plan_through(DEFAULT_HEAD, 0.0, 0.0,
                                             [JointTarget(-150.0 + 5.0 * k, 60.0 * (-1) ** k) for k in range(60)],
                                             speed_dps=0.1, accel_dps2=180.0, rate_hz=1000.0),
        "slow move": lambda: plan_move(DEFAULT_HEAD, -179.0, 0.0, JointTarget(179.0, 0.0), speed_dps=0.01,
                                       accel_dps2=180.0, rate_hz=1000.0, path_kind="joint"),
    }
    for name, call in cases.items():
        error, peak = _peak_bytes(call)
        assert isinstance(error, InputValueError), (name, error)
        assert "14400 s" in str(error), (name, str(error))
        assert peak < 20e6, (name, peak)       # refused before the samples (GB) were allocated
    with Head.open() as head:
        with pytest.raises(UsageError, match=r"^duration_s 1e\+09: must be more than 0 and at most 14400 s$"):
            head.plan_move(10, 60, duration_s=1e9)


def test_samples_of_one_plan_are_capped_at_a_high_control_rate():
    """4 h is 14.4 M samples at 1000 Hz (1.4 GB RSS for a plain move): refused before allocating;
    a sequence pass at that rate gets the same budget, at its step."""
    far = JointTarget(10.0, 60.0)
    error, peak = _peak_bytes(lambda: plan_move(DEFAULT_HEAD, 0.0, 0.0, far, speed_dps=None, accel_dps2=180.0,
                                                rate_hz=1000.0, duration_s=3601.0))
    assert isinstance(error, InputValueError) and peak < 20e6
    assert str(error) == ("the move would take 3601 s at 1000 Hz: 3,601,001 samples, more than 3,600,001 in one "
                          "plan: lower the control rate or split it")
    error, peak = _peak_bytes(lambda: hold_plan(DEFAULT_HEAD, 0.0, 0.0, 7200.0, 1000.0))
    assert isinstance(error, InputValueError) and "samples" in str(error) and peak < 20e6


@pytest.mark.slow      # over a second of CPU: `make test` runs it, `make test-fast` does not
def test_a_sequence_pass_at_a_high_rate_is_refused_at_the_step_that_overflows_it(tmp_path, capsys):
    path = tmp_path / "long.yaml"
    path.write_text("name: l\nrate: 1000\nsteps:\n  - wait: 3000\n  - move: {pan: 5, tilt: 0}\n  - wait: 700\n")
    assert main(["run", str(path), "--dry-run"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"{path}:6" in err and "lower the rate" in err


def test_the_cli_refuses_a_long_duration_in_one_line(capsys):
    code = main(["move-to", "--dry-run", "--through", "30,20", "--pan", "10", "--tilt", "60", "--duration", "1e6"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1
    assert "argument --duration: expected at most 14400 s, got '1e6'" in err


@pytest.mark.slow      # over a second of CPU: `make test` runs it, `make test-fast` does not
def test_a_long_path_through_waypoints_does_not_hold_its_samples_many_times_over():
    """1 h at 100 Hz: 360,001 samples. The plan's own arrays are ~23 MB; evaluating the curve at
    all samples at once took ~10 times that in temporaries (1.5 GB for 4 h)."""
    waypoints = [JointTarget(30.0, 20.0), JointTarget(10.0, 60.0)]
    plan, peak = _peak_bytes(lambda: plan_through(DEFAULT_HEAD, 0.0, 0.0, waypoints,
                                                  **MOTION | {"duration_s": 3600.0}))
    own = sum(a.nbytes for a in (plan.t_s, plan.quat_wxyz, plan.pan_deg, plan.tilt_deg, plan.slowed))
    assert plan.n_samples == 360_001
    assert peak < 5.0 * own, (peak, own)


@pytest.mark.slow
def test_a_remote_move_with_a_huge_duration_gets_its_refusal_back():
    pytest.importorskip("zenoh")
    from test_zenoh_local import Served

    from pantilt.controller.network.remote import open_remote_head

    served = Served("cap")
    served.server.start()
    try:
        with open_remote_head("cap", connect=[served.endpoint]) as head:
            with pytest.raises(PantiltError, match="duration_s 1e\\+09: must be more than 0 and at most 14400 s"):
                head.move_to(10, 0, duration_s=1e9)
            assert head.state()["pan"] == pytest.approx(0.0, abs=0.5)   # nothing moved
    finally:
        served.server.close()


# ------------------------------------------------------------------ item 13: grazing a pole
def test_a_path_grazing_the_zenith_is_refused_with_advice_and_the_advice_works():
    grazing = [JointTarget(0.0, 89.5), JointTarget(179.0, 89.5), JointTarget(179.0, 0.0)]
    with pytest.raises(TargetError) as refused:
        plan_through(DEFAULT_HEAD, 0.0, 0.0, grazing, **MOTION)
    text = str(refused.value)
    assert text.startswith("the path between waypoint 1 and waypoint 2 passes 0.00")
    assert "from the zenith" in text and "within 0.5 deg" in text
    assert "put a waypoint on the zenith (tilt 90)" in text
    pan_rate = float(text.split("pan ")[-1].split(" deg/s")[0])
    assert pan_rate > 10 * 180.0                  # the swing the head would have needed
    # the nadir, a sequence and a fixed duration are refused the same way
    nadir = [JointTarget(0.0, -89.9), JointTarget(179.0, -89.9), JointTarget(179.0, 0.0)]
    with pytest.raises(TargetError, match="from the nadir .*put a waypoint on the nadir"):
        plan_through(DEFAULT_HEAD, 0.0, 0.0, nadir, **MOTION | {"duration_s": 20.0})
    # the advice: a waypoint on the zenith; pan then turns in place there, at the move's speed
    on_pole = grazing[:1] + [JointTarget(0.0, 90.0)] + grazing[1:]
    plan = plan_through(DEFAULT_HEAD, 0.0, 0.0, on_pole, **MOTION)
    up = np.abs(plan.tilt_deg - 90.0) < 1e-9
    pan_speed = np.abs(np.diff(plan.pan_deg)) * plan.rate_hz
    assert np.ptp(plan.pan_deg[up]) > 170.0
    assert pan_speed[up[1:] & up[:-1]].max() <= 45.0 * (1 + 1e-6)


def test_a_sequence_grazing_a_pole_is_refused_at_its_step(tmp_path, capsys):
    path = tmp_path / "graze.yaml"
    path.write_text("name: g\nsteps:\n"
                    "  - through: [{pan: 0, tilt: 89.5}, {pan: 179, tilt: 89.5}, {pan: 179, tilt: 0}]\n")
    assert main(["run", str(path), "--dry-run"]) == 2
    err = capsys.readouterr().err
    assert f"{path}:3" in err and "from the zenith" in err and err.count("\n") == 1


def test_a_path_passing_near_but_not_grazing_the_zenith_still_runs_within_the_limits():
    waypoints = [JointTarget(0.0, 80.0), JointTarget(170.0, 85.0), JointTarget(179.0, 30.0)]
    plan = plan_through(DEFAULT_HEAD, 0.0, 0.0, waypoints, **MOTION)
    assert plan.tilt_deg.max() > 89.0
    assert plan.peak_pan_speed_dps <= DEFAULT_HEAD.pan.max_velocity_dps * (1 + 1e-9)


# ------------------------------------------------------------------ item 14: the user's values
def test_a_waypoint_reached_the_other_way_round_is_named_in_the_users_values():
    waypoints = [JointTarget(179.9, 10.0), JointTarget(170.0, 20.0), JointTarget(165.0, 10.0), JointTarget(160.0, 0.0)]
    with pytest.raises(TargetError) as refused:
        plan_through(DEFAULT_HEAD, 0.0, 0.0, waypoints, **MOTION)
    text = str(refused.value)
    assert text.startswith("the path between the start and waypoint 1 would leave the joint limits")
    assert "waypoint 1 (pan 179.9 deg, tilt 10 deg as asked)" in text
    assert "-200" not in text and "waypoint 3" not in text
    assert "e.g. pan 89.95 deg, tilt 5 deg" in text
    # on a head whose pan goes past 180 the same curve is in range but still the other way round;
    # the suggested waypoint leads it the asked way: every waypoint then at its asked angles
    wide = HeadConfig(pan=JointConfig("pan", 1, min_deg=-270.0, max_deg=270.0, max_velocity_dps=180.0,
                                      max_accel_dps2=720.0), tilt=DEFAULT_HEAD.tilt)
    with pytest.raises(TargetError, match=r"^the path between the start and waypoint 1: the curve goes the other "
                                          r"way round pan to waypoint 1 \(pan 179.9 deg, tilt 10 deg as asked\)"):
        plan_through(wide, 0.0, 0.0, waypoints, **MOTION)
    plan = plan_through(wide, 0.0, 0.0, [JointTarget(89.95, 5.0)] + waypoints, **MOTION)
    for asked, passed in zip(waypoints, plan.waypoints[1:]):
        assert (passed.pan_deg, passed.tilt_deg) == pytest.approx((asked.pan_deg, asked.tilt_deg), abs=1e-6)


def test_nearly_opposite_waypoints_name_the_pair_and_the_asked_pan():
    # (0, 10) and (180, -10) are opposite directions: the curve reaches pan 180 as -180
    waypoints = [JointTarget(0.0, 10.0), JointTarget(180.0, -10.0), JointTarget(170.0, 0.0)]
    with pytest.raises(TargetError) as refused:
        plan_through(DEFAULT_HEAD, 0.0, 0.0, waypoints, **MOTION)
    text = str(refused.value)
    assert text.startswith("the path between waypoint 1 and waypoint 2")
    assert "(pan 180 deg, tilt -10 deg as asked)" in text and "360.0" not in text and "-190" not in text


# ------------------------------------------------------------------ the Low items
def test_home_refuses_a_speed_above_the_limits_as_move_to_does(capsys):
    assert main(["home", "--sim", "--speed", "1e9"]) == 2
    err = capsys.readouterr()
    assert "--speed 1e+09 deg/s is above the pan joint's max_velocity_dps 180" in err.err
    assert "simulated" not in err.out            # refused before anything ran
    with Head.open() as head:
        with pytest.raises(UsageError, match="speed_dps 1e\\+09 deg/s is above the pan joint's max_velocity_dps"):
            head.home(speed_dps=1e9)
        assert head.last_heard_deg() == (None, None)


@pytest.mark.parametrize("argv, flag", [(["--tilt", "0", "--pan", "1_0"], "--pan"),
                                        (["--pan", "1", "--tilt", "0", "--speed", "4_5"], "--speed"),
                                        (["--pan", "1", "--tilt", "0", "--through", "1_0,5"], "--through")])
def test_a_number_with_an_underscore_is_refused_naming_the_flag(argv, flag, capsys):
    assert main(["move-to", "--dry-run", *argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"argument {flag}: expected" in err and argv[-1].split(",")[0] in err


def test_the_waypoint_cap_counts_what_the_user_gave_and_is_in_the_help(capsys):
    many = [JointTarget(10.0 * math.sin(k), 10.0 * math.cos(k)) for k in range(MAX_WAYPOINTS + 1)]
    with pytest.raises(InputValueError, match=f"^{MAX_WAYPOINTS + 1} waypoints to pass on the way to the end; "
                                              f"at most {MAX_WAYPOINTS} in one path$"):
        plan_through(DEFAULT_HEAD, 0.0, 0.0, many + [JointTarget(0.0, 0.0)], **MOTION)
    assert main(["move-to", "--help"]) == 0
    help_text = " ".join(capsys.readouterr().out.split())
    assert f"at most {MAX_WAYPOINTS} waypoints" in help_text
    # --through is named among the flags --remote does not take, and refused with it
    assert "local only, not with --remote: --through" in help_text
    assert main(["move-to", "--remote", "x", "--through", "1,1", "--pan", "1", "--tilt", "1"]) == 2
    assert "--through does not go with --remote" in capsys.readouterr().err


def test_wait_settled_refuses_a_timeout_that_is_not_a_finite_number():
    with Head.open() as head:
        with head.follow() as live:
            for bad in (math.nan, math.inf, -1.0, "1"):
                with pytest.raises(UsageError, match="timeout_s: expected a finite number of seconds >= 0"):
                    live.wait_settled(bad)
            assert live.wait_settled(30.0)


def test_reboot_of_an_unconfigured_id_on_protocol_1_says_what_is_known(capsys):
    ax = os.path.join(os.path.dirname(__file__), "..", "config", "ax12_head.yaml")
    assert main(["reboot", "9", "--config", ax]) == 2
    err = capsys.readouterr().err
    assert "servo 9 is not in the configuration; this bus speaks Dynamixel Protocol 1.0" in err
    assert "servo 9 speaks" not in err
    assert main(["reboot", "1", "--config", ax]) == 2
    assert "servo 1 (pan) speaks Dynamixel Protocol 1.0" in capsys.readouterr().err

