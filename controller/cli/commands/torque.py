"""`pantilt torque on|off`: switch the torque of both joints (on: holds where the head is now)."""
from __future__ import annotations

import argparse

from .common import add_bus_arguments, add_config_argument, load_head_config, simulated_note


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("state", choices=("on", "off"), help="on: hold the present position; off: limp")
    add_config_argument(parser)
    add_bus_arguments(parser)


def run(args: argparse.Namespace) -> int:
    from ...runtime.head import Head

    head = load_head_config(args)
    with Head.open(head) as api_head:   # torque only: closing leaves it as switched
        api_head.torque(args.state == "on")
    joints = ", ".join(f"{j.name} (ID {j.servo_id})" for j in head.joints)
    if simulated_note(head):
        print(simulated_note(head))
    print(f"torque {args.state}: {joints}")
    return 0
