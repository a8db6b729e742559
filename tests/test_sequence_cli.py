"""`pantilt run`: dry runs, traces, one-line errors before anything moves, runs on the emulator,
Ctrl-C in the middle of a sequence."""
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from cli_run import interrupt_when, run_in_process

from pantilt.controller.cli import app as cli
from pantilt.controller.runtime.trace import read_trace, trace_columns

SEQUENCES = Path(__file__).resolve().parent.parent / "config" / "sequences"

# Hand-computed: 60/30 (approach cap 30 deg/s of the packaged config) + 90/45 + 1.5 + 45/45 = 6.5 s
SIMPLE = """\
speed: 45
accel: .inf
steps:
  - move: {pan: 60, tilt: 0}
  - move: {pan: -30, tilt: 0}
    name: swing back
  - wait: 1.5
  - move: {by: {pan: 45}}
"""


def write(tmp_path, text, name="seq.yaml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return str(path)


def run_cli(*args):
    """`pantilt run ARGS` in this process (`main(argv)`, output captured)."""
    return run_in_process("run", *args)


def test_dry_run_prints_the_plan_and_writes_the_trace(tmp_path, capsys):
    seq = write(tmp_path, SIMPLE)
    trace = tmp_path / "plan.csv"
    assert cli.main(["run", seq, "--dry-run", "--trace", str(trace)]) == 0
    out = capsys.readouterr().out
    assert "4 steps (3 moves, 1 waits), total 6.50 s at 100 Hz" in out
    assert "peak joint speeds: pan 45.0 deg/s, tilt 0.0 deg/s" in out
    assert "swing back" in out
    columns, comments = read_trace(str(trace))
    assert tuple(columns) == trace_columns(with_step=True)
    assert len(columns["t"]) == 651 and columns["t"][-1] == pytest.approx(6.5)
    assert columns["pan_cmd"][-1] == pytest.approx(15.0) and columns["pan_cmd"][200] == pytest.approx(60.0)
    assert set(np.unique(columns["step"])) == {0, 1, 2, 3}
    assert comments and comments[-1].startswith("dry run")


def test_dry_run_from_a_start_pose(tmp_path, capsys):
    seq = write(tmp_path, SIMPLE)
    assert cli.main(["run", seq, "--dry-run", "--from-pan", "90", "--from-tilt", "0"]) == 0
    # the approach is now 30 deg at 30 deg/s: 1 s instead of 2
    assert "total 5.50 s" in capsys.readouterr().out


def test_shipped_sequences_all_plan(capsys):
    names = sorted(p.name for p in SEQUENCES.glob("*.yaml"))
    assert {"demo.yaml", "patrol.yaml", "survey.yaml", "calibration.yaml"} <= set(names)
    for name in names:
        assert cli.main(["run", str(SEQUENCES / name), "--dry-run"]) == 0, name
    out = capsys.readouterr().out
    assert "planned one pass" in out  # patrol loops forever
    demo_total = [line for line in out.splitlines() if line.startswith("demo survey:")][0]
    total_s = float(demo_total.split("total ")[1].split(" s")[0])
    assert 8.0 <= total_s <= 16.0


def test_mistakes_are_one_line_with_exit_2(tmp_path):
    seq = write(tmp_path, "steps:\n  - mvoe: home\n")
    result = run_cli(seq, "--dry-run")
    assert result.returncode == 2
    assert result.stderr.strip() == (f"pantilt run: error: {seq}:2:5: unknown key `mvoe` in a step; "
                                     "did you mean `move`? (allowed: move, name, speed, accel, jerk, path, "
                                     "duration, through, wait, repeat, steps, track, for)")
    assert result.stdout == ""


def test_flag_mistakes_exit_2(tmp_path, capsys):
    seq = write(tmp_path, SIMPLE)
    assert cli.main(["run", seq, "--from-pan", "10", "--sim"]) == 2
    assert "--from-pan/--from-tilt apply to --dry-run only" in capsys.readouterr().err
    assert cli.main(["run", seq, "--dry-run", "--plot", str(tmp_path / "no" / "such" / "p.png")]) == 2
    assert "--plot" in capsys.readouterr().err
    assert cli.main(["run", str(tmp_path / "missing.yaml"), "--dry-run"]) == 2


def test_config_reference_is_relative_to_the_sequence_and_overridden_by_flag(tmp_path, capsys):
    (tmp_path / "heads").mkdir()
    (tmp_path / "heads" / "narrow.yaml").write_text("joints:\n  pan: {min_deg: -45, max_deg: 45}\n")
    seq = write(tmp_path, "config: heads/narrow.yaml\nsteps:\n  - move: {pan: 60, tilt: 0}\n")
    assert cli.main(["run", seq, "--dry-run"]) == 2
    assert f"{seq}:3:17: pan 60 deg is above the pan limit 45 deg" in capsys.readouterr().err
    wide = tmp_path / "wide.yaml"
    wide.write_text("joints:\n  pan: {min_deg: -90, max_deg: 90}\n")
    assert cli.main(["run", seq, "--dry-run", "--config", str(wide)]) == 0


def test_missing_matplotlib_is_a_clear_usage_error(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # import matplotlib -> ImportError
    seq = write(tmp_path, SIMPLE)
    png = tmp_path / "p.png"
    assert cli.main(["run", seq, "--dry-run", "--plot", str(png)]) == 2
    assert "pip install 'pantilt[plot]'" in capsys.readouterr().err
    assert not png.exists()


def _needs_bus():
    pytest.importorskip("pantilt.drivers.head_bus")
    pytest.importorskip("pantilt.controller.runtime.session")


@pytest.mark.slow
def test_run_on_the_emulator_ends_at_the_last_target(tmp_path, virtual_sim):
    _needs_bus()
    seq = write(tmp_path, """\
    speed: 90
    accel: 360
    steps:
      - move: {pan: 20, tilt: 10}
      - wait: 0.2
      - move: {by: {pan: -35, tilt: 5}}
    """)
    trace, png = tmp_path / "run.csv", tmp_path / "run.png"
    result = run_cli(seq, "--sim", "--trace", str(trace), "--plot", str(png))
    assert result.returncode == 0, result.stderr
    assert "Traceback" not in result.stderr
    columns, comments = read_trace(str(trace))
    assert tuple(columns) == trace_columns(with_step=True, with_measured=True) + ("t_sent", "t_read")
    assert columns["pan_cmd"][-1] == pytest.approx(-15.0) and columns["tilt_cmd"][-1] == pytest.approx(15.0)
    # read back within a couple of encoder ticks (0.088 deg each) of the last target
    assert abs(columns["pan_meas"][-1] - -15.0) < 0.5 and abs(columns["tilt_meas"][-1] - 15.0) < 0.5
    assert set(np.unique(columns["step"])) == {0, 1, 2}
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def _interrupt_mid_run(tmp_path, text, wait_rows):
    seq = write(tmp_path, text)
    trace = tmp_path / "run.csv"
    done = interrupt_when(["run", seq, "--sim", "--trace", trace],
                          lambda: trace.exists() and trace.read_text().count("\n") > wait_rows, deadline_s=60)
    return done.returncode, done.stdout, done.stderr, trace


@pytest.mark.slow
@pytest.mark.contract   # SIGINT sent to the program
def test_ctrl_c_mid_sequence_stops_safely(tmp_path):
    _needs_bus()
    code, _, err, trace = _interrupt_mid_run(tmp_path, """\
    speed: 40
    accel: 160
    steps:
      - move: {pan: 60, tilt: 0}
      - move: {pan: -60, tilt: 20}
      - move: {pan: 60, tilt: 0}
    """, wait_rows=150)
    assert code == 130, err
    assert "Traceback" not in err and len(err.strip().splitlines()) <= 2
    columns, comments = read_trace(str(trace))
    assert any("SIGINT" in c for c in comments)
    assert columns["t"][-1] < 8.0          # stopped well before the sequence's end (~9 s)
    # decelerated: the commanded pan steps shrink to nothing at the end, within the joint limits
    step_deg = np.abs(np.diff(columns["pan_cmd"][-5:]))
    assert step_deg.max() < 0.2
    assert np.all(np.abs(columns["pan_cmd"]) <= 180.0)


@pytest.mark.slow
@pytest.mark.contract   # SIGINT sent to the program
def test_ctrl_c_stops_a_forever_loop(tmp_path):
    _needs_bus()
    code, _, err, _ = _interrupt_mid_run(tmp_path, """\
    loop: forever
    speed: 90
    accel: .inf
    steps:
      - move: {pan: 10, tilt: 0}
      - move: {pan: -10, tilt: 0}
    """, wait_rows=10)
    assert code == 130, err
    assert "Traceback" not in err


def test_start_dependent_errors_are_checked_again_from_the_read_back(tmp_path):
    from pantilt.controller.sequence.reader import load_sequence
    from pantilt.controller.sequence.timeline import start_dependent_places

    seq_path = write(tmp_path, "steps:\n  - move: {by: {pan: 200}}\n  - move: {pan: 0, tilt: 0}\n"
                               "  - move: {by: {pan: 300}}\n")
    places = start_dependent_places(load_sequence(seq_path))
    assert sorted((w.line, w.column) for w in places) == [(2, 11), (3, 11)]   # not the later relative move
    _needs_bus()
    trace = tmp_path / "t.csv"
    # pan +200 from 0 leaves the limits: on a bus it is planned from the read-back start (0 on the
    # emulator) and refused there, before anything moves
    result = run_cli(seq_path, "--sim", "--trace", str(trace))
    assert result.returncode == 2, result.stderr
    assert result.stderr.strip().startswith(f"pantilt run: error: {seq_path}:2:11: relative move by pan +200")
    assert "Traceback" not in result.stderr
    assert not trace.exists() or read_trace(str(trace))[0]["t"].size == 0
