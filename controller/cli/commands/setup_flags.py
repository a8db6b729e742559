"""The flags `pantilt setup` and `pantilt calibrate` share: finding the range from the mechanical
stops (controller/setup/find_limits.py)."""
from __future__ import annotations

import argparse

MAX_CURRENT_CAP_MA = 2000.0     # above an XM430's stall current (2.3 A at 12 V) is no cap at all
DEFAULT_CURRENT_CAP_MA = 300.0
MAX_TORQUE_CAP_PERCENT = 80.0   # Protocol 1.0: a share of the servo's maximum torque
DEFAULT_TORQUE_CAP_PERCENT = 30.0


def _current_ma(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not 10.0 <= value <= MAX_CURRENT_CAP_MA:
        raise argparse.ArgumentTypeError(f"expected a current 10..{MAX_CURRENT_CAP_MA:g} mA, got {text!r}")
    return value


def _torque_percent(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not 1.0 <= value <= MAX_TORQUE_CAP_PERCENT:
        raise argparse.ArgumentTypeError(f"expected a share of the servo's torque 1..{MAX_TORQUE_CAP_PERCENT:g} %, "
                                         f"got {text!r}")
    return value


def add_find_limits_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--find-limits", action="store_true",
                        help="find the range from the mechanical stops: a slow move at limited current (X-series with "
                             "a current sensor) or torque (AX, MX on Protocol 1.0) into each (keep clear of the head) "
                             "instead of by hand")
    parser.add_argument("--max-current-ma", type=_current_ma, default=DEFAULT_CURRENT_CAP_MA, metavar="MA",
                        help="with --find-limits: the most current a servo may draw pushing into a stop "
                             f"(Goal Current and Current Limit; default {DEFAULT_CURRENT_CAP_MA:g})")
    parser.add_argument("--max-torque-percent", type=_torque_percent, default=DEFAULT_TORQUE_CAP_PERCENT,
                        metavar="PCT",
                        help="with --find-limits on Protocol 1.0 servos: the most torque a servo may push a stop "
                             "with, in %% of its maximum (Torque Limit and Max Torque; default "
                             f"{DEFAULT_TORQUE_CAP_PERCENT:g})")


def stop_search(args: argparse.Namespace):
    """The StopSearch of --find-limits (None without it)."""
    if not args.find_limits:
        return None
    from ...setup.find_limits import StopSearch

    return StopSearch(current_cap_ma=args.max_current_ma, torque_cap_percent=args.max_torque_percent)
