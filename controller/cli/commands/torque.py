"""`pantilt torque on|off`: switch the torque of both joints (on: holds where the head is now)."""
from __future__ import annotations

import argparse

from . import remote
from .common import add_bus_arguments, add_config_argument, load_head_config, simulated_note
from .remote import add_remote_argument, check_local_flags


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("state", choices=("on", "off"), help="on: hold the present position; off: limp")
    add_config_argument(parser)
    add_bus_arguments(parser)
    add_remote_argument(parser)


def run(args: argparse.Namespace) -> int:
    check_local_flags(args)
    if args.remote:
        return remote.torque(args)
    from ...runtime.head import Head

    head = load_head_config(args)
    with Head.open(head) as api_head:   # torque only: closing leaves it as switched
        api_head.torque(args.state == "on")
    joints = ", ".join(f"{j.name} (ID {j.servo_id})" for j in head.joints)
    if simulated_note(head):
        print(simulated_note(head))
    print(f"torque {args.state}: {joints}")
    return 0
