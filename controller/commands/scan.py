"""`pantilt scan [--port PATH] [--baud B]`: list the servos that answer (ID, model, firmware)."""
from __future__ import annotations

import argparse

from .common import add_bus_arguments, add_config_argument, load_head_config


def _baud(text: str) -> int:
    from ..config_file import BAUD_RATES

    try:
        value = int(text)
    except ValueError:
        value = None
    if value not in BAUD_RATES:
        raise argparse.ArgumentTypeError(
            f"expected one of {', '.join(str(b) for b in BAUD_RATES)}, got {text!r}")
    return value


def configure(parser: argparse.ArgumentParser) -> None:
    add_config_argument(parser)
    add_bus_arguments(parser)
    parser.add_argument("--baud", type=_baud, metavar="B",
                        help="bit rate to scan at (default: the configured baud_rate)")


def run(args: argparse.Namespace) -> int:
    from ...drivers.scan import scan, untried_baud_hint

    head = load_head_config(args)
    baud = args.baud or head.bus.baud_rate
    found = scan(head.bus.port, baud, head=head)
    where = "the embedded simulated bus" if head.bus.port == "sim" else head.bus.port
    if not found:
        print(f"no servo answers on {where} at {baud} baud (wrong baud rate? {untried_baud_hint(baud)})")
        return 1
    print(f"{len(found)} servo{'s' if len(found) != 1 else ''} on {where} at {baud} baud")
    print(f"{'ID':<4}{'model':<14}{'model_number':<14}firmware")
    for servo in found:
        print(f"{servo.servo_id:<4}{servo.model_name or '?':<14}{servo.model_number:<14}{servo.firmware}")
    return 0
