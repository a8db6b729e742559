"""Every example in examples/ runs (as a user would: a subprocess, on the embedded simulated bus)
and says what it should; so do the README's Python API snippet and docs/live.md's, verbatim.

The examples get the packaged configuration with the slack a loaded machine needs (the embedded
emulator shares two busy cores: missed replies and an expired Bus Watchdog have their own tests).
Expected angles and durations come from geometry and the trapezoid formula, not from the code."""
from __future__ import annotations

import math
import os
import re
import selectors
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from packaged_config import SLACK, write_packaged_config

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"
SETTLE_DEG = 0.5          # the packaged motion.settle_tolerance_deg
NUMBER = r"(-?\d+(?:\.\d+)?)"


@pytest.fixture(scope="module")
def slack_config(tmp_path_factory):
    return write_packaged_config(tmp_path_factory.mktemp("config") / "pantilt.yaml", SLACK)


def run_example(name: str, config: str) -> str:
    done = subprocess.run([sys.executable, str(EXAMPLES / name), config], capture_output=True, text=True,
                          timeout=300, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    assert done.stderr == ""          # the API prints nothing of its own
    return done.stdout


def test_every_example_is_tested():
    tested = {"01_move.py", "02_look_at_and_status.py", "03_sequence.py", "04_dry_run_planning.py",
              "05_errors.py", "06_live_tracking.py"}
    assert {p.name for p in EXAMPLES.glob("*.py")} == tested


@pytest.mark.contract   # each example as a user runs it: its own interpreter, nothing printed on stderr
def test_01_move_arrives_at_the_pose(slack_config):
    out = run_example("01_move.py", slack_config)
    took_s, pan, tilt = map(float, re.fullmatch(
        rf"arrived after {NUMBER} s at pan {NUMBER} deg, tilt {NUMBER} deg\n", out).groups())
    assert abs(pan - 30) <= SETTLE_DEG and abs(tilt - 10) <= SETTLE_DEG
    # the boresight turns ~31.5 deg at up to 45 deg/s: at least 0.7 s, ramps and settling on top
    assert 31.5 / 45 <= took_s < 5


@pytest.mark.contract
def test_02_look_at_points_the_boresight_and_status_reads_it(slack_config):
    out = run_example("02_look_at_and_status.py", slack_config)
    angles = dict((name, float(angle)) for name, angle in re.findall(rf"^(pan|tilt): servo \d .* at {NUMBER} deg, "
                                                                     r"torque on", out, re.M))
    assert abs(angles["pan"] - math.degrees(math.atan2(2.0, 2.0))) <= SETTLE_DEG   # (2, 2, 0): 45 deg left
    assert abs(angles["tilt"]) <= SETTLE_DEG
    assert out.endswith("status ok\n")


@pytest.mark.contract
def test_03_sequence_runs_to_its_end_and_traces_every_tick(slack_config):
    out = run_example("03_sequence.py", slack_config)
    planned, sent, traced, pan, tilt = re.fullmatch(
        rf"demo survey: (\d+) samples planned, (\d+) ticks sent, (\d+) rows traced, ended at pan {NUMBER} deg, "
        rf"tilt {NUMBER} deg\n", out).groups()
    assert int(sent) == int(traced) and int(sent) >= int(planned) - 1
    assert abs(float(pan)) <= SETTLE_DEG and abs(float(tilt)) <= SETTLE_DEG    # demo.yaml ends `ahead`


@pytest.mark.contract
def test_04_plans_without_a_bus(slack_config):
    out = run_example("04_dry_run_planning.py", slack_config)
    duration_s, _, path_deg = re.search(rf"move: {NUMBER} s, (\d+) samples, boresight path {NUMBER} deg", out).groups()
    # (0, 0) -> (90, 45): the boresight turns arccos(cos 45 * cos 90) = 90 deg; a trapezoid at
    # 60 deg/s with 240 deg/s^2 ramps takes 90/60 + 60/240 = 1.75 s
    assert float(path_deg) == pytest.approx(90.0, abs=0.05)
    assert float(duration_s) == pytest.approx(1.75, abs=0.011)
    assert "same plan through Head: True" in out
    assert re.search(r"patrol: 6 steps, one pass \d+\.\d\d s", out)


@pytest.mark.contract
def test_05_errors_are_caught_by_class(slack_config):
    out = run_example("05_errors.py", slack_config).splitlines()
    assert out[0].startswith("refused (TargetError, exit code 2): ") and "pan limit" in out[0]
    assert out[1].startswith("refused (UsageError): speed_dps -5")
    assert abs(float(re.fullmatch(rf"then moved to pan {NUMBER} deg", out[2]).group(1)) - 10) <= SETTLE_DEG
    assert out[3].startswith("bus error (PortError): ") and "/dev/ttyNOSUCHPORT" in out[3]


@pytest.mark.contract
def test_06_live_tracking_stays_closer_with_the_target_rate(slack_config):
    out = run_example("06_live_tracking.py", slack_config)
    without, with_rate = (float(m) for m in re.findall(rf"median pointing error {NUMBER} deg", out))
    # 20 deg/s followed without its rate lags by about a tick and a half of it (0.2-0.6 deg);
    # fed forward, the error is a small fraction of that (loaded machines jitter the 20 ms loop)
    assert with_rate < without / 2 and with_rate < 0.2 and without > 0.1, out


@pytest.mark.contract
def test_the_live_motion_page_snippet_runs_verbatim(slack_config):
    text = (ROOT / "docs" / "live.md").read_text(encoding="utf-8")
    section = text[text.index("# Live motion"):]
    snippet = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    assert snippet.startswith("from pantilt.controller import Head\nwith Head.open() as head, head.follow() as live:")
    done = subprocess.run([sys.executable, "-c", snippet], capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    state = done.stdout.strip()
    assert state.startswith("LiveState(") and "running=True" in state and "pan_cmd_deg=" in state, state


def readme_snippet() -> str:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text[text.index("## Python API"):]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


@pytest.mark.contract
def test_the_readme_snippet_runs_verbatim_until_ctrl_c():
    # Its last line runs patrol.yaml, which loops forever: the first line printed is checked, and
    # Ctrl-C then ends the script (the head decelerated, exit policy applied by the `with` block).
    # The snippet runs the packaged configuration (a 100 ms Bus Watchdog): an emulator stalled by a
    # loaded machine can fail its first move, which is then tried once more.
    snippet = readme_snippet()
    assert snippet.startswith("from pantilt.controller import Head\nwith Head.open() as head:")
    for attempt in range(2):
        proc, line = _start_snippet(snippet)
        failure = "" if line else proc.stderr.read()
        if line or not re.search(STALLED_EMULATOR, failure):
            break
    assert line, failure
    try:
        duration_s, pan = map(float, line.split())
        assert 31.5 / 45 <= duration_s < 5 and abs(pan - 30) <= SETTLE_DEG
        proc.send_signal(signal.SIGINT)
        try:
            _, err = proc.communicate(timeout=120)
        except subprocess.TimeoutExpired:   # say where it hangs: faulthandler dumps every thread
            proc.send_signal(signal.SIGABRT)
            _, err = proc.communicate(timeout=30)
            pytest.fail(f"the snippet did not stop within 120 s of SIGINT; its threads:\n{err[-6000:]}")
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    # Mid-move the head's MotionInterrupted ends it (exit 1); between two calls it is Python's own
    # KeyboardInterrupt (killed by SIGINT). Either is a clean stop (test_api covers the mid-move one).
    if proc.returncode == 1:
        assert re.search(r"MotionInterrupted: SIGINT", err), err
    else:
        assert proc.returncode == -signal.SIGINT and "KeyboardInterrupt" in err, err


STALLED_EMULATOR = r"(ServoTimeoutError|ServoWatchdogError|FollowingError):"


def _default_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _start_snippet(snippet: str):
    """(process, its first line of output; "" when it ended without one)."""
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    # Ctrl-C as at a terminal: SIGINT at its default, whatever this process inherited (a job started
    # in the background by a non-interactive shell, as CI may be, has it ignored, and so would the
    # child: a SIGINT between two calls, outside a run's latch, would then be lost)
    proc = subprocess.Popen([sys.executable, "-X", "faulthandler", "-c", snippet], cwd=ROOT, env=env, text=True,
                            preexec_fn=_default_sigint,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline_s = time.monotonic() + 120
    with selectors.DefaultSelector() as selector:
        selector.register(proc.stdout, selectors.EVENT_READ)
        while time.monotonic() < deadline_s:
            if selector.select(timeout=0.5):
                line = proc.stdout.readline()
                if not line:
                    proc.wait(timeout=60)
                return proc, line
    proc.kill()
    proc.communicate()
    pytest.fail("the snippet printed nothing within 120 s")
