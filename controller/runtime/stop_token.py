"""Cancellation as an object, and why a run stopped.

`StopToken`: a request to stop, set from any thread (`stop()`, or `set_signal(n)` by a signal
handler the caller chose to install), read by the loop once per tick: the head decelerates within
its limits and the run raises `MotionInterrupted`. `Head.stop()` sets the token of the run under way;
`Head.move_to(..., stop=token)` runs on the caller's own token (the asyncio wrappers use one).

`StopReason`: `RunResult.stop_reason`, str-valued so that comparisons with the old strings
("done", "stopped by SIGINT") and the trace's `# stop:` words stay as they were; a fault's or a
refusal's message is `RunResult.stop_detail` (the trace prints `fault: <detail>`).
"""
from __future__ import annotations

import enum
import signal


class StopReason(str, enum.Enum):
    DONE = "done"
    STOPPING = "stopping"                  # a stop under way (a fault or a stop found mid-move)
    SIGINT = "stopped by SIGINT"
    SIGTERM = "stopped by SIGTERM"
    SIGHUP = "stopped by SIGHUP"
    SIGQUIT = "stopped by SIGQUIT"
    REQUESTED = "stopped on request"       # `Head.stop()`, a StopToken, an asyncio task cancelled
    INTERRUPTED = "stopped by KeyboardInterrupt"   # raised inside the loop (not by pantilt's handlers)
    FAULT = "fault"
    REFUSED = "refused"

    def __str__(self) -> str:
        return self.value

    @classmethod
    def for_signal(cls, signal_number: int) -> "StopReason":
        return cls(f"stopped by {signal.Signals(signal_number).name}")

    @classmethod
    def for_stop(cls, signal_number: int | None) -> "StopReason":
        """A stop asked for by a signal (its reason) or without one (REQUESTED)."""
        return cls.REQUESTED if signal_number is None else cls.for_signal(signal_number)


def stop_line(reason: StopReason, detail: str = "") -> str:
    """The words of the trace's `# stop:` line: `done`, `stopped by SIGINT`, `fault: <detail>`."""
    return f"{reason.value}: {detail}" if detail else reason.value


class StopToken:
    """A stop asked for: `stop()` (from any thread) or `set_signal(n)`; the first one counts.
    Plain attribute writes, each atomic in CPython: no lock to take in a signal handler."""

    def __init__(self) -> None:
        self._requested = False
        self._signal_number: int | None = None

    def stop(self) -> None:
        """Ask the run to stop (decelerate within the limits, then raise MotionInterrupted)."""
        if not self.is_set:
            self._requested = True

    def set_signal(self, signal_number: int) -> None:
        """Ask the run to stop as the stop signal `signal_number` would (its name in the messages)."""
        if not self.is_set:
            self._signal_number = int(signal_number)

    @property
    def is_set(self) -> bool:
        return self._requested or self._signal_number is not None

    @property
    def signal_number(self) -> int | None:
        """The stop signal asked for (None: none, or a stop without one)."""
        return self._signal_number

    def describe(self) -> str:
        """How the stop was asked for: the signal's name, or "stop requested"."""
        number = self.signal_number
        return "stop requested" if number is None else signal.Signals(number).name
