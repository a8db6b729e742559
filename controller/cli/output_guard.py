"""stdout and stderr that never raise into a command: the head's motion must not depend on them.

A reader that went away (`pantilt move-to ... | true`, `| head -1`), a terminal that vanished
(an SSH session dropping) or a full disk under `> out.txt` make writes fail. The guarded stream
notes the first failure, drops what follows, and the CLI turns the loss into its exit code at the
end: 141 for a broken pipe (what a shell reports for a tool SIGPIPE ended, so `set -o pipefail`
scripts see the usual code), 1 for any other lost output, with one line on stderr if it still works.
"""
from __future__ import annotations

import contextlib
import errno
import io
import os
import sys
from typing import TextIO

from ..errors import EXIT_BROKEN_PIPE, EXIT_FAILURE


class GuardedStream:
    """A text stream whose write() and flush() never raise OSError; `lost` holds the first."""

    def __init__(self, stream: TextIO, name: str):
        self._stream, self.name = stream, name
        self.lost: OSError | None = None

    def write(self, text: str) -> int:
        if self.lost is None:
            try:
                return self._stream.write(text)
            except OSError as err:
                self._lose(err)
        return len(text)

    def flush(self) -> None:
        if self.lost is None:
            try:
                self._stream.flush()
            except OSError as err:
                self._lose(err)

    def _lose(self, err: OSError) -> None:
        self.lost = err
        # What is still buffered would fail again when the interpreter flushes at exit and print
        # "Exception ignored": let it go to /dev/null instead; the loss is already noted.
        with contextlib.suppress(OSError, ValueError, io.UnsupportedOperation, AttributeError):
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, self._stream.fileno())
            os.close(devnull)

    @property
    def broken_pipe(self) -> bool:
        return self.lost is not None and self.lost.errno == errno.EPIPE

    def __getattr__(self, name):    # isatty, fileno, encoding, ...: the wrapped stream's
        return getattr(self._stream, name)


@contextlib.contextmanager
def guarded_standard_streams():
    """sys.stdout and sys.stderr guarded while entered; yields (stdout, stderr) guards."""
    saved = sys.stdout, sys.stderr
    guards = GuardedStream(sys.stdout, "stdout"), GuardedStream(sys.stderr, "stderr")
    sys.stdout, sys.stderr = guards
    try:
        yield guards
    finally:
        for guard in guards:
            guard.flush()
        sys.stdout, sys.stderr = saved


def lost_output_exit_code(guards, code: int, prog: str) -> int:
    """`code` unless output was lost: then 141 (broken pipe) or 1, when `code` said success."""
    for guard in guards:
        guard.flush()
    lost = [g for g in guards if g.lost is not None]
    if not lost:
        return code
    if not any(g.broken_pipe for g in lost):
        _, stderr = guards
        for g in lost:
            stderr.write(f"{prog}: error: output to {g.name} lost: {g.lost.strerror or g.lost}\n")
        stderr.flush()
    if code != 0:
        return code
    return EXIT_BROKEN_PIPE if any(g.broken_pipe for g in lost) else EXIT_FAILURE
