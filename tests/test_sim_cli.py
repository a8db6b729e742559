"""`pantilt sim` as a separate process: first stdout line is the pty, signals end it with exit 0."""
import os
import signal
import subprocess
import sys

import pytest
from dynamixel_sdk import COMM_SUCCESS

from pantilt.sim.testing import SdkClient


def _start(*args):
    proc = subprocess.Popen([sys.executable, "-m", "pantilt.controller.cli", "sim", *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = proc.stdout.readline().strip()
    return proc, line


def _stop(proc, sig):
    proc.send_signal(sig)
    try:
        return proc.wait(timeout=20)
    finally:
        proc.stdout.close()
        proc.stderr.close()


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_first_line_is_the_pty_and_a_signal_exits_zero(tmp_path, sig):
    link = tmp_path / "dxl"
    proc, path = _start("--link", str(link), "--fault", "overload:2@0.0")
    try:
        assert path.startswith("/dev/pts/"), path
        assert os.path.realpath(link) == path
        with SdkClient(str(link)) as sdk:
            assert sdk.ph.ping(sdk.port, 1)[:2] == (1020, COMM_SUCCESS)     # default head: pan ID 1
            model, comm, err = sdk.ph.ping(sdk.port, 2)                     # tilt ID 2, overloaded
            assert (model, comm, err) == (1020, COMM_SUCCESS, 0x80)
    finally:
        rc = _stop(proc, sig)
    assert rc == 0
    assert not os.path.lexists(link)


def test_bad_flag_is_one_line_exit_2():
    result = subprocess.run([sys.executable, "-m", "pantilt.controller.cli", "sim", "--fault", "melt:1@2"],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 2
    assert "--fault" in result.stderr and "Traceback" not in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    assert result.stdout == ""


def test_fault_for_a_servo_not_in_the_config_is_refused():
    result = subprocess.run([sys.executable, "-m", "pantilt.controller.cli", "sim", "--fault", "unplug:9@1"],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 2 and "ID 9" in result.stderr and "Traceback" not in result.stderr
