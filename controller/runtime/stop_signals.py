"""The signals that stop pantilt, and what they do outside a move.

SIGINT (Ctrl-C), SIGTERM, SIGHUP (the terminal or SSH session went away) and SIGQUIT (Ctrl-\\)
all mean "stop": while a bus session is open, `control_loop.SignalLatch` turns each into a flag and
the head decelerates to rest within its limits before the exit policy is applied. Outside a session
(parsing flags, reading files, planning, printing), `StopSignals.raising()` makes each raise
`StopSignal`, a KeyboardInterrupt, so the command unwinds through its `finally` blocks and the CLI
prints one line. Either way the exit code is 128 + the signal number (130, 143, 129, 131), as a
shell reports a process the signal ended; SIGQUIT therefore dumps no core.
"""
from __future__ import annotations

import contextlib
import signal
import threading

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP, signal.SIGQUIT)


def handled_stop_signals() -> tuple[int, ...]:
    """The stop signals pantilt takes: all but a SIGHUP ignored by whoever started it (`nohup`
    asks for the command to outlive its terminal, and so it does)."""
    return tuple(signum for signum in STOP_SIGNALS
                 if not (signum == signal.SIGHUP and signal.getsignal(signum) == signal.SIG_IGN))


def exit_code_for(signal_number: int) -> int:
    return 128 + int(signal_number)


def signal_name(signal_number: int) -> str:
    return signal.Signals(signal_number).name


class StopSignal(KeyboardInterrupt):
    """A stop signal that arrived outside a bus session (nothing was being streamed)."""

    def __init__(self, signal_number: int):
        self.signal_number = signal_number
        super().__init__(signal_name(signal_number))


class StopSignals:
    """Makes every stop signal raise `StopSignal` while `raising()` is entered (main thread only).

    Only the first one raises; later ones (a second Ctrl-C while the first is being reported) are
    ignored, so reporting the first cannot be cut short. `raised` is that first signal's number:
    an exception raised asynchronously can surface as another one (C code importing a module
    turns it into an ImportError), so the caller asks `raised`, not the exception's type.
    """

    def __init__(self):
        self.raised: int | None = None

    def _handle(self, signum, _frame):
        if self.raised is None:
            self.raised = signum
            raise StopSignal(signum)

    @contextlib.contextmanager
    def raising(self, process_exits_after: bool = False):
        """None of the stop signals is blocked while entered (a parent may have blocked them; one
        already pending is delivered at once).

        On leaving, the previous handlers come back; or, with `process_exits_after` (the `pantilt`
        program itself), the stop signals stay blocked: the command's work and its exit code are
        settled, and a signal in the last moments of the process's exit must not end it the
        default way, without a word, instead."""
        if threading.current_thread() is not threading.main_thread():
            yield self
            return
        previous = {signum: signal.signal(signum, self._handle) for signum in handled_stop_signals()}
        old_mask = signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)
        try:
            yield self
        finally:
            if process_exits_after:
                signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
            else:
                for signum, old_handler in previous.items():
                    signal.signal(signum, old_handler)
                signal.pthread_sigmask(signal.SIG_SETMASK, old_mask)
