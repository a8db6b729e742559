"""`pantilt follow`: JSON lines on stdin steer the head (on the embedded emulator). A whole input
given at once runs in this process (`main(argv)`, stdin a pipe holding it); a silence on a live
stdin and a signal sent to the program need a process of their own."""
from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from cli_run import run_in_process

from pantilt.controller.runtime.trace import read_trace

pytestmark = pytest.mark.slow
PATIENT_S = 60.0


def pantilt(*args):
    return [sys.executable, "-m", "pantilt.controller", *args]


def child_env():
    return dict(os.environ, PYTHONUNBUFFERED="1")


def run_follow(stdin_text: str, *args):
    """`pantilt follow --sim ARGS < stdin_text` in this process; bytes out, as from subprocess.run."""
    return _in_process("follow", "--sim", *args, stdin=stdin_text)


def _in_process(*args, stdin: str) -> subprocess.CompletedProcess:
    done = run_in_process(*args, stdin=stdin)
    return subprocess.CompletedProcess(args, done.returncode, done.stdout.encode(), done.stderr.encode())


class Lines:
    """A child's stderr, collected by a thread (each line with the time it arrived), waited on with a deadline."""

    def __init__(self, stream):
        self.lines: list[str] = []
        self.arrived_s: list[float] = []
        self._lock = threading.Condition()
        self._thread = threading.Thread(target=self._read, args=(stream,), daemon=True)
        self._thread.start()

    def _read(self, stream):
        for raw in stream:
            with self._lock:
                self.lines.append(raw.decode(errors="replace"))
                self.arrived_s.append(time.monotonic())
                self._lock.notify_all()

    def join(self, timeout_s: float = PATIENT_S) -> None:
        """Wait for the end of the stream (the child has exited)."""
        self._thread.join(timeout_s)

    def wait_for(self, text: str, timeout_s: float = PATIENT_S) -> tuple[str, float]:
        """The first line holding `text` and when it arrived (time.monotonic())."""
        deadline = time.monotonic() + timeout_s
        with self._lock:
            while True:
                for line, arrived_s in zip(self.lines, self.arrived_s):
                    if text in line:
                        return line, arrived_s
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    raise AssertionError(f"no {text!r} in {self.lines}")
                self._lock.wait(remaining)


def test_commands_move_the_head_and_bad_lines_are_warned_skipped_and_counted(tmp_path):
    trace = tmp_path / "follow.csv"
    lines = "\n".join([
        '{"pan": 20, "tilt": 5}',
        'not json',
        '{"pan": 1}',
        '',
        '{"quat": [1, 0, 0, 0.5]}',
        '{"bogus": 1}',
        '{"pan": NaN, "tilt": 1}',
        '{"by": {"pan": -5}}',
    ]) + "\n"
    done = run_follow(lines, "--trace", str(trace))
    err = done.stderr.decode()
    assert done.returncode == 0, err
    warnings = [line for line in err.splitlines() if "warning" in line]
    assert [w.split("stdin:")[1].split(":")[0] for w in warnings] == ["2", "3", "5", "6", "7"]
    assert "not JSON" in warnings[0] and "unknown key 'bogus'" in warnings[3] and "finite" in warnings[4]
    assert "Traceback" not in err
    assert "followed 2 commands, 5 bad lines skipped" in done.stdout.decode()
    columns, comments = read_trace(str(trace))
    assert {"pan_target", "tilt_target", "pan_meas", "tilt_meas"} <= set(columns)
    # the last good command is an offset of the target: pan 20 - 5 (or, coalesced, of the start pose)
    assert columns["pan_cmd"][-1] in (pytest.approx(15.0), pytest.approx(-5.0))
    assert any(c.startswith("stop: done") for c in comments)


def test_end_of_input_settles_on_the_last_target(tmp_path):
    trace = tmp_path / "follow.csv"
    done = run_follow('{"pan": -35, "tilt": 12}\n', "--trace", str(trace))
    assert done.returncode == 0, done.stderr.decode()
    assert "settled at pan -35.0" in done.stdout.decode() or "settled at pan -34.9" in done.stdout.decode()
    columns, _ = read_trace(str(trace))
    assert abs(columns["pan_meas"][-1] + 35) < 0.5 and abs(columns["tilt_meas"][-1] - 12) < 0.5


def _close_pipes(child) -> None:
    """Now, not when `child` is collected: a failed test's traceback keeps it (and its pipes) alive."""
    with contextlib.suppress(BrokenPipeError):    # unsent input of a child that is gone
        child.stdin.close()
    child.stdout.close()
    child.stderr.close()


PAN_MAX_ACCEL_DPS2 = 720.0     # config/pantilt.yaml: the pan joint's max_accel_dps2
TICK_S = 0.01                  # the trace's rows: one a tick at the default 100 Hz


def _trace_when(path: Path, condition, what: str):
    """The trace's columns once `condition(columns)` holds (a row may be half written: read again)."""
    deadline = time.monotonic() + PATIENT_S
    while time.monotonic() < deadline:
        try:
            columns, _ = read_trace(str(path))
        except (FileNotFoundError, IndexError, ValueError):
            columns = None
        if columns is not None and condition(columns):
            return columns
        time.sleep(0.02)
    raise AssertionError(f"the trace never showed {what}")


def _stop_row(columns) -> int | None:
    """The first row, after the target started moving, that has no target (a stop: the head
    decelerates to rest)."""
    moving = np.flatnonzero(columns["pan_target"] > 1.0)
    if not len(moving):
        return None
    gone = np.flatnonzero(np.isnan(columns["pan_target"][moving[0]:]))
    return int(moving[0] + gone[0]) if len(gone) else None


def _held_rows(columns, n: int) -> bool:
    stop = _stop_row(columns)
    return stop is not None and len(columns["pan_cmd"]) - stop >= n


def test_a_silence_longer_than_timeout_stops_the_head_and_the_next_line_moves_it(tmp_path):
    trace = tmp_path / "follow.csv"
    child = subprocess.Popen(pantilt("follow", "--sim", "--timeout", "1", "--trace", str(trace)),
                             stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=child_env())
    try:
        stderr = Lines(child.stderr)
        _trace_when(trace, lambda c: len(c["t"]) > 0, "a first row")     # the session runs: lines are read
        child.stdin.write(b'{"pan": 0, "tilt": 0, "pan_rate": 20}\n')
        child.stdin.flush()
        written_s = time.monotonic()
        _, warned_s = stderr.wait_for("no line for 1 s: stopping")
        assert warned_s - written_s >= 1.0                      # not before the silence lasted --timeout
        # the head decelerates and stands: wait for 50 rows (0.5 s of trace) after the stop began
        stopped = _trace_when(trace, lambda c: _held_rows(c, 50), "50 rows after the stop")
        child.stdin.write(b'{"pan": 10, "tilt": 0}\n')
        child.stdin.close()
        assert child.wait(PATIENT_S) == 0, "".join(stderr.lines)
        stderr.join()
        assert sum("no line for" in line for line in stderr.lines) == 1, stderr.lines
    finally:
        child.kill()
        child.wait()
        stderr.join()
        _close_pipes(child)
    columns, _ = read_trace(str(trace))
    stop = _stop_row(stopped)
    pan_cmd, pan_meas = columns["pan_cmd"], columns["pan_meas"]
    pan_dps = np.diff(pan_cmd) / np.diff(columns["t"])           # the commanded velocity of each tick
    assert np.diff(columns["t"]) == pytest.approx(TICK_S, abs=1e-6)
    # until the stop: following the target at its 20 deg/s (after the ramp up from rest)
    moving = pan_dps[:stop - 1]
    assert len(moving) >= 20 and moving[-5:] == pytest.approx(20.0, abs=0.05)
    # from the stop: slowing every tick, never faster, never beyond the acceleration limit, to rest
    braking = pan_dps[stop - 2:stop + 48]
    assert np.all(np.diff(braking) <= 1e-6) and np.all(np.abs(braking) <= 20.0 + 1e-6)
    assert np.all(np.abs(np.diff(braking)) / TICK_S <= PAN_MAX_ACCEL_DPS2 * (1 + 1e-3))
    at_rest = int(np.flatnonzero(np.abs(braking) < 1e-9)[0])
    assert at_rest * TICK_S <= 20.0 / PAN_MAX_ACCEL_DPS2 + 3 * TICK_S   # no slower than the limit allows
    # standing: the same goal every tick until the next line, and the emulated servo there, not moving
    rest = stop - 2 + at_rest + 1
    held = pan_cmd[rest:stop + 50]
    assert np.ptp(held) == 0.0 and len(held) >= 40
    assert np.ptp(pan_meas[stop + 40:stop + 50]) == 0.0 and abs(pan_meas[stop + 49] - held[0]) < 0.5
    assert np.all(columns["tilt_cmd"][:stop + 50] == 0.0)
    # no target from the stop until the next line, which moved it again: to pan 10
    assert np.all(np.isnan(columns["pan_target"][stop:stop + 50]))
    assert columns["pan_cmd"][-1] == pytest.approx(10.0)


@pytest.mark.contract   # SIGTERM sent to the program
def test_sigterm_while_following_decelerates_and_exits_143(tmp_path):
    trace = tmp_path / "follow.csv"
    child = subprocess.Popen(pantilt("follow", "--sim", "--trace", str(trace)), stdin=subprocess.PIPE,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=child_env(),
                             preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        child.stdin.write(b'{"jog": {"pan": 60}, "timeout": 30}\n')
        child.stdin.flush()
        deadline = time.monotonic() + PATIENT_S
        while time.monotonic() < deadline:      # moving: the trace shows pan beyond 10 deg
            if trace.exists():
                columns, _ = read_trace(str(trace))
                if len(columns["pan_cmd"]) and columns["pan_cmd"][-1] > 10:
                    break
            time.sleep(0.05)
        child.send_signal(signal.SIGTERM)
        code = child.wait(PATIENT_S)
        err = child.stderr.read().decode()
    finally:
        child.kill()
        child.wait()
        _close_pipes(child)
    assert code == 143, err
    assert [line for line in err.splitlines() if line.strip()] == [
        line for line in err.splitlines() if "SIGTERM" in line] and "decelerated" in err
    columns, comments = read_trace(str(trace))
    assert any("stopped by SIGTERM" in c for c in comments)
    # came to rest: the last step is at most one tick of braking at max_accel_dps2 (720 * 0.01^2 deg)
    assert abs(columns["pan_cmd"][-1] - columns["pan_cmd"][-2]) <= 720 * 0.01 ** 2 + 1e-6
    assert columns["pan_cmd"][-1] > 10


@pytest.mark.parametrize("flags, named", [(["--rate", "0"], "--rate"), (["--timeout", "-1"], "--timeout"),
                                          (["--port", ""], "port")])
def test_bad_flags_are_one_line_and_exit_2(flags, named):
    done = _in_process("follow", *flags, stdin="")
    err = done.stderr.decode().strip()
    assert done.returncode == 2 and len(err.splitlines()) == 1 and named in err, err


def test_follow_on_a_protocol_1_head_jogs_to_its_300_degree_range_and_stops_there(tmp_path):
    """An AX-12A head (Protocol 1.0, pan +-150 deg): the live session streams on it as on 2.0."""
    trace = tmp_path / "ax.csv"
    config = Path(__file__).resolve().parent.parent / "config" / "ax12_head.yaml"
    done = run_follow('{"jog": {"pan": 120}, "timeout": 3}\n', "--config", str(config),
                      "--trace", str(trace))
    assert done.returncode == 0, done.stderr.decode()
    columns, _ = read_trace(str(trace))
    assert columns["pan_cmd"].max() == pytest.approx(150.0, abs=1e-6)     # braked to stop exactly at its limit
    assert abs(columns["pan_meas"][-1] - 150.0) < 1.0
