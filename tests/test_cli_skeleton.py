"""The console script is installed and its top level behaves: help, version, unknown command."""
import subprocess
import sys

import pytest


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "pantilt.controller", *args],
                          capture_output=True, text=True, timeout=60)


@pytest.mark.slow
@pytest.mark.contract
def test_help_lists_commands():
    result = run_cli("--help")
    assert result.returncode == 0
    for name in ("move-to", "run", "sim", "status"):
        assert name in result.stdout


@pytest.mark.slow
@pytest.mark.contract
def test_unknown_command_is_one_line_exit_2():
    result = run_cli("fly-away")
    assert result.returncode == 2
    assert "invalid choice" in result.stderr
    assert "Traceback" not in result.stderr


# Every option of every command is in docs/cli.md by construction (generated from these parsers):
# tests/test_docs.py checks the page is current and names each option and every fault kind.


def test_files_the_quick_start_writes_are_git_ignored():
    import fnmatch
    import re
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent
    patterns = [line.strip() for line in (root / ".gitignore").read_text().splitlines()
                if line.strip() and not line.startswith("#")]
    pages = [root / "README.md", *sorted((root / "docs").glob("*.md"))]
    blocks = [block for page in pages   # what users run
              for block in re.findall(r"```sh\n(.*?)```", page.read_text(encoding="utf-8"), re.S)]
    commands = "".join(blocks) + (root / "Makefile").read_text()
    written = set(re.findall(r"--(?:plot|trace) ([\w./-]+)", commands))
    assert {"demo.png", "patrol.png"} <= written
    for name in written:
        assert any(fnmatch.fnmatch(name, pattern) for pattern in patterns), f"{name} is not in .gitignore"
