"""`pantilt reboot ID`: reboot one servo, which clears a latched hardware error (torque comes back off)."""
from __future__ import annotations

import argparse

from .common import add_bus_arguments, add_config_argument, load_head_config, servo_id, simulated_note


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("servo_id", type=servo_id, metavar="ID", help="Dynamixel ID of the servo")
    add_config_argument(parser)
    add_bus_arguments(parser)


def run(args: argparse.Namespace) -> int:
    from ...runtime.session import open_head_bus

    head = load_head_config(args)
    with open_head_bus(head, start=False) as bus:
        bus.reboot(args.servo_id)
    if simulated_note(head):
        print(simulated_note(head))
    print(f"servo {args.servo_id} rebooted; its torque is off (`pantilt torque on` or a move enables it)")
    return 0
