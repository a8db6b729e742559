"""`pantilt scan [--port PATH] [--baud B | --all-bauds]`: list the servos that answer (ID, model,
firmware, protocol) on Dynamixel Protocol 2.0 and 1.0, at one bit rate or at every one the
configuration accepts (a servo of unknown setup)."""
from __future__ import annotations

import argparse

from .common import add_bus_arguments, add_config_argument, load_head_config


def _baud(text: str) -> int:
    from pantilt.drivers.x_series import BAUD_RATES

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
    rates = parser.add_mutually_exclusive_group()
    rates.add_argument("--baud", type=_baud, metavar="B",
                       help="bit rate to scan at (default: the configured baud_rate)")
    rates.add_argument("--all-bauds", action="store_true",
                       help="scan at every bit rate a configuration accepts (about 1-5 s each)")


def _configured_ids(head) -> tuple[int, ...]:
    """The configuration's servo IDs: a Protocol 1.0 scan asks them again, patiently, if silent."""
    return tuple(joint.servo_id for joint in head.joints)


def run(args: argparse.Namespace) -> int:
    from pantilt.drivers.scan import scan, untried_baud_hint
    from pantilt.drivers.x_series import BAUD_RATES

    from ...runtime.sim_factory import device_for

    head = load_head_config(args)
    where = "the embedded simulated bus" if head.bus.port == "sim" else head.bus.port
    if args.all_bauds:
        total = 0
        for baud in BAUD_RATES:
            with device_for(head) as device:
                found = scan(device, baud, expected_ids=_configured_ids(head))
            total += len(found)
            if found:
                _print_found(found, where, baud)
            else:
                print(f"no servo answers on {where} at {baud} baud")
        if not total:
            print(f"no servo answers on {where} at any of {len(BAUD_RATES)} baud rates "
                  "(is the bus powered? the adapter wired to it?)")
        return 0 if total else 1
    baud = args.baud or head.bus.baud_rate
    with device_for(head) as device:
        found = scan(device, baud, expected_ids=_configured_ids(head))
    if not found:
        print(f"no servo answers on {where} at {baud} baud (wrong baud rate? {untried_baud_hint(baud)}, "
              "or --all-bauds)")
        return 1
    _print_found(found, where, baud)
    return 0


def _print_found(found, where: str, baud: int) -> None:
    print(f"{len(found)} servo{'s' if len(found) != 1 else ''} on {where} at {baud} baud")
    print(f"{'ID':<4}{'model':<14}{'model_number':<14}{'firmware':<10}protocol")
    for servo in found:
        print(f"{servo.servo_id:<4}{servo.model_name or '?':<14}{servo.model_number:<14}{servo.firmware:<10}"
              f"{servo.protocol}.0")
