"""Options shared by several commands: --config, --port/--sim, number parsing for flags, and the
output files (--trace, --plot), checked before any bus is opened by runtime/output_paths.py (the
checks `Head` makes too)."""
from __future__ import annotations

import argparse
import math
import os
import sys
import threading
from typing import Callable

from ...runtime import output_paths
from ...runtime.output_paths import check_output_paths  # noqa: F401 - the commands' name for it
from ...settings import numbers
from ...settings.model import DEFAULT_HEAD, MAX_RATE_HZ, MIN_RATE_HZ, HeadConfig, speed_limit_problem


def add_config_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--config", metavar="FILE",
                        help="head configuration YAML (default: the packaged config/pantilt.yaml)")


def add_bus_arguments(parser: argparse.ArgumentParser) -> None:
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--port", metavar="PATH",
                       help="serial port or pty path, overriding the configured port")
    group.add_argument("--sim", action="store_true",
                       help="use the embedded simulated bus (same as port: sim)")


def load_head_config(args: argparse.Namespace) -> HeadConfig:
    """The configuration named by --config (or the packaged default), with --port/--sim applied."""
    path = getattr(args, "config", None)
    try:
        from ...settings.head_file import load_config, load_default_config
    except ImportError:  # the YAML reader is not there yet: built-in default
        head = DEFAULT_HEAD
    else:
        head = load_config(path) if path else load_default_config()
    port = "sim" if getattr(args, "sim", False) else getattr(args, "port", None)
    if port is not None:
        if not port.strip():   # `--port "$PORT"` with PORT unset: never fall back to the emulator
            from ...errors import UsageError

            raise UsageError(f"--port {port!r} is empty (an unset shell variable?); give the serial port "
                             f"or pty path, or --sim for the embedded simulated bus")
        head = head.with_bus(port=port)
    return head


SIMULATED_NOTE = "on the embedded simulated bus (port: sim), not a real head"


def simulated_note(head: HeadConfig) -> str:
    """A line saying the command runs on the embedded emulator ("" on a real port): a simulation
    must never be mistaken for a head that moved."""
    return f"pantilt: {SIMULATED_NOTE}" if head.bus.port == "sim" else ""
MIN_TRACE_MAX_MB = 0.01   # ~100 rows: smaller, and every few rows would rotate the file


def warner(command: str) -> Callable[[str], None]:
    """`warn(text)`: the line `pantilt COMMAND: warning: TEXT` on stderr, whole from any thread."""
    lock = threading.Lock()

    def warn(text: str) -> None:
        with lock:
            print(f"pantilt {command}: warning: {text}", file=sys.stderr, flush=True)
    return warn


def add_trace_cap_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--trace-max-mb", type=at_least(MIN_TRACE_MAX_MB, "MB"), metavar="MB",
                        help="cap the trace at MB megabytes: then it moves to FILE.csv.1 and starts "
                             "again (at most two files; for loop: forever)")


def trace_max_bytes(args: argparse.Namespace) -> int | None:
    """--trace-max-mb in bytes (None: no cap); UsageError when given without --trace."""
    from ...errors import UsageError

    if args.trace_max_mb is None:
        return None
    if not args.trace:
        raise UsageError("--trace-max-mb caps a trace: give --trace FILE.csv too")
    return int(args.trace_max_mb * 1e6)


def trace_outputs(args: argparse.Namespace) -> list[tuple[str, str | None]]:
    """(flag, path) of the trace files a command may write: FILE.csv, and FILE.csv.1 when capped."""
    return [(flag, None if path is None else os.fspath(path)) for flag, path in
            output_paths.trace_outputs("--trace", args.trace, getattr(args, "trace_max_mb", None) is not None)]


def finite_float(text: str) -> float:
    """argparse type: a finite float ('nan' and 'inf' rejected)."""
    return _flag_number(text, numbers.FINITE)


def servo_id(text: str) -> int:
    """A Dynamixel ID flag or argument: 0..252."""
    try:
        value = int(text)
    except ValueError:
        value = -1
    if not 0 <= value <= 252:
        raise argparse.ArgumentTypeError(f"expected a servo ID 0..252, got {text!r}")
    return value


def positive_float(text: str) -> float:
    """argparse type: a finite float > 0."""
    return _flag_number(text, numbers.POSITIVE)


def positive_float_or_inf(text: str) -> float:
    """argparse type: a float > 0, or 'inf' (no acceleration limit)."""
    return _flag_number(text, numbers.POSITIVE_OR_INF)


class at_least:  # noqa: N801 - an argparse type, named like the functions beside it
    """argparse type: a number > 0 within `minimum`..`maximum` (config.py's bounds: the same as in
    the configuration and the sequence files), or 'inf' when `allow_inf`."""

    def __init__(self, minimum: float, unit: str, *, allow_inf: bool = False, maximum: float = math.inf):
        self.rule = numbers.positive_within(minimum, maximum, unit, allow_inf=allow_inf)

    def __call__(self, text: str) -> float:
        return _flag_number(text, self.rule)


def check_speed_flag(head: HeadConfig, flag: str, speed_dps: float | None) -> None:
    """UsageError for a speed flag above the slowest joint's max_velocity_dps: the rule (and the
    words) of the configuration's motion.speed_dps and of a sequence file's `speed:`."""
    from ...errors import UsageError

    problem = speed_limit_problem(head, flag, speed_dps) if speed_dps is not None else None
    if problem:
        raise UsageError(problem)


def _flag_number(text: str, rule: numbers.Rule) -> float:
    """The flag's value when it keeps `rule` (settings/numbers.py), in the flags' words."""
    try:
        if "_" in text:   # float() takes "1_0" as 10; YAML and a typo's reader do not
            raise ValueError(text)
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    problem = rule.problem(value)
    if problem is not None:
        raise argparse.ArgumentTypeError(numbers.flag_words(problem, rule, text))
    return value


def control_rate_hz(text: str) -> float:
    """argparse type: a control rate in Hz, MIN_RATE_HZ..MAX_RATE_HZ."""
    value = at_least(MIN_RATE_HZ, "Hz")(text)
    if value > MAX_RATE_HZ:
        raise argparse.ArgumentTypeError(
            f"{text} Hz is above {MAX_RATE_HZ:g} Hz, the fastest a bus can stream two servos")
    return value


def dry_run_start_deg(head: HeadConfig, args: argparse.Namespace) -> tuple[float, float]:
    """--from-pan/--from-tilt (default 0, 0); a given flag is checked against its joint's limits."""
    from ...errors import UsageError

    start = []
    for flag, value, joint in (("--from-pan", args.from_pan, head.pan), ("--from-tilt", args.from_tilt, head.tilt)):
        if value is None and not joint.contains(0.0):
            where = head.where(f"joints.{joint.name}.{'min_deg' if joint.min_deg > 0 else 'max_deg'}")
            raise UsageError(f"a dry run starts at {joint.name} 0 deg, outside the {joint.name} limits "
                             f"{joint.min_deg:g}..{joint.max_deg:g} deg" + (f" ({where})" if where else "")
                             + f"; give the start with {flag} DEG")
        if value is None:
            start.append(0.0)
            continue
        if not joint.contains(value):
            where = f" ({head.source})" if head.source else ""
            raise UsageError(f"{flag} {value:g} deg is outside the {joint.name} limits "
                             f"{joint.min_deg:g}..{joint.max_deg:g} deg{where}")
        start.append(value)
    return start[0], start[1]


def load_sited_head_config(args):
    """The head configuration of a sky command (`track`, `sky check`): it must say where the head
    stands (`site:`), and the sky libraries must be installed; one clear line otherwise."""
    from ...sky.elements import SkyError
    from ...sky.libraries import require_sky_libraries

    require_sky_libraries()
    head = load_head_config(args)
    if head.site is None:
        raise SkyError(f"no site: add `site: {{latitude_deg: ..., longitude_deg: ..., height_m: ...}}` to "
                       f"{head.source or 'the head configuration (--config FILE)'}; see docs/sky.md")
    return head

