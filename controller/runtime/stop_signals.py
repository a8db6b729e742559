"""The signals that stop pantilt, and what they do outside a move.

SIGINT (Ctrl-C), SIGTERM, SIGHUP (the terminal or SSH session went away) and SIGQUIT (Ctrl-\\)
all mean "stop": while a bus session is open and the caller asked for it (`Head.open(...,
handle_signals=True)`, which the CLI passes), `SignalLatch` turns each into a stop token's flag and
the head decelerates to rest within its limits before the exit policy is applied. A library user's
own handlers stay in place otherwise: pantilt installs none unless asked. Outside a session
(parsing flags, reading files, planning, printing), `StopSignals.raising()` makes each raise
`StopSignal`, a KeyboardInterrupt, so the command unwinds through its `finally` blocks and the CLI
prints one line. Either way the exit code is 128 + the signal number (130, 143, 129, 131), as a
shell reports a process the signal ended; SIGQUIT therefore dumps no core.
"""
from __future__ import annotations

import contextlib
import signal
import sys
import threading
from typing import Any

from .stop_token import StopToken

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


DEFER_S = 0.001     # a stop signal Python dropped (raised in a __del__ or a callback) is raised again this much later


class StopSignals:
    """Makes every stop signal raise `StopSignal` while `raising()` is entered (main thread only).

    Only the first one raises; later ones (a second Ctrl-C while the first is being reported) are
    ignored, so reporting the first cannot be cut short. `raised` is that first signal's number:
    an exception raised asynchronously can surface as another one (C code importing a module
    turns it into an ImportError), so the caller asks `raised`, not the exception's type.
    """

    def __init__(self):
        self.raised: int | None = None
        self._previous_alarm: Any = None      # SIGALRM's handler while a dropped stop signal waits
        self._previous_hook: Any = sys.unraisablehook

    def _handle(self, signum, _frame):
        if self.raised is None:
            self.raised = signum
            raise StopSignal(signum)

    def _unraisable(self, unraisable) -> None:
        """A StopSignal raised where Python prints "Exception ignored" and drops it (a `__del__`, a
        weakref or gc callback): raised again a millisecond later, in the code that was running."""
        if not isinstance(unraisable.exc_value, StopSignal):
            self._previous_hook(unraisable)
            return
        if self._previous_alarm is None:
            self._previous_alarm = signal.signal(signal.SIGALRM, self._raise_again)
        signal.setitimer(signal.ITIMER_REAL, DEFER_S)

    def _raise_again(self, _signum, _frame):
        self._alarm_off()
        raise StopSignal(self.raised or signal.SIGINT)

    def _alarm_off(self) -> None:
        if self._previous_alarm is not None:
            signal.setitimer(signal.ITIMER_REAL, 0.0)
            signal.signal(signal.SIGALRM, self._previous_alarm)
            self._previous_alarm = None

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
        self._previous_hook, sys.unraisablehook = sys.unraisablehook, self._unraisable
        old_mask = signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)
        try:
            yield self
        finally:
            waiting = self._previous_alarm is not None     # a dropped stop signal not raised again yet
            self._alarm_off()
            sys.unraisablehook = self._previous_hook
            if process_exits_after:
                signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
            else:
                for signum, old_handler in previous.items():
                    signal.signal(signum, old_handler)
                signal.pthread_sigmask(signal.SIG_SETMASK, old_mask)
            if waiting and sys.exc_info()[0] is None:     # the block must not end as if none came
                raise StopSignal(self.raised or signal.SIGINT)


class SignalLatch(StopToken):
    """A stop token that nests: while entered it also counts as set when the latch it nests in (or
    the caller's `token`) is. With `handle_signals` (main thread only) the stop signals set it
    while entered, their previous handlers back on exit; without, it installs nothing.

    An inner latch starts with a stop its outer one already has and hands its own to the outer
    one on exit. A session holding one from opening the bus to closing it (`session.py`) thus
    misses no signal between runs: the next run stops at once.
    """

    SIGNALS = STOP_SIGNALS
    # this thread's innermost entered latch: what a latch entered inside it nests in (a stop asked
    # of the outer one, by a handler or `Head.stop()` from another thread, reaches the loop's)
    _entered = threading.local()

    def __init__(self, *, handle_signals: bool = False, token: StopToken | None = None):
        super().__init__()
        self.handle_signals = handle_signals
        self._token = token
        self._previous: dict[int, Any] = {}
        self._outer: SignalLatch | None = None

    @property
    def is_set(self) -> bool:
        return (self._requested or self._signal_number is not None
                or (self._outer is not None and self._outer.is_set)
                or (self._token is not None and self._token.is_set))

    @property
    def signal_number(self) -> int | None:
        """The stop signal caught (or asked for), by this latch, the one it nests in or its token."""
        if self._signal_number is not None or self._requested:
            return self._signal_number
        for source in (self._outer, self._token):
            if source is not None and source.is_set:
                return source.signal_number
        return None

    @signal_number.setter
    def signal_number(self, value: int | None) -> None:   # compatibility: `latch.signal_number = n`
        self._signal_number = value

    def _handle(self, signum, _frame):
        self.set_signal(signum)

    def __enter__(self) -> "SignalLatch":
        self._outer = getattr(self._entered, "latch", None)
        if self.handle_signals and threading.current_thread() is threading.main_thread():
            for signum in handled_stop_signals():
                self._previous[signum] = signal.signal(signum, self._handle)
        self._entered.latch = self
        return self

    def __exit__(self, *exc) -> None:
        for signum, handler in self._previous.items():
            signal.signal(signum, handler)
        self._previous.clear()
        outer, self._outer = self._outer, None
        self._entered.latch = outer
        if outer is not None and not outer.is_set:
            if self._signal_number is not None:
                outer.set_signal(self._signal_number)
            elif self._requested:
                outer.stop()
