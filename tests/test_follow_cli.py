"""`pantilt follow`: JSON lines on stdin steer the head (on the embedded emulator). A whole input
given at once runs in this process (`main(argv)`, stdin a pipe holding it); a silence on a live
stdin and a signal sent to the program need a process of their own."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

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
    """A child's stderr, collected by a thread, waited on with a deadline."""

    def __init__(self, stream):
        self.lines: list[str] = []
        self._lock = threading.Condition()
        threading.Thread(target=self._read, args=(stream,), daemon=True).start()

    def _read(self, stream):
        for raw in stream:
            with self._lock:
                self.lines.append(raw.decode(errors="replace"))
                self._lock.notify_all()

    def wait_for(self, text: str, timeout_s: float = PATIENT_S) -> str:
        deadline = time.monotonic() + timeout_s
        with self._lock:
            while True:
                for line in self.lines:
                    if text in line:
                        return line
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


def test_a_silence_longer_than_timeout_stops_the_head_and_the_next_line_moves_it(tmp_path):
    trace = tmp_path / "follow.csv"
    child = subprocess.Popen(pantilt("follow", "--sim", "--timeout", "0.5", "--trace", str(trace)),
                             stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=child_env())
    try:
        stderr = Lines(child.stderr)
        child.stdin.write(b'{"pan": 0, "tilt": 0, "pan_rate": 20}\n')
        child.stdin.flush()
        stderr.wait_for("no line for 0.5 s: stopping")
        child.stdin.write(b'{"pan": 10, "tilt": 0}\n')
        child.stdin.close()
        assert child.wait(PATIENT_S) == 0, "".join(stderr.lines)
    finally:
        child.kill()
        child.wait()
    columns, _ = read_trace(str(trace))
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
