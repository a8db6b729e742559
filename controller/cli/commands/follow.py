"""`pantilt follow`: steer the head live from newline-delimited JSON on standard input.

    detector | pantilt follow --sim
    {"pan": 10, "tilt": 5}              {"look_at": [1, 0.5, 0.2]}     {"quat": [1, 0, 0, 0]}
    {"by": {"pan": 2}}                  {"jog": {"pan": 5}, "timeout": 1.0}      {"stop": true}

One command a line (controller/live/commands.py), the latest one counts. A bad line gets one
warning with its line number and is skipped; the last good command stands (after the first ten
bad lines, a summary every 5 s: cli/bad_lines.py). A line is read within the bounds of
live/wire_json.py: at most MAX_LINE_BYTES, 8 levels of nesting, numbers a float holds. End of input: the head
settles on its last target, then the exit policy, exit 0. `--timeout S`: a silence of S seconds
stops the head (the next line moves it again).
"""
from __future__ import annotations

import argparse
import os
import select
import sys
import threading
import time

from ...errors import MotionError
from ...safe_text import printable
from ...settings.model import MAX_RATE_HZ
from ..bad_lines import BadLines
from . import remote
from .common import (
    add_bus_arguments,
    add_config_argument,
    add_trace_cap_argument,
    at_least,
    check_output_paths,
    control_rate_hz,
    load_head_config,
    simulated_note,
    trace_max_bytes,
    trace_outputs,
    warner,
)
from .remote import add_remote_argument, check_local_flags

MAX_LINE_BYTES = 65536      # a longer line is no command (and must not grow memory)
REFRESH_S = 0.1


def configure(parser: argparse.ArgumentParser) -> None:
    add_config_argument(parser)
    add_bus_arguments(parser)
    parser.add_argument("--rate", type=control_rate_hz, metavar="HZ",
                        help=f"control rate (default: the configuration's motion.control_rate_hz; at most "
                             f"{MAX_RATE_HZ:g})")
    parser.add_argument("--timeout", type=at_least(0.01, "s"), metavar="S",
                        help="stop the head when no line came for S seconds (default: hold the last target)")
    parser.add_argument("--trace", metavar="FILE.csv",
                        help="write one row per control tick (the usual columns plus pan_target,tilt_target)")
    add_trace_cap_argument(parser)
    add_remote_argument(parser)


def run(args: argparse.Namespace) -> int:
    from ...runtime.head import Head

    check_local_flags(args)
    if args.remote:   # the lines go to a head served on Zenoh, read and reported as here
        return remote.follow(args)
    head_config = load_head_config(args)
    max_bytes = trace_max_bytes(args)
    stdin_fd = _stdin_fd()
    check_output_paths(trace_outputs(args), [("configuration file", head_config.source)], port=head_config.bus.port)
    if simulated_note(head_config):
        print(simulated_note(head_config), flush=True)
    warn = warner("follow")
    head = Head(head_config, warn=warn, handle_signals=True)
    try:
        with head.follow(rate_hz=args.rate, trace=args.trace, trace_max_bytes=max_bytes) as live:
            reader = LineReader(live, warn, stdin_fd)
            reader.start()
            try:
                _follow(live, reader, args.timeout, head_config.motion.settle_timeout_s)
            finally:
                reader.close()
            state = live.state()
    finally:
        head.close()
    bad = f", {reader.bad} bad line{'s' * (reader.bad != 1)} skipped" if reader.bad else ""
    print(f"followed {reader.good} command{'s' * (reader.good != 1)}{bad}; settled at pan {state.pan_deg:.2f} deg, "
          f"tilt {state.tilt_deg:.2f} deg")
    return 0


class LineReader(threading.Thread):
    """Reads standard input line by line into the live session. Reads the file descriptor itself,
    polling, so `close()` ends the thread however long the input stays silent (a thread blocked in
    a buffered read would hold its lock through the interpreter's shutdown)."""

    def __init__(self, live, warn, fd: int | None = None):
        super().__init__(name="pantilt-follow-stdin")
        self.live, self.warn = live, warn
        self.fd = sys.stdin.fileno() if fd is None else fd
        self.good = self.bad = 0
        self.bad_lines = BadLines(warn)       # the first few warned one by one, then summarised
        self.last_line_s = time.monotonic()
        self.ended = threading.Event()
        self._closing = threading.Event()
        self._number = 0

    def close(self) -> None:
        self._closing.set()
        self.join()

    def run(self) -> None:
        try:
            for raw in self._lines():
                if not self._take(raw):
                    return
        except OSError as err:
            self.warn(f"stdin: {err.strerror or err}; treated as the end of input")
        finally:
            self.bad_lines.finish()
            self.ended.set()

    def _lines(self):
        """Complete lines (a last one without its newline too); an over-long line as b"" + its length."""
        pending = bytearray()
        too_long = False
        while not self._closing.is_set():
            ready, _, _ = select.select([self.fd], [], [], REFRESH_S)
            if not ready:
                continue
            chunk = os.read(self.fd, MAX_LINE_BYTES)
            if not chunk:
                break
            pending += chunk
            while True:
                end = pending.find(b"\n")
                if end < 0:
                    break
                line, pending = bytes(pending[:end]), pending[end + 1:]
                yield None if too_long else line
                too_long = False
            if len(pending) > MAX_LINE_BYTES:   # drop it as it comes: memory stays bounded
                too_long, pending = True, bytearray()
        if pending or too_long:
            yield None if too_long else bytes(pending)

    def _take(self, raw: bytes | None) -> bool:
        """One line into the session; False once the session has ended."""
        from ...errors import PantiltError
        from ...live.commands import CommandError, parse_command_text

        self._number += 1
        self.last_line_s = time.monotonic()
        if raw is None:
            self._skip(f"longer than {MAX_LINE_BYTES} bytes")
            return True
        text = raw.strip()
        if not text:
            return True
        try:   # bounded: size, nesting, numbers a float holds (live/wire_json.py)
            command = parse_command_text(text, max_bytes=MAX_LINE_BYTES)
        except CommandError as err:
            self._skip(str(err))
            return True
        except Exception as err:   # never the reader's end: the line is bad, the next one may be good
            self._skip(f"not a command ({type(err).__name__}: {err})")
            return True
        try:
            self.live.command(command)
        except CommandError as err:   # refused when taken (a pixel outside the picture, an unknown sky name)
            if not self.live.running:
                return False
            self._skip(str(err))
            return True
        except PantiltError:
            return False       # the session ended (a fault, a signal): the main thread reports it
        self.good += 1
        return True

    def _skip(self, problem: str) -> None:
        self.bad += 1
        self.bad_lines.bad(self._number, printable(problem))


def _stdin_fd() -> int:
    from ...errors import UsageError

    try:
        return sys.stdin.fileno()
    except (OSError, ValueError, AttributeError) as err:   # closed, or not a file (an embedding program's)
        raise UsageError(f"standard input cannot be read ({err}): pipe the commands into it") from None


def _follow(live, reader: LineReader, timeout_s: float | None, settle_timeout_s: float) -> None:
    """Until end of input: watch for a silence (--timeout) and draw the progress line; then settle."""
    from ..progress import LiveProgressLine

    progress = LiveProgressLine()
    silent = False
    while not reader.ended.wait(REFRESH_S):
        if not live.running:
            return       # it ended itself (a fault, a signal): close() raises it
        progress.draw(live.state(), reader.good, reader.bad)
        reader.bad_lines.poll()
        if timeout_s is not None:
            quiet_s = time.monotonic() - reader.last_line_s
            if quiet_s >= timeout_s and not silent:
                silent = True
                live.stop()
                reader.warn(f"no line for {timeout_s:g} s: stopping (the next line moves the head again)")
            elif quiet_s < timeout_s:
                silent = False
    _settle(live, progress, reader, settle_timeout_s)
    progress.finish()


def _settle(live, progress, reader: LineReader, settle_timeout_s: float) -> None:
    """End of input: the last target stays where it is now (a moving target stops moving) and the
    head settles there; MotionError when the read-back does not arrive within settle_timeout_s of
    the command coming to rest."""
    live.hold_target()
    resting_since_s = None
    while not live.wait_settled(REFRESH_S):
        if not live.running:
            return
        state = live.state()
        progress.draw(state, reader.good, reader.bad)
        if state.pan_dps == 0.0 and state.tilt_dps == 0.0 and state.mode in ("hold", "track"):
            resting_since_s = resting_since_s or time.monotonic()
            if time.monotonic() - resting_since_s > settle_timeout_s:
                raise MotionError(f"end of input: the head did not settle at pan {state.pan_cmd_deg:.2f} deg, "
                                  f"tilt {state.tilt_cmd_deg:.2f} deg within {settle_timeout_s:g} s (last read: "
                                  f"pan {state.pan_deg:.2f} deg, tilt {state.tilt_deg:.2f} deg)")
        else:
            resting_since_s = None
