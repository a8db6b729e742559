"""`pantilt heads`: the served heads that answer (under --prefix), with their state."""
from __future__ import annotations

import argparse
import json

from .remote import add_network_arguments, network_options


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--timeout", type=float, default=2.0, metavar="S",
                        help="how long to wait for answers (default 2 s)")
    parser.add_argument("--json", action="store_true", help="one JSON document per head, one a line")
    add_network_arguments(parser)


def run(args: argparse.Namespace) -> int:
    from ...errors import UsageError
    from ...network.remote import list_heads
    from ...network.zenoh_setup import open_session

    if not 0 < args.timeout <= 60:
        raise UsageError(f"--timeout {args.timeout:g}: give more than 0 and at most 60 s")
    options = network_options(args)
    session = open_session(options, serving=False)
    try:
        heads = list_heads(session, options.prefix, args.timeout)
    finally:
        session.close()
    for head in heads:
        if args.json:
            print(json.dumps(head))
            continue
        state = head.get("state", {})
        where = "sim" if head.get("simulated") else head.get("port")
        pose = (f"pan {state['pan']:.2f} deg, tilt {state['tilt']:.2f} deg"
                if isinstance(state.get("pan"), (int, float)) and isinstance(state.get("tilt"), (int, float))
                else "pose unknown")
        print(f"{head['name']}: {pose}, {state.get('mode', 'off')}"
              f"{', settled' if state.get('settled') else ''}, torque {'on' if state.get('torque') else 'off'}"
              f" ({where})")
    if not heads and not args.json:
        print(f"no head answers under {options.prefix}/*/ (scouting is off: give --connect ENDPOINT)")
    return 0 if heads else 1
