"""`pantilt status [--json]`: each joint's servo: model, torque, angle, velocity, temperature,
voltage, hardware error status by name, operating mode, Bus Watchdog state, the servo's position
limits (in joint degrees), fault counters. Reads only; changes nothing.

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
from .common import add_bus_arguments, add_config_argument, load_head_config


def configure(parser: argparse.ArgumentParser) -> None:
    add_config_argument(parser)
    add_bus_arguments(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON document instead of a table")


def run(args: argparse.Namespace) -> int:
    from ...runtime.session import open_head_bus

    head = load_head_config(args)
    try:
        with open_head_bus(head, start=False) as bus:
            statuses = bus.status()
            port = bus.port_path
    except PantiltError as err:
        if args.json:   # a script reading stdout gets a document either way (the error line follows)
            print(json.dumps({"port": head.bus.port, "baud_rate": head.bus.baud_rate, "ok": False,
                              "error": str(err), "exit_code": err.exit_code}, indent=2))
        raise
    problems = [_problem(s) for s in statuses if _problem(s)]
    if args.json:
        document = {"port": head.bus.port, "device": port, "baud_rate": head.bus.baud_rate,
                    "ok": not problems,
                    "servos": [dict(dataclasses.asdict(s), hardware_errors=list(s.hardware_errors))
                               for s in statuses]}
        print(json.dumps(document, indent=2))
    else:
        where = f"sim ({port})" if head.bus.port == "sim" else port
        print(f"bus {where} at {head.bus.baud_rate} baud")
        print(_table(statuses))
    for problem in problems:
        print(f"pantilt status: {problem}", file=sys.stderr)
    for note in (_note(s, head) for s in statuses):
        if note:
            print(f"pantilt status: note: {note}", file=sys.stderr)
    return 1 if problems else 0


def _note(s, head) -> str | None:
    if not s.answering or not s.model_ok:
        return None
    if s.watchdog == "expired":
        return (f"servo {s.servo_id} ({s.joint}): its Bus Watchdog expired (a controller stopped streaming "
                f"to it); it refuses goals until cleared, which the next move or `pantilt torque on` does")
    joint = head.pan if s.joint == "pan" else head.tilt
    low, high = s.position_limits_deg
    if abs(low - joint.min_deg) > 0.1 or abs(high - joint.max_deg) > 0.1:
        return (f"servo {s.servo_id} ({s.joint}): its position limits {low:g}..{high:g} deg differ from the "
                f"configured {joint.min_deg:g}..{joint.max_deg:g} deg; the next move writes them")
    return None


def _problem(s) -> str | None:
    if not s.answering:
        return f"servo {s.servo_id} ({s.joint}) does not answer"
    if not s.model_ok:
        return (f"servo {s.servo_id} ({s.joint}) is {s.reported_model or f'model number {s.model_number}'}, "
                f"configured as {s.model}")
    if s.hardware_error_bits:
        return (f"servo {s.servo_id} ({s.joint}) hardware error: {', '.join(s.hardware_errors)}; "
                f"run `pantilt reboot {s.servo_id}`")
    return None


def _table(statuses) -> str:
    header = ("ID", "joint", "model", "fw", "torque", "angle_deg", "vel_dps", "temp_C", "volt_V",
              "hw_error", "mode", "watchdog", "limits_deg", "retries", "crc", "timeouts")
    rows = [header]
    for s in statuses:
        counters = (str(s.counters.get("retries", 0)), str(s.counters.get("crc_errors", 0)),
                    str(s.counters.get("timeouts", 0)))
        if not s.answering:
            rows.append((str(s.servo_id), s.joint, s.model, "-", "no reply", *["-"] * 8, *counters))
            continue
        if not s.model_ok:
            rows.append((str(s.servo_id), s.joint, f"{s.reported_model or s.model_number} (!)", str(s.firmware),
                         *["-"] * 9, *counters))
            continue
        rows.append((str(s.servo_id), s.joint, s.model, str(s.firmware), "on" if s.torque_on else "off",
                     f"{s.angle_deg:.2f}", f"{s.velocity_dps:.1f}", f"{s.temperature_c:.0f}",
                     f"{s.voltage_v:.1f}", ",".join(s.hardware_errors) or "none",
                     s.operating_mode.replace(" ", "-"), s.watchdog.replace(" ", ""),
                     f"{s.position_limits_deg[0]:g}..{s.position_limits_deg[1]:g}", *counters))
    widths = [max(len(row[i]) for row in rows) for i in range(len(header))]
    return "\n".join("  ".join(cell.ljust(w) for cell, w in zip(row, widths)).rstrip() for row in rows)
