"""`pantilt sim`: first stdout line is the pty, signals end it with exit 0 (a separate process, the
`contract` tier); the refusals, which end at once, run in this process (`main(argv)`)."""
import os
import signal
import subprocess
import sys

import pytest
from cli_run import run_in_process
from dynamixel_sdk import COMM_SUCCESS

from pantilt.sim.testing import SdkClient

pytestmark = pytest.mark.slow   # mostly subprocesses: the `pantilt` program as a user runs it (`make test-fast` skips)


def _start(*args):
    proc = subprocess.Popen([sys.executable, "-m", "pantilt.controller", "sim", *args],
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


@pytest.mark.contract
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
    result = _run_sim("--fault", "melt:1@2")
    assert result.returncode == 2
    assert "--fault" in result.stderr and "Traceback" not in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    assert result.stdout == ""


def test_fault_for_a_servo_not_in_the_config_is_refused():
    result = _run_sim("--fault", "unplug:9@1")
    assert result.returncode == 2 and "ID 9" in result.stderr and "Traceback" not in result.stderr


def _run_sim(*args):
    """`pantilt sim ARGS` in this process: for the refusals only (a sim that starts serves until a signal)."""
    return run_in_process("sim", *args)


def _dead_pid():
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


@pytest.mark.contract   # a `pantilt sim` serving until SIGTERM
def test_a_link_served_by_a_running_sim_is_not_taken_over(tmp_path):
    link = tmp_path / "dxl"
    first, path = _start("--link", str(link))
    try:
        second = _run_sim("--link", str(link))
        assert second.returncode == 2 and second.stdout == ""
        line, = second.stderr.splitlines()
        assert f"--link {link}: served by another `pantilt sim` (pid {first.pid}, on {path})" in line
        assert os.readlink(link) == path                      # untouched, and still served
        with SdkClient(str(link)) as sdk:
            assert sdk.ph.ping(sdk.port, 1)[:2] == (1020, COMM_SUCCESS)
    finally:
        assert _stop(first, signal.SIGTERM) == 0
    assert not os.path.lexists(link) and not os.path.lexists(f"{link}.pid")


@pytest.mark.contract   # a `pantilt sim` serving until SIGTERM
def test_a_link_left_by_a_dead_sim_is_replaced_even_if_its_pty_now_exists(tmp_path):
    # a sim killed with SIGKILL leaves its link and pid file; its /dev/pts/N may since belong to
    # a terminal (here: any path that exists)
    link, reused = tmp_path / "dxl", tmp_path / "reused-pts"
    reused.write_text("")
    os.symlink(reused, link)
    (tmp_path / "dxl.pid").write_text(f"pantilt sim {_dead_pid()} {reused}\n")
    proc, path = _start("--link", str(link))
    try:
        assert path.startswith("/dev/pts/")
        assert os.readlink(link) == path
        assert (tmp_path / "dxl.pid").read_text() == f"pantilt sim {proc.pid} {path}\n"
    finally:
        assert _stop(proc, signal.SIGTERM) == 0
    assert not os.path.lexists(link) and not os.path.lexists(f"{link}.pid")
    assert reused.exists()


@pytest.mark.contract   # a `pantilt sim` serving until SIGTERM
def test_a_live_link_nobody_owns_is_refused_and_a_dangling_one_replaced(tmp_path):
    link, device = tmp_path / "dxl", tmp_path / "device"
    device.write_text("")
    os.symlink(device, link)                  # e.g. made by hand to a real adapter
    result = _run_sim("--link", str(link))
    assert result.returncode == 2
    line, = result.stderr.splitlines()
    assert f"points to {device}, which exists, and no `pantilt sim` owns it" in line
    assert os.readlink(link) == str(device)
    device.unlink()                           # now it dangles: stale, replaced
    proc, path = _start("--link", str(link))
    try:
        assert os.readlink(link) == path
    finally:
        assert _stop(proc, signal.SIGTERM) == 0
    assert not os.path.lexists(link)


def test_a_foreign_file_where_the_pid_file_goes_is_never_overwritten(tmp_path):
    link = tmp_path / "dxl"
    (tmp_path / "dxl.pid").write_text("my notes\n")
    result = _run_sim("--link", str(link))
    assert result.returncode == 2 and "is not a `pantilt sim` pid file" in result.stderr
    assert (tmp_path / "dxl.pid").read_text() == "my notes\n" and not os.path.lexists(link)
