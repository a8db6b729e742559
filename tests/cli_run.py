"""`pantilt ARGS` run in this test process through `main(argv)`, or as a real subprocess.

`run_in_process` gives what `subprocess.run(..., capture_output=True, text=True)` gives (returncode,
stdout, stderr) without starting an interpreter (~0.6 s each): the CLI's own code path from argv to
exit code, with argparse's SystemExit taken as the code. The tests that need a process of their
own (signals sent to it, the installed entry point, an exit on a signal) use `run_subprocess` and
are marked `contract`.
"""
from __future__ import annotations

import contextlib
import io
import os
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from typing import Callable

from pantilt.controller.cli import app

PANTILT_MODULE = [sys.executable, "-m", "pantilt.controller"]


@dataclass(frozen=True)
class CliResult:
    """What a finished `pantilt` run left: the same three fields as subprocess.CompletedProcess."""

    returncode: int
    stdout: str
    stderr: str


@contextlib.contextmanager
def _standard_input(text: str | None):
    """sys.stdin holding `text`, then at its end (None: an empty input, as `input=""` gives): a
    temporary file, so an input of any size is there at once (a pipe would hold only 64 KiB)."""
    with tempfile.TemporaryFile("w+", encoding="utf-8") as stdin:
        stdin.write(text or "")
        stdin.seek(0)
        saved, sys.stdin = sys.stdin, stdin
        try:
            yield
        finally:
            sys.stdin = saved


@contextlib.contextmanager
def _working_directory(path):
    if path is None:
        yield
        return
    saved = os.getcwd()
    os.chdir(path)
    try:
        yield
    finally:
        os.chdir(saved)


def run_in_process(*args: str, cwd=None, stdin: str | None = None) -> CliResult:
    """`pantilt *args` through `main(argv)`: its exit code and everything it printed."""
    out, err = io.StringIO(), io.StringIO()
    with _working_directory(cwd), _standard_input(stdin), \
            contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = app.main([str(arg) for arg in args])
        except SystemExit as exit_:        # argparse: --help, --version, a bad flag
            code = exit_.code if isinstance(exit_.code, int) else (0 if exit_.code is None else 1)
    result = CliResult(code, out.getvalue(), err.getvalue())
    assert "Traceback" not in result.stdout + result.stderr, result.stderr
    return result


def run_subprocess(*args: str, cwd=None, timeout: float = 120, **popen) -> subprocess.CompletedProcess:
    """`python -m pantilt.controller *args` in a process of its own (the contract tier)."""
    result = subprocess.run([*PANTILT_MODULE, *map(str, args)], capture_output=True, text=True,
                            timeout=timeout, cwd=cwd, **popen)
    assert "Traceback" not in result.stderr + result.stdout, result.stderr
    return result


def interrupt_when(args, ready: Callable[[], bool], deadline_s: float) -> CliResult:
    """`python -m pantilt.controller *args` in a process of its own, sent SIGINT (Ctrl-C) once
    `ready()` holds, it has ended, or `deadline_s` has passed (polled every 50 ms); what it left."""
    proc = subprocess.Popen([*PANTILT_MODULE, *map(str, args)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    try:
        deadline = time.monotonic() + deadline_s
        while time.monotonic() < deadline and proc.poll() is None:
            if ready():
                break
            time.sleep(0.05)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return CliResult(proc.returncode, out, err)
