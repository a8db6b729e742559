"""Options shared by several commands: --config, --port/--sim, and number parsing for flags."""
from __future__ import annotations

import argparse
import math

from ..config import DEFAULT_HEAD, HeadConfig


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
        from ..config_file import load_config, load_default_config
    except ImportError:  # the YAML reader is not there yet: built-in default
        head = DEFAULT_HEAD
    else:
        head = load_config(path) if path else load_default_config()
    port = "sim" if getattr(args, "sim", False) else getattr(args, "port", None)
    if port:
        head = head.with_bus(port=port)
    return head


def finite_float(text: str) -> float:
    """argparse type: a finite float ('nan' and 'inf' rejected)."""
    value = _parse_float(text)
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def positive_float(text: str) -> float:
    """argparse type: a finite float > 0."""
    value = finite_float(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {text!r}")
    return value


def positive_float_or_inf(text: str) -> float:
    """argparse type: a float > 0, or 'inf' (no acceleration limit)."""
    value = _parse_float(text)
    if math.isnan(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"expected a number > 0 or 'inf', got {text!r}")
    return value


def _parse_float(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None


MAX_CONTROL_RATE_HZ = 1000.0   # a Dynamixel bus cannot stream two servos faster (same cap as sequences)


def control_rate_hz(text: str) -> float:
    """argparse type: a control rate in Hz, > 0 and at most MAX_CONTROL_RATE_HZ."""
    value = positive_float(text)
    if value > MAX_CONTROL_RATE_HZ:
        raise argparse.ArgumentTypeError(
            f"{text} Hz is above {MAX_CONTROL_RATE_HZ:g} Hz, the fastest a bus can stream two servos")
    return value


def dry_run_start_deg(head: HeadConfig, args: argparse.Namespace) -> tuple[float, float]:
    """--from-pan/--from-tilt (default 0, 0); a given flag is checked against its joint's limits."""
    from ..errors import UsageError

    start = []
    for flag, value, joint in (("--from-pan", args.from_pan, head.pan), ("--from-tilt", args.from_tilt, head.tilt)):
        if value is None:
            start.append(0.0)
            continue
        if not joint.contains(value):
            where = f" ({head.source})" if head.source else ""
            raise UsageError(f"{flag} {value:g} deg is outside the {joint.name} limits "
                             f"{joint.min_deg:g}..{joint.max_deg:g} deg{where}")
        start.append(value)
    return start[0], start[1]
