"""`pantilt scan [--port PATH] [--baud B | --all-bauds] [--ids 1-20]`: list the servos that answer
(ID, model, firmware, protocol) on Dynamixel Protocol 2.0 and 1.0, at one bit rate or at every one
the configuration accepts (a servo of unknown setup), among every ID or the ones given."""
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


SCAN_IDS = range(0, 254)     # drivers.scan.PROTOCOL1_IDS, 0..253 (not imported: it loads the SDK)


def _ids(text: str) -> tuple[int, ...]:
    """`--ids`: '1-20', '1,2,5' or both ('1-3,7'), each ID in SCAN_IDS; sorted, without repeats."""
    wanted: set[int] = set()
    try:
        for part in text.split(","):
            low, dash, high = part.strip().partition("-")
            first, last = int(low), int(high if dash else low)
            if not (SCAN_IDS[0] <= first <= last <= SCAN_IDS[-1]):
                raise ValueError(part)
            wanted.update(range(first, last + 1))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected servo IDs {SCAN_IDS[0]}..{SCAN_IDS[-1]} as a range or a list (1-20, 1,2,5), got {text!r}"
        ) from None
    return tuple(sorted(wanted))


def configure(parser: argparse.ArgumentParser) -> None:
    add_config_argument(parser)
    add_bus_arguments(parser)
    rates = parser.add_mutually_exclusive_group()
    rates.add_argument("--baud", type=_baud, metavar="B",
                       help="bit rate to scan at (default: the configured baud_rate)")
    rates.add_argument("--all-bauds", action="store_true",
                       help="scan at every bit rate a configuration accepts (about 1-5 s each)")
    parser.add_argument("--ids", type=_ids, metavar="IDS",
                        help="only these servo IDs: a range, a list or both (1-20, 1,2,5, 1-3,7; default: "
                             f"all, {SCAN_IDS[0]}..{SCAN_IDS[-1]}); a Protocol 1.0 scan pings each ID, so a short "
                             "range is much faster there")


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
                found = scan(device, baud, expected_ids=_configured_ids(head), ids=args.ids)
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
        found = scan(device, baud, expected_ids=_configured_ids(head), ids=args.ids)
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
