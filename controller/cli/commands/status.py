"""`pantilt status [--json]`: each joint's servo: model, torque, angle, velocity, temperature,
voltage, hardware error status by name, operating mode, Bus Watchdog state, the servo's position
limits (in joint degrees), fault counters. Reads only; changes nothing. On the embedded emulator
(`port: sim`, --sim) a line on stderr says so, the words move-to prints (stdout keeps the table
or the JSON document).

Exit code 0 when both servos answer as configured and report no hardware error, 1 otherwise. An
expired watchdog and position limits that differ from the configuration are notes (the next move
clears the one and writes the other). With --json, a port that cannot be opened still prints a
document: `"ok": false` and the `error`.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import sys

from ...errors import PantiltError
from ..status_table import status_table
from . import remote
from .common import add_bus_arguments, add_config_argument, load_head_config, simulated_note
from .remote import add_remote_argument, check_local_flags


def configure(parser: argparse.ArgumentParser) -> None:
    add_config_argument(parser)
    add_bus_arguments(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON document instead of a table")
    add_remote_argument(parser)


def run(args: argparse.Namespace) -> int:
    check_local_flags(args)
    if args.remote:
        return remote.status(args)
    from ...runtime.head import Head

    head = load_head_config(args)
    if simulated_note(head):
        print(simulated_note(head), file=sys.stderr, flush=True)
    try:
        with Head.open(head) as api_head:
            status = api_head.status()
    except PantiltError as err:
        if args.json:   # a script reading stdout gets a document either way (the error line follows)
            print(json.dumps({"port": head.bus.port, "baud_rate": head.bus.baud_rate, "ok": False,
                              "error": str(err), "exit_code": err.exit_code}, indent=2))
        raise
    if args.json:
        document = {"port": status.port, "device": status.device, "baud_rate": status.baud_rate,
                    "ok": status.ok,
                    "servos": [dict(dataclasses.asdict(s), hardware_errors=list(s.hardware_errors))
                               for s in status.servos]}
        print(json.dumps(document, indent=2))
    else:
        where = f"sim ({status.device})" if status.port == "sim" else status.device
        print(f"bus {where} at {status.baud_rate} baud")
        print(status_table(status.servos))
    for problem in status.problems:
        print(f"pantilt status: {problem}", file=sys.stderr)
    for note in status.notes:
        print(f"pantilt status: note: {note}", file=sys.stderr)
    return 0 if status.ok else 1
