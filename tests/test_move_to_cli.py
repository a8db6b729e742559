"""`pantilt move-to --dry-run`: summary, trace file, one-line errors with exit code 2."""
import math
import subprocess
import sys

import numpy as np
import pytest

from pantilt.controller.cli.app import main
from pantilt.controller.geometry import kinematics as kin
from pantilt.controller.geometry import quaternion as quat
from pantilt.controller.runtime.trace import read_trace


def test_dry_run_summary_mentions_duration_path_and_peaks(capsys):
    assert main(["move-to", "--pan", "90", "--tilt", "0", "--dry-run", "--speed", "45", "--accel", "180",
                 "--rate", "100"]) == 0
    out = capsys.readouterr().out
    # 90 deg at 45 deg/s with 180 deg/s^2 ramps: 2.25 s
    assert "2.250 s" in out and "90.00 deg" in out and "pan 45.0 deg/s" in out and "Not slowed" in out
    assert len(out.strip().splitlines()) == 1


def test_dry_run_trace_has_one_row_per_tick(tmp_path, capsys):
    trace = tmp_path / "move.csv"
    assert main(["move-to", "--look-at", "1", "1", "1", "--dry-run", "--from-pan", "-30", "--from-tilt", "5",
                 "--rate", "50", "--trace", str(trace)]) == 0
    data, comments = read_trace(str(trace))
    assert list(data) == ["t", "qw", "qx", "qy", "qz", "pan_cmd", "tilt_cmd"]
    np.testing.assert_allclose(np.diff(data["t"]), 0.02, atol=1e-6)
    assert data["pan_cmd"][0] == pytest.approx(-30.0) and data["tilt_cmd"][0] == pytest.approx(5.0)
    # the last commanded pose points at the point (trace rounded to 1e-6 deg)
    np.testing.assert_allclose(kin.boresight(data["pan_cmd"][-1], data["tilt_cmd"][-1]), np.ones(3) / math.sqrt(3),
                               atol=1e-6)
    quats = np.stack([data[k] for k in ("qw", "qx", "qy", "qz")], axis=1)
    np.testing.assert_allclose(np.linalg.norm(quats, axis=1), 1.0, atol=1e-5)
    assert comments and "dry run" in comments[-1]


def test_quat_target_reports_dropped_roll(capsys):
    # 90 deg roll about the boresight of the home pose: nothing to do but drop the roll
    half = math.sqrt(0.5)
    assert main(["move-to", "--quat", str(half), str(half), "0", "0", "--dry-run"]) == 0
    assert "Dropped 90.0 deg of roll" in capsys.readouterr().out


def test_over_the_zenith_summary_says_where_it_slowed(capsys):
    assert main(["move-to", "--pan", "180", "--tilt", "45", "--from-tilt", "45", "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert "Slowed" in out and "between t =" in out


def test_quat_within_the_sequence_files_norm_tolerance_is_normalised(capsys):
    # 4-digit hand-typed quaternions (norm 1 +- 0.01) are fine, as in sequence files
    assert main(["move-to", "--quat", "0.9239", "0", "-0.3827", "0", "--dry-run"]) == 0   # tilt 45
    assert "tilt 45.00 deg" in capsys.readouterr().out


def test_dry_run_on_a_head_whose_limits_exclude_zero_starts_from_the_flags(tmp_path, capsys):
    head = tmp_path / "head.yaml"
    head.write_text("joints:\n  pan:\n    min_deg: 5\n    max_deg: 90\n")
    assert main(["move-to", "--pan", "20", "--tilt", "0", "--dry-run", "--config", str(head),
                 "--from-pan", "10"]) == 0
    assert "Move from pan 10.00 deg" in capsys.readouterr().out


def test_accel_inf_is_accepted(capsys):
    assert main(["move-to", "--pan", "10", "--tilt", "0", "--accel", "inf", "--dry-run"]) == 0
    assert "accel inf" in capsys.readouterr().out


def test_path_joint_dry_run_says_joint_space_line_and_keeps_the_row_tilt(tmp_path, capsys):
    trace = tmp_path / "row.csv"
    assert main(["move-to", "--dry-run", "--from-pan", "60", "--from-tilt", "30", "--pan", "-60", "--tilt", "30",
                 "--speed", "20", "--accel", "80", "--path", "joint", "--trace", str(trace)]) == 0
    out = capsys.readouterr().out
    # 120 deg of pan at 20 deg/s with 80 deg/s^2 ramps: 6.25 s; the speed is pan's, the faster joint's
    assert "6.250 s" in out and "the faster joint at up to 20 deg/s" in out and "Joint-space line" in out
    assert "pan 20.0 deg/s, tilt 0.0 deg/s" in out and len(out.strip().splitlines()) == 1
    data, _ = read_trace(str(trace))
    assert np.all(data["tilt_cmd"] == 30.0)
    # the q columns are each sample's orientation: their boresight is the commanded one
    quats = np.stack([data[k] for k in ("qw", "qx", "qy", "qz")], axis=1)
    np.testing.assert_allclose(quat.boresight_of(quats / np.linalg.norm(quats, axis=1)[:, None]),
                               kin.boresight(data["pan_cmd"], data["tilt_cmd"]), atol=1e-5)


def test_path_joint_moves_the_emulated_head_along_the_joint_line(tmp_path, capsys):
    trace = tmp_path / "bus.csv"
    assert main(["move-to", "--sim", "--pan", "8", "--tilt", "-4", "--speed", "60", "--path", "joint",
                 "--trace", str(trace)]) == 0
    assert "Joint-space line" in capsys.readouterr().out
    data, _ = read_trace(str(trace))
    pan, tilt = data["pan_cmd"], data["tilt_cmd"]
    (p0, t0), (p1, t1) = (pan[0], tilt[0]), (pan[-1], tilt[-1])
    assert (p1, t1) == pytest.approx((8.0, -4.0), abs=1e-6)
    np.testing.assert_allclose((pan - p0) * (t1 - t0), (tilt - t0) * (p1 - p0), atol=1e-4)
    assert np.abs(data["pan_meas"][-1] - 8.0) < 0.5 and np.abs(data["tilt_meas"][-1] + 4.0) < 0.5


def test_default_path_is_the_great_circle(capsys):
    assert main(["move-to", "--dry-run", "--from-pan", "60", "--from-tilt", "30", "--pan", "-60", "--tilt", "30",
                 "--speed", "20", "--accel", "80"]) == 0
    out = capsys.readouterr().out
    assert "at up to 20 deg/s" in out and "joint" not in out.lower().replace("peak joint speeds", "")


@pytest.mark.parametrize("argv, message", [
    (["--quat", "0", "0", "0", "0"], "quaternion must not be zero"),
    (["--pan", "0", "--tilt", "95"], "tilt 95.0 deg is above the tilt limit 90.0 deg"),
    (["--pan", "10", "--tilt", "0", "--speed", "-3"], "argument --speed"),
    (["--pan", "nan", "--tilt", "0"], "argument --pan"),
    (["--pan", "10"], "--pan and --tilt go together"),
    (["--pan", "10", "--tilt", "0", "--look-at", "1", "0", "0"], "exactly one target"),
    ([], "exactly one target"),
    (["--look-at", "0", "0", "0"], "origin"),
    (["--pan", "10", "--tilt", "0", "--accel", "inf", "--jerk", "100"], "--jerk needs a finite --accel"),
    (["--pan", "10", "--tilt", "0", "--path", "straight"], "argument --path: invalid choice: 'straight'"),
])
def test_bad_values_exit_2_with_one_line(capsys, argv, message):
    assert exit_code(["move-to", *argv, "--dry-run"]) == 2
    err = capsys.readouterr().err
    assert message in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err


def exit_code(argv):
    """main()'s return value, or the code of the SystemExit argparse raises for a bad flag."""
    try:
        return main(argv)
    except SystemExit as exit_:
        return exit_.code


@pytest.mark.slow
@pytest.mark.contract
def test_console_script_exit_code_and_stderr():
    result = subprocess.run([sys.executable, "-m", "pantilt.controller", "move-to", "--pan", "200", "--tilt", "0",
                             "--dry-run"], capture_output=True, text=True, timeout=60)
    assert result.returncode == 2
    assert "pan 200.0 deg is above the pan limit 180.0 deg" in result.stderr
    assert "Traceback" not in result.stderr


def test_from_pose_without_dry_run_is_refused(capsys):
    assert exit_code(["move-to", "--pan", "10", "--tilt", "0", "--from-pan", "5"]) == 2
    assert "only go with --dry-run" in capsys.readouterr().err


def test_a_bus_that_cannot_be_opened_leaves_a_trace_saying_why(tmp_path, capsys):
    trace = tmp_path / "move.csv"
    missing_port = str(tmp_path / "ttyUSB9")
    assert main(["move-to", "--pan", "10", "--tilt", "0", "--port", missing_port, "--trace", str(trace)]) == 1
    assert "no such device" in capsys.readouterr().err
    data, comments = read_trace(str(trace))
    assert len(data["t"]) == 0
    assert comments[-1].startswith("stop: fault: cannot open port") and "ticks_sent=0" in comments[-1]


def test_accel_inf_flag_overrides_a_configured_jerk(tmp_path, capsys):
    config = tmp_path / "head.yaml"
    config.write_text("motion:\n  jerk_dps3: 2000\n")
    assert main(["move-to", "--dry-run", "--config", str(config), "--pan", "45", "--tilt", "0",
                 "--speed", "45", "--accel", "inf"]) == 0
    out = capsys.readouterr().out
    assert "1.000 s" in out and "(accel inf)" in out      # 45 deg at 45 deg/s, no ramps, no jerk
    assert main(["move-to", "--dry-run", "--config", str(config), "--pan", "45", "--tilt", "0",
                 "--accel", "inf", "--jerk", "100"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--jerk needs a finite --accel" in err[0]
