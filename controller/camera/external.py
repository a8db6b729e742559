"""A detector program (`pantilt track --detector CMD`): another process reads the camera itself (a
neural detector, say) and prints one JSON object a line on its stdout:

    {"pixel": [u, v], "age_s": 0.08}     the target's pixel, seen age_s ago (optional, default 0);
                                         optional "size_px", "confidence" (0..1), "label"
    {"lost": true}                       the target is out of sight

It runs from an argv, or a CMD string split into words the way a shell would (`command_argv`;
no shell runs it). A line longer than MAX_LINE_BYTES, or that is not one of these, is
counted and named (`bad_lines`, `last_bad`) and skipped; the program's end, whatever its status, is
a CameraError naming it, its exit status and its last stderr line.
"""
from __future__ import annotations

import collections
import contextlib
import json
import math
import os
import shlex
import signal
import subprocess
import threading
import time
from typing import IO, Callable, Sequence

from ..errors import CameraError, UsageError
from ..safe_text import brief_repr, printable
from .detect import Detection

MAX_LINE_BYTES = 4096
STDERR_LINES_KEPT = 5
STOP_TIMEOUT_S = 5.0     # after SIGTERM, before SIGKILL


class ExternalDetector:
    """The detector program `argv`, started at once; a context manager, `close()` idempotent.

    `detect(image=None)` is the newest state: the last detection (its `capture_s` = when its line
    arrived minus its age_s, on `clock`) or None once lost. `next_report(after, timeout_s)` waits for
    a line newer than the `after`-th.
    """

    label = "detector"

    def __init__(self, argv: Sequence[str] | str, *, clock: Callable[[], float] = time.monotonic):
        argv = command_argv(argv) if isinstance(argv, str) else argv
        if not argv or not all(isinstance(a, str) for a in argv):
            raise UsageError(f"--detector {brief_repr(argv)}: give the program and its arguments")
        self.argv = list(argv)
        self.name = f"detector {printable(shlex.join(self.argv))}"
        self._clock = clock
        self._condition = threading.Condition()
        self._latest: Detection | None = None
        self.reports = 0                     # good lines so far
        self.bad_lines = 0
        self.last_bad: str | None = None     # "line N: what was wrong"
        self._stderr_tail: collections.deque[str] = collections.deque(maxlen=STDERR_LINES_KEPT)
        self._ended: str | None = None
        try:
            self._process = subprocess.Popen(self.argv, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                             stderr=subprocess.PIPE, start_new_session=True)   # its group: see close
        except OSError as err:
            raise UsageError(f"{self.name}: cannot be started: {err.strerror or err}") from err
        assert self._process.stdout is not None and self._process.stderr is not None
        self._threads = [threading.Thread(target=self._read_stdout, args=(self._process.stdout,), daemon=True,
                                          name=f"pantilt {self.name} stdout"),
                         threading.Thread(target=self._read_stderr, args=(self._process.stderr,), daemon=True,
                                          name=f"pantilt {self.name} stderr")]
        for thread in self._threads:
            thread.start()

    def __enter__(self) -> ExternalDetector:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def detect(self, image=None) -> Detection | None:
        """The newest detection (None: none yet, or lost since); CameraError once the program has ended."""
        with self._condition:
            if self._ended is not None:
                raise CameraError(self._ended)
            return self._latest

    def next_report(self, after: int, timeout_s: float) -> tuple[int, Detection | None]:
        """(number of good lines so far, the newest state) once more than `after` good lines came;
        TimeoutError after `timeout_s`; CameraError when the program ended first."""
        give_up_s = self._clock() + timeout_s
        with self._condition:
            while self.reports <= after:
                if self._ended is not None:
                    raise CameraError(self._ended)
                left_s = give_up_s - self._clock()
                if left_s <= 0:
                    raise TimeoutError(f"{self.name}: no line within {timeout_s:g} s")
                self._condition.wait(left_s)
            return self.reports, self._latest

    def close(self) -> None:
        """Stop the program and what it started (its process group: SIGTERM, then SIGKILL after
        STOP_TIMEOUT_S; a shell's children would otherwise hold its stdout open) and its readers."""
        if self._process.poll() is None:
            self._signal_group(signal.SIGTERM)
            try:
                self._process.wait(STOP_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                self._signal_group(signal.SIGKILL)
                self._process.wait()
        for thread in self._threads:
            thread.join(STOP_TIMEOUT_S)
            if thread.is_alive():             # the program ended, something it started holds the pipe
                self._signal_group(signal.SIGKILL)
                thread.join()
        for stream in (self._process.stdout, self._process.stderr):
            if stream is not None:
                stream.close()

    def _signal_group(self, number: int) -> None:
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(self._process.pid, number)

    def _read_stdout(self, stream: IO[bytes]) -> None:
        number = 0
        while True:
            line = stream.readline(MAX_LINE_BYTES + 1)
            if not line:
                break
            number += 1
            if len(line) > MAX_LINE_BYTES and not line.endswith(b"\n"):
                while line and not line.endswith(b"\n"):     # skip the rest of it, bounded reads
                    line = stream.readline(MAX_LINE_BYTES + 1)
                self._bad(number, f"longer than {MAX_LINE_BYTES} bytes")
                continue
            if not line.strip():
                continue
            arrived_s = self._clock()
            try:
                detection = parse_report(line, arrived_s, self.label)
            except ValueError as err:
                self._bad(number, str(err))
                continue
            with self._condition:
                self._latest = detection
                self.reports += 1
                self._condition.notify_all()
        status = self._process.wait()
        self._threads[1].join(STOP_TIMEOUT_S)        # its last stderr line, for the message
        last = f"; its last words: {self._stderr_tail[-1]}" if self._stderr_tail else ""
        with self._condition:
            self._ended = f"{self.name}: the program ended (exit status {status}){last}"
            self._condition.notify_all()

    def _read_stderr(self, stream: IO[bytes]) -> None:
        while True:
            line = stream.readline(MAX_LINE_BYTES)
            if not line:
                break
            text = printable(line.decode("utf-8", "replace").rstrip("\n"))
            if text.strip():
                with self._condition:
                    self._stderr_tail.append(text[:200])

    def _bad(self, number: int, problem: str) -> None:
        with self._condition:
            self.bad_lines += 1
            self.last_bad = f"line {number}: {problem}"


def command_argv(command: str) -> list[str]:
    """The argv of a CMD string, split as a POSIX shell would split words (no shell runs it: no
    pipes, no variables); UsageError naming it when its quotes do not balance or it is empty."""
    try:
        argv = shlex.split(command)
    except ValueError as err:
        raise UsageError(f"--detector {brief_repr(command)}: {err}") from err
    if not argv:
        raise UsageError(f"--detector {brief_repr(command)}: give the program and its arguments")
    return argv


def parse_report(line: bytes, arrived_s: float, label: str = "detector") -> Detection | None:
    """The Detection of one NDJSON line (None for {"lost": true}); ValueError saying what is wrong."""
    try:
        report = json.loads(line)
    except (ValueError, RecursionError) as err:
        raise ValueError("not JSON") from err
    if not isinstance(report, dict):
        raise ValueError("not a JSON object")
    if report.get("lost") is True and "pixel" not in report:
        return None
    pixel = report.get("pixel")
    if not (isinstance(pixel, list) and len(pixel) == 2 and all(_is_number(p) for p in pixel)):
        raise ValueError('expected {"pixel": [u, v], "age_s": S} or {"lost": true}')
    age_s = report.get("age_s", 0.0)
    if not _is_number(age_s) or age_s < 0:
        raise ValueError(f"age_s {brief_repr(age_s)} is not a number of seconds >= 0")
    size_px, confidence = report.get("size_px", 0.0), report.get("confidence", 1.0)
    if not _is_number(size_px) or not _is_number(confidence):
        raise ValueError("size_px and confidence must be numbers")
    name = report.get("label", label)
    return Detection(float(pixel[0]), float(pixel[1]), float(size_px), float(confidence),
                     printable(str(name))[:40], (), arrived_s - float(age_s))


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
