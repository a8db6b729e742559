"""`pantilt sky check`: where the Sun should be now (az/el and as pan/tilt through the `site:` and
`rotator:` sections) against where the head points now (read back); controller/sky/check.py
says how to aim the head at the Sun by its shadow. Reads only; moves nothing."""
from __future__ import annotations

import argparse
import time

from .common import add_bus_arguments, add_config_argument, load_sited_head_config, simulated_note


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("action", choices=["check"], help="check: the Sun now against the head's pose")
    add_config_argument(parser)
    add_bus_arguments(parser)


def run(args: argparse.Namespace) -> int:
    from ...runtime.head import Head
    from ...sky.check import check_lines, sun_check
    from ...sky.elements import SkyError

    head = load_sited_head_config(args)
    if simulated_note(head):
        print(simulated_note(head), flush=True)
    with Head.open(head) as api_head:
        joints = api_head.status().joints
    pan_deg, tilt_deg = joints["pan"].angle_deg, joints["tilt"].angle_deg
    if pan_deg is None or tilt_deg is None:
        raise SkyError("a servo did not report its angle: run `pantilt status` to see why")
    for line in check_lines(head, sun_check(head, time.time(), pan_deg, tilt_deg)):
        print(line)
    return 0
