"""The `pantilt` program itself (a subprocess, as a user runs it) when its outputs fail or a stop
signal arrives: the head ends in a defined state, one line says what happened, the exit code says
it too (docs/cli.md's exit-code table), never a traceback.

The emulator runs in this process behind a pty; the configuration is the packaged one with
`on_exit: torque_off`, so the Torque Enable register shows whether the exit policy was applied.
Nothing here waits on a fixed sleep for an outcome: each run is waited for with a generous
deadline, and the signal sweep asserts the same outcome whatever phase the signal hits.
"""
from __future__ import annotations

import os
import resource
import signal
import subprocess
import sys
import time

import pytest
from packaged_config import SLACK, write_packaged_config

from pantilt.sim.bus import SimBus

CENTRE_TICKS = 2048
TICKS_PER_DEG = 4096 / 360
RUN_DEADLINE_S = 120.0          # generous: two busy cores shared with other work
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP, signal.SIGQUIT)
MOVING_ROWS = 30                # trace rows that show the head under way (0.3 s of a 30 deg/s move)


@pytest.fixture
def sim():
    with SimBus() as bus:
        yield bus


@pytest.fixture
def limp_config(tmp_path):
    """The packaged configuration, torque off at exit, and the slack a loaded machine needs: the
    emulator shares two busy cores, and ticks without a reply or an expired Bus Watchdog are not
    what these tests are about (those faults have their own tests)."""
    return write_packaged_config(tmp_path / "limp.yaml", {"on_exit: hold": "on_exit: torque_off"} | SLACK)


def pantilt(*args: str) -> list[str]:
    return [sys.executable, "-m", "pantilt.controller", *args]


def pan_deg(sim) -> float:
    return (sim.servo(1).read_register("Present Position") - CENTRE_TICKS) / TICKS_PER_DEG


def torque(sim) -> list[int]:
    return [servo.read_register("Torque Enable") for servo in sim.servos]


def trace_lines(path) -> list[str]:
    with open(path, encoding="utf-8") as handle:
        return handle.read().splitlines()


# -- a trace that cannot be written ----------------------------------------------------------------

@pytest.mark.contract   # the process's own limits, file descriptors or signals
@pytest.mark.slow
def test_trace_write_failure_mid_move_decelerates_applies_the_policy_and_exits_1(sim, limp_config, tmp_path):
    trace_path = tmp_path / "t.csv"
    limit_bytes = 8000      # ~85 rows: the move (90 deg at 45 deg/s, 2.25 s) is at cruise speed then

    def small_files():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit_bytes, limit_bytes))

    proc = subprocess.run(pantilt("move-to", "--config", limp_config, "--port", sim.port_path, "--pan", "90",
                                  "--tilt", "0", "--speed", "45", "--accel", "180", "--trace", str(trace_path)),
                          preexec_fn=small_files, capture_output=True, text=True, timeout=RUN_DEADLINE_S)
    assert proc.returncode == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    last = proc.stderr.strip().splitlines()[-1]
    assert last.startswith(f"pantilt move-to: error: cannot write the trace {trace_path}: File too large")
    assert "decelerated to a stop" in last
    assert os.path.getsize(trace_path) == limit_bytes
    rows = [line.split(",") for line in trace_lines(trace_path)[1:-1]]   # the last one is cut short
    last_cmd_deg = float(rows[-1][5])
    # Decelerated, not frozen at the last goal and not run on to the target: from at most 45 deg/s
    # at 180 deg/s^2 the stop takes v^2 / 2a = 5.6 deg (plus a tick's travel, servo rounding).
    assert last_cmd_deg < pan_deg(sim) <= last_cmd_deg + 45.0 ** 2 / (2 * 180.0) + 1.0
    assert pan_deg(sim) < 80.0
    assert torque(sim) == [0, 0]                      # exit policy applied


@pytest.mark.slow   # about a second or more of emulator time or examples
def test_a_capped_trace_rotates_into_two_files_each_with_the_header(sim, limp_config, tmp_path, capsys):
    from pantilt.controller import cli

    trace_path = tmp_path / "t.csv"
    (tmp_path / "t.csv.1").write_text("an older run's\n")
    code = cli.main(["move-to", "--config", limp_config, "--port", sim.port_path, "--pan", "60", "--tilt", "0",
                     "--speed", "30", "--trace", str(trace_path), "--trace-max-mb", "0.01"])
    assert code == 0, capsys.readouterr().err
    newest, older = trace_lines(trace_path), trace_lines(str(trace_path) + ".1")
    header = "t,qw,qx,qy,qz,pan_cmd,tilt_cmd,pan_meas,tilt_meas,stale,t_sent,t_read"
    assert newest[0] == header and older[0] == header
    assert os.path.getsize(trace_path) <= 10_000 and os.path.getsize(str(trace_path) + ".1") <= 10_000
    assert newest[-1].startswith("# stop: done")
    assert not any(line.startswith("#") for line in older)
    # the rotated file holds the ticks just before the newest file's first one (2 s of 100 Hz > 2 files)
    t_older_last = float(older[-1].split(",")[0])
    t_newest_first = float(newest[1].split(",")[0])
    assert t_newest_first == pytest.approx(t_older_last + 0.01, abs=1e-6)


def test_a_trace_cap_needs_a_trace_and_a_positive_size(sim, tmp_path, capsys):
    from pantilt.controller import cli

    code = cli.main(["move-to", "--dry-run", "--pan", "10", "--tilt", "0", "--trace-max-mb", "1"])
    assert code == 2
    assert capsys.readouterr().err.strip() == ("pantilt move-to: error: --trace-max-mb caps a trace: "
                                               "give --trace FILE.csv too")
    with pytest.raises(SystemExit) as info:
        cli.main(["home", "--port", sim.port_path, "--trace", str(tmp_path / "h.csv"), "--trace-max-mb", "0"])
    assert info.value.code == 2
    assert "--trace-max-mb: expected a number > 0" in capsys.readouterr().err


# -- stdout that cannot be written -----------------------------------------------------------------

@pytest.mark.contract   # the process's own limits, file descriptors or signals
@pytest.mark.slow
def test_a_broken_stdout_pipe_does_not_skip_the_move_and_exits_141(sim, limp_config, tmp_path):
    """`pantilt move-to ... | true`: the reader is gone before the first line is printed."""
    trace_path = tmp_path / "t.csv"
    read_end, write_end = os.pipe()
    os.close(read_end)
    proc = subprocess.run(pantilt("move-to", "--config", limp_config, "--port", sim.port_path, "--pan", "20",
                                  "--tilt", "5", "--trace", str(trace_path)),
                          stdout=write_end, stderr=subprocess.PIPE, text=True, timeout=RUN_DEADLINE_S)
    os.close(write_end)
    assert proc.returncode == 141, proc.stderr
    assert "Traceback" not in proc.stderr and "Exception ignored" not in proc.stderr
    assert pan_deg(sim) == pytest.approx(20.0, abs=0.5)                # the move was made
    assert trace_lines(trace_path)[-1].startswith("# stop: done")
    assert torque(sim) == [0, 0]


@pytest.mark.contract   # the process's own limits, file descriptors or signals
@pytest.mark.slow
def test_stdout_on_a_full_disk_is_one_line_and_exit_1_after_the_move(sim, limp_config):
    with open("/dev/full", "w") as full:
        proc = subprocess.run(pantilt("move-to", "--config", limp_config, "--port", sim.port_path, "--pan", "-15",
                                      "--tilt", "0"),
                              stdout=full, stderr=subprocess.PIPE, text=True, timeout=RUN_DEADLINE_S)
    assert proc.returncode == 1
    assert proc.stderr.strip().splitlines()[-1] == \
        "pantilt move-to: error: output to stdout lost: No space left on device"
    assert pan_deg(sim) == pytest.approx(-15.0, abs=0.5)


# -- stop signals at any moment --------------------------------------------------------------------

def _block_stop_signals():
    signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)


def _run_and_signal(sim, config, trace_path, signum, delay_s):
    """Start a 3 s move, send `signum` after `delay_s` (None: once the trace shows the head moving).

    The child starts with the stop signals blocked, as a parent may start it; pantilt unblocks them
    at its first line (stop_signals.py), so a signal sent while the Python interpreter itself is
    still starting is delivered then instead of ending it the default way. That start-up window is
    the interpreter's, before any pantilt code runs (docs/cli.md, Signals)."""
    proc = subprocess.Popen(pantilt("move-to", "--config", config, "--port", sim.port_path, "--pan", "90",
                                    "--tilt", "10", "--speed", "30", "--trace", str(trace_path)),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=_block_stop_signals)
    try:
        if delay_s is None:
            deadline_s = time.monotonic() + RUN_DEADLINE_S
            while not (trace_path.exists() and len(trace_lines(trace_path)) > MOVING_ROWS):
                assert proc.poll() is None and time.monotonic() < deadline_s, "the move never started"
                time.sleep(0.01)
        else:
            time.sleep(delay_s)     # when to send is the parameter; the outcome is waited for
        proc.send_signal(signum)
        out, err = proc.communicate(timeout=RUN_DEADLINE_S)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return proc.returncode, out, err


SWEEP = [(signum, delay_s) for signum in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
         for delay_s in (0.0, 0.05, 0.1, 0.2, 0.4, None)] + [(signal.SIGQUIT, 0.1), (signal.SIGQUIT, None)]


@pytest.mark.slow
@pytest.mark.parametrize("signum, delay_s", SWEEP,
                         ids=[f"{signal.Signals(s).name}-{'mid-move' if d is None else f'{d * 1000:g}ms'}"
                              for s, d in SWEEP])
@pytest.mark.contract   # the process's own limits, file descriptors or signals
def test_a_stop_signal_at_any_moment_is_a_clean_stop(sim, limp_config, tmp_path, signum, delay_s):
    trace_path = tmp_path / "t.csv"
    name = signal.Signals(signum).name
    code, out, err = _run_and_signal(sim, limp_config, trace_path, signum, delay_s)
    assert code == 128 + signum, err
    assert "Traceback" not in err and "Exception ignored" not in err
    last = err.strip().splitlines()[-1]
    assert last.startswith("pantilt move-to: ") and name in last, err
    assert "arrived" not in out                        # a 3 s move: no phase reaches the end
    if trace_path.exists():                            # the trace opens before the bus
        assert trace_lines(trace_path)[-1].startswith(f"# stop: stopped by {name}")
    assert torque(sim) == [0, 0]                       # never switched on, or the exit policy applied
    if delay_s is None:                                # it was moving: decelerated, did not run on
        assert "decelerated to a stop" in last
        assert 2.0 < pan_deg(sim) < 80.0          # 30 ticks in, the command was past 2.5 deg


@pytest.mark.slow   # about a second or more of emulator time or examples
def test_a_forever_loop_with_a_capped_trace_rotates_and_ends_with_the_stop_line(sim, limp_config, tmp_path,
                                                                                 monkeypatch, capsys):
    """`run` of a `loop: forever` sequence with --trace-max-mb: Ctrl-C after a few passes."""
    from pantilt.controller import cli
    from pantilt.controller.runtime.control_loop import ControlLoop

    seq = tmp_path / "swing.yaml"
    seq.write_text("loop: forever\nspeed: 90\naccel: 360\nsteps:\n"
                   "  - move: {pan: 15, tilt: 0}\n  - move: {pan: -15, tilt: 0}\n")
    trace_path = tmp_path / "t.csv"
    original_run = ControlLoop.run
    passes = []

    def run_then_ctrl_c(self, plan, **kwargs):
        passes.append(plan.n_samples)
        if len(passes) == 4:
            os.kill(os.getpid(), signal.SIGINT)      # the session's latch takes it: a clean stop
        return original_run(self, plan, **kwargs)

    monkeypatch.setattr(ControlLoop, "run", run_then_ctrl_c)
    code = cli.main(["run", str(seq), "--config", limp_config, "--port", sim.port_path,
                     "--trace", str(trace_path), "--trace-max-mb", "0.01"])
    assert code == 130, capsys.readouterr().err
    newest, older = trace_lines(trace_path), trace_lines(str(trace_path) + ".1")
    header = "t,qw,qx,qy,qz,pan_cmd,tilt_cmd,step,pan_meas,tilt_meas,stale,t_sent,t_read"
    assert newest[0] == header and older[0] == header
    assert newest[-1].startswith("# stop: stopped by SIGINT")
    assert os.path.getsize(str(trace_path) + ".1") <= 10_000
    assert sum(passes[:3]) * 95 > 2 * 10_000        # three passes' rows (~95 bytes each) filled two files
    assert torque(sim) == [0, 0]
