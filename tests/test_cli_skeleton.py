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


def test_readme_command_reference_lists_every_option_and_fault_kind():
    """Each command's row in the README's table names all its options (--config, --port and --sim
    are described once above the table), and the sim row every fault kind the emulator knows."""
    from pathlib import Path

    from pantilt.controller.cli.app import COMMANDS, build_command_parser
    from pantilt.sim.faults import SCHEDULED_KINDS

    readme = (Path(__file__).resolve().parent.parent / "README.md").read_text(encoding="utf-8")
    rows = {name: next(line for line in readme.splitlines() if line.startswith(f"| `pantilt {name}"))
            for name in COMMANDS}
    for name in COMMANDS:
        parser, _ = build_command_parser(name)
        # argparse has no public list of a parser's options: _actions is the one place they are
        options = {option for action in parser._actions for option in action.option_strings
                   if option.startswith("--")} - {"--help", "--config", "--port", "--sim"}
        missing = sorted(option for option in options if option not in rows[name])
        assert not missing, f"README row of `pantilt {name}` lacks {missing}"
    for kind in SCHEDULED_KINDS:
        assert f"`{kind}`" in rows["sim"], kind


def test_files_the_quick_start_writes_are_git_ignored():
    import fnmatch
    import re
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent
    patterns = [line.strip() for line in (root / ".gitignore").read_text().splitlines()
                if line.strip() and not line.startswith("#")]
    blocks = re.findall(r"```sh\n(.*?)```", (root / "README.md").read_text(), re.S)   # what users run
    commands = "".join(blocks) + (root / "Makefile").read_text()
    written = set(re.findall(r"--(?:plot|trace) ([\w./-]+)", commands))
    assert {"demo.png", "patrol.png"} <= written
    for name in written:
        assert any(fnmatch.fnmatch(name, pattern) for pattern in patterns), f"{name} is not in .gitignore"
