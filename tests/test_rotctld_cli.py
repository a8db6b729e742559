"""`pantilt rotctld` as a program, driven by Hamlib's real `rotctl -m 2` client (Debian
libhamlib-utils; .ci/run installs it): what gpredict/SatNOGS-style clients see, the signals, and
the refusals of bad flags. Loopback only, on ports the kernel picks (`--listen 127.0.0.1:0`).
A daemon serves until a signal ends it: those run as a process of their own (`contract`); the
refusals, which end at once, run in this process (`main(argv)`)."""
from __future__ import annotations

import shutil
import signal
import socket
import subprocess
import sys
import time

import pytest
from cli_run import run_in_process
from packaged_config import SLACK, write_packaged_config

pytestmark = pytest.mark.slow

DEADLINE_S = 60.0
ROTCTL = shutil.which("rotctl")
needs_rotctl = pytest.mark.skipif(ROTCTL is None, reason="Hamlib's rotctl is not installed "
                                                         "(apt-get install libhamlib-utils)")
PANTILT = [sys.executable, "-m", "pantilt.controller"]


@pytest.fixture(scope="module", autouse=True)
def slack_config(tmp_path_factory):
    """The default head, tolerant of a loaded machine stalling the embedded emulator (as
    test_examples does): PANTILT_TEST_CONFIG for every daemon below."""
    path = write_packaged_config(tmp_path_factory.mktemp("config") / "pantilt.yaml", SLACK)
    SLACK_CONFIG[:] = ["--config", path]
    yield


SLACK_CONFIG: list[str] = []


class Daemon:
    def __init__(self, *flags: str):
        self.proc = subprocess.Popen([*PANTILT, "rotctld", "--sim", "--listen", "127.0.0.1:0", *SLACK_CONFIG, *flags],
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self.port = None
        self.lines: list[str] = []
        deadline = time.monotonic() + DEADLINE_S
        while time.monotonic() < deadline:
            line = self.proc.stdout.readline()
            if not line:
                raise AssertionError(f"rotctld ended before listening: {self.proc.stderr.read()}")
            self.lines.append(line.rstrip("\n"))
            if "listening on" in line:
                self.port = int(line.rsplit(":", 1)[1])
                return
        raise AssertionError("rotctld never said where it listens")

    def rotctl(self, *words: str, stdin: str | None = None) -> subprocess.CompletedProcess:
        return subprocess.run([ROTCTL, "-m", "2", "-r", f"127.0.0.1:{self.port}", *words], input=stdin,
                              capture_output=True, text=True, timeout=DEADLINE_S)

    def position(self) -> tuple[float, float]:
        done = self.rotctl("p")
        assert done.returncode == 0, done.stderr
        az, el = (float(v) for v in done.stdout.split()[:2])
        return az, el

    def arrive(self, az: float, el: float) -> None:
        deadline = time.monotonic() + DEADLINE_S
        while time.monotonic() < deadline:
            now = self.position()
            if abs(now[0] - az) < 0.6 and abs(now[1] - el) < 0.6:
                return
            time.sleep(0.05)
        raise AssertionError(f"rotctl never read {az}, {el}: last {now}")

    def stop(self, signum=signal.SIGTERM) -> tuple[int, str]:
        self.proc.send_signal(signum)
        try:
            _, err = self.proc.communicate(timeout=DEADLINE_S)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            raise
        return self.proc.returncode, err


@pytest.fixture
def daemon():
    d = Daemon()
    yield d
    if d.proc.poll() is None:
        d.stop()


@needs_rotctl
@pytest.mark.contract
def test_rotctl_sets_and_reads_the_position(daemon):
    assert daemon.lines[0] == "pantilt: on the embedded simulated bus (port: sim), not a real head"
    done = daemon.rotctl("P", "12.5", "30")
    assert done.returncode == 0, done.stderr
    daemon.arrive(12.5, 30.0)
    done = daemon.rotctl("_")
    assert done.returncode == 0 and "pantilt pan-tilt head" in done.stdout


@needs_rotctl
@pytest.mark.contract
def test_rotctl_session_of_commands_on_one_connection(daemon):
    # as rotctl's interactive mode sends them: P, p, M, S, K, _ then q on close
    done = daemon.rotctl("-", stdin="P -45 20\np\nM 8 50\nS\nK\n_\n")
    assert done.returncode == 0, done.stderr
    assert "pantilt pan-tilt head" in done.stdout
    daemon.arrive(0.0, 0.0)          # parked: pan 0, tilt 0


@needs_rotctl
@pytest.mark.contract
def test_rotctl_checks_the_limits_dump_state_reports(daemon):
    # dump_state says max_el=90 for this head: the client refuses 95 itself, nothing is sent
    done = daemon.rotctl("P", "10", "95")
    assert done.returncode != 0
    assert daemon.position() == pytest.approx((0.0, 0.0), abs=0.6)


@needs_rotctl
@pytest.mark.contract
def test_rotctl_takes_the_flipped_range_from_dump_state(tmp_path):
    """A head whose tilt passes the zenith reports max_el=180: the real client then sends a flip
    pass's elevation 120 (which the server turns into tilt 120), and refuses -20 itself."""
    config = tmp_path / "flip.yaml"
    config.write_text("bus: {max_consecutive_failures: 100, watchdog_ms: 0}\n"
                      "joints:\n  tilt: {min_deg: -10, max_deg: 180}\n")
    d = Daemon("--config", str(config))
    try:
        done = d.rotctl("P", "10", "120")
        assert done.returncode == 0, done.stderr
        d.arrive(10.0, 120.0)
        assert d.rotctl("P", "10", "-20").returncode != 0
        d.arrive(10.0, 120.0)
    finally:
        d.stop()


@needs_rotctl
@pytest.mark.contract
def test_sigint_and_sigterm_decelerate_and_exit_130_143():
    for signum, code in ((signal.SIGINT, 130), (signal.SIGTERM, 143)):
        d = Daemon()
        assert d.rotctl("M", "16", "50").returncode == 0       # moving when the signal comes
        rc, err = d.stop(signum)
        assert rc == code, err
        assert "decelerated to a stop" in err


def test_a_non_loopback_address_needs_allow_from():
    done = run_in_process("rotctld", "--sim", "--listen", "0.0.0.0:0")
    assert done.returncode == 2
    assert "not a loopback address" in done.stderr and "--allow-from" in done.stderr
    assert "Traceback" not in done.stderr


@pytest.mark.contract
def test_allow_from_warns_about_the_risk():
    d = subprocess.Popen([*PANTILT, "rotctld", "--sim", "--listen", "0.0.0.0:0", "--allow-from", "192.0.2.0/24"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + DEADLINE_S
        while time.monotonic() < deadline and "listening" not in d.stdout.readline():
            pass
    finally:
        d.send_signal(signal.SIGTERM)
        _, err = d.communicate(timeout=DEADLINE_S)
    assert "warning: serving 0.0.0.0" in err and "no authentication" in err and "192.0.2.0/24" in err
    assert d.returncode == 143


@pytest.mark.parametrize("flags, needle", [
    (["--listen", "127.0.0.1"], "--listen"), (["--listen", "nowhere:4533"], "not an IP address"),
    (["--listen", "127.0.0.1:70000"], "0..65535"), (["--tolerance", "nan"], "--tolerance"),
    (["--tolerance", "-1"], "--tolerance"), (["--max-clients", "0"], "--max-clients"),
    (["--jog-timeout", "61"], "--jog-timeout"), (["--idle-timeout", "0"], "--idle-timeout"),
    (["--port", ""], "--port"), (["--allow-from", "everyone"], "--allow-from"),
])
def test_bad_flags_are_one_line_and_exit_2(flags, needle):
    done = run_in_process("rotctld", *flags)
    assert done.returncode == 2, done.stderr
    assert needle in done.stderr and len(done.stderr.strip().splitlines()) == 1 and "Traceback" not in done.stderr


def test_a_port_in_use_is_refused_before_the_head_starts():
    taken = socket.socket()
    taken.bind(("127.0.0.1", 0))
    taken.listen()
    try:
        port = taken.getsockname()[1]
        done = run_in_process("rotctld", "--sim", "--listen", f"127.0.0.1:{port}")
    finally:
        taken.close()
    assert done.returncode == 2 and "cannot serve it" in done.stderr
    assert "embedded simulated bus" not in done.stdout      # refused before the head was opened


@pytest.mark.contract
def test_trace_records_the_served_session(tmp_path):
    trace = tmp_path / "rotctld.csv"
    d = Daemon("--trace", str(trace))
    with socket.create_connection(("127.0.0.1", d.port), timeout=DEADLINE_S) as c:
        c.sendall(b"P 30 10\n")
        assert c.recv(64) == b"RPRT 0\n"
        reader = c.makefile("rb")
        deadline = time.monotonic() + DEADLINE_S
        while time.monotonic() < deadline:          # the move under way before the signal
            c.sendall(b"p\n")
            az, _el = float(reader.readline()), reader.readline()
            if az > 1.0:
                break
    rc, err = d.stop(signal.SIGTERM)
    assert rc == 143, err
    lines = trace.read_text().splitlines()
    assert lines[0].startswith("t,") and "pan_target" in lines[0]
    assert lines[-1].startswith("# stop: stopped by SIGTERM") and "commands=1" in lines[-1]
    header = lines[0].split(",")
    rows = [dict(zip(header, line.split(","))) for line in lines[1:-1]]
    targets = {(r["pan_target"], r["tilt_target"]) for r in rows if r["pan_target"]}
    assert any(float(pan) == pytest.approx(-30.0) and float(tilt) == pytest.approx(10.0) for pan, tilt in targets)
