"""`pantilt home [--speed DEG/S]`: move to pan 0, tilt 0 at the configured default speed (or --speed)."""
from __future__ import annotations

import argparse

from ...settings.model import MIN_SPEED_DPS
from . import remote
from .common import (
    add_bus_arguments,
    add_config_argument,
    add_trace_cap_argument,
    at_least,
    check_output_paths,
    load_head_config,
    simulated_note,
    trace_max_bytes,
    trace_outputs,
)
from .remote import add_remote_argument, check_local_flags


def configure(parser: argparse.ArgumentParser) -> None:
    add_config_argument(parser)
    add_bus_arguments(parser)
    parser.add_argument("--speed", type=at_least(MIN_SPEED_DPS, "deg/s"), metavar="DEG/S",
                        help=f"boresight angular speed (default: the configuration's motion.speed_dps; "
                             f"at least {MIN_SPEED_DPS:g})")
    parser.add_argument("--trace", metavar="FILE.csv", help="write one row per control tick")
    add_trace_cap_argument(parser)
    add_remote_argument(parser)


def run(args: argparse.Namespace) -> int:
    check_local_flags(args)
    if args.remote:
        return remote.home(args)
    from ...geometry.kinematics import check_joint_pose
    from ...runtime.head import HOME, home_motion, move_planner
    from ..bus_run import execute_timeline

    head = load_head_config(args)
    max_bytes = trace_max_bytes(args)
    check_output_paths(trace_outputs(args), [("configuration file", head.source)], port=head.bus.port)
    check_joint_pose(head, 0.0, 0.0, what="home")   # limits that exclude 0: refused before the bus opens
    motion = home_motion(head, args.speed, name="--speed")   # the rules of `Head.home`
    if simulated_note(head):
        print(simulated_note(head), flush=True)
    return execute_timeline(head, move_planner(head, HOME, motion), trace_path=args.trace, trace_max_bytes=max_bytes)
