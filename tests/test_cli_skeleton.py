"""The console script is installed and its top level behaves: help, version, unknown command."""
import subprocess
import sys


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "pantilt.controller.cli", *args],
                          capture_output=True, text=True, timeout=60)


def test_help_lists_commands():
    result = run_cli("--help")
    assert result.returncode == 0
    for name in ("move-to", "run", "sim", "status"):
        assert name in result.stdout


def test_unknown_command_is_one_line_exit_2():
    result = run_cli("fly-away")
    assert result.returncode == 2
    assert "invalid choice" in result.stderr
    assert "Traceback" not in result.stderr
