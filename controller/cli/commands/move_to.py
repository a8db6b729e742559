"""`pantilt move-to`: plan one move (joint angles, a quaternion or a look-at point) and make it.

With --dry-run nothing touches a bus: the move is planned from --from-pan/--from-tilt and summarised
(and written to --trace). Otherwise the lead's session module runs it on the configured bus.
`--through PAN,TILT` (repeatable) makes it a path through those waypoints, without stopping at them
(motion/through.py); the summary then lists each waypoint's pass time.
"""
from __future__ import annotations

import argparse
import math

import numpy as np

from ...errors import UsageError
from ...geometry.kinematics import check_joint_pose
from ...motion.plan import Plan
from ...motion.targets import (
    GREAT_CIRCLE,
    JOINT,
    PATH_KINDS,
    QUAT_NORM_TOLERANCE,
    JointTarget,
    LookAtTarget,
    QuatTarget,
)
from ...motion.through import MAX_WAYPOINTS
from ...runtime.head import check_reachable, move_motion, move_planner
from ...runtime.trace import TraceWriter, trace_columns
from ...settings.model import (
    MAX_ACCEL_DPS2,
    MAX_DURATION_S,
    MAX_JERK_DPS3,
    MAX_PLAN_SAMPLES,
    MAX_RATE_HZ,
    MIN_ACCEL_DPS2,
    MIN_JERK_DPS3,
    MIN_RATE_HZ,
    MIN_SPEED_DPS,
)
from . import remote
from .common import (
    add_bus_arguments,
    add_config_argument,
    add_trace_cap_argument,
    at_least,
    check_output_paths,
    check_speed_flag,
    control_rate_hz,
    dry_run_start_deg,
    finite_float,
    load_head_config,
    simulated_note,
    trace_max_bytes,
    trace_outputs,
)
from .remote import add_remote_argument, check_local_flags

FLAG_NAMES = {"speed": "--speed", "accel": "--accel", "jerk": "--jerk", "duration": "--duration",
              "rate": "--rate", "path": "--path"}


def configure(parser: argparse.ArgumentParser) -> None:
    target = parser.add_argument_group("target (exactly one form)")
    target.add_argument("--pan", type=finite_float, metavar="DEG", help="pan joint angle (with --tilt)")
    target.add_argument("--tilt", type=finite_float, metavar="DEG", help="tilt joint angle (with --pan)")
    target.add_argument("--quat", type=finite_float, nargs=4, metavar=("W", "X", "Y", "Z"),
                        help="head orientation, Hamilton, scalar first; roll about the boresight is dropped")
    target.add_argument("--look-at", type=finite_float, nargs=3, metavar=("X", "Y", "Z"),
                        help="point in the base frame (metres, x forward, y left, z up)")
    target.add_argument("--through", type=pan_tilt_pair, action="append", metavar="PAN,TILT",
                        help="pass this joint pose on the way, without stopping (repeat for more, in order): "
                             "the boresight follows a smooth curve through every waypoint to the target; "
                             "write --through=-30,10 when pan is negative; at most "
                             f"{MAX_WAYPOINTS} waypoints")
    motion = parser.add_argument_group("motion (defaults from the configuration's motion section)")
    motion.add_argument("--speed", type=at_least(MIN_SPEED_DPS, "deg/s"), metavar="DEG/S",
                        help=f"boresight angular speed; with --path joint the faster joint's speed "
                             f"(at least {MIN_SPEED_DPS:g}, at most the slowest joint's max_velocity_dps)")
    motion.add_argument("--accel", type=at_least(MIN_ACCEL_DPS2, "deg/s^2", allow_inf=True, maximum=MAX_ACCEL_DPS2),
                        metavar="DEG/S2", help=f"boresight angular acceleration ({MIN_ACCEL_DPS2:g} to "
                                               f"{MAX_ACCEL_DPS2:g}), or inf for no ramps")
    motion.add_argument("--duration", type=at_least(0.0, "s", maximum=MAX_DURATION_S), metavar="S",
                        help="the move takes exactly this long (rounded up to a tick): the speed is derived "
                             "from the planned path; refused if the joint limits cannot make it; not with --speed; "
                             f"at most {MAX_DURATION_S:g} s (4 h), the longest any move may take, however timed, "
                             f"and {MAX_PLAN_SAMPLES:,} samples at the control rate (1 h at 1000 Hz)")
    motion.add_argument("--jerk", type=at_least(MIN_JERK_DPS3, "deg/s^3", maximum=MAX_JERK_DPS3), metavar="DEG/S3",
                        help=f"jerk limit, S-curve ramps ({MIN_JERK_DPS3:g} to {MAX_JERK_DPS3:g})")
    motion.add_argument("--path", choices=PATH_KINDS, default=GREAT_CIRCLE,
                        help="great-circle: the boresight along the great circle (default); joint: a "
                             "straight line in joint space, pan and tilt arriving together")
    motion.add_argument("--rate", type=control_rate_hz, metavar="HZ",
                        help=f"control rate ({MIN_RATE_HZ:g} to {MAX_RATE_HZ:g})")
    add_config_argument(parser)
    add_bus_arguments(parser)
    parser.add_argument("--dry-run", action="store_true", help="plan and summarise only, no bus")
    parser.add_argument("--from-pan", type=finite_float, metavar="DEG",
                        help="start pan for --dry-run (default 0)")
    parser.add_argument("--from-tilt", type=finite_float, metavar="DEG",
                        help="start tilt for --dry-run (default 0)")
    parser.add_argument("--trace", metavar="FILE.csv", help="write one row per control tick")
    add_trace_cap_argument(parser)
    parser.add_argument("--plot", metavar="FILE.png",
                        help="draw the planned angles, speeds and sky path (waypoints marked) to a PNG "
                             "(needs pantilt[plot])")
    add_remote_argument(parser)


def pan_tilt_pair(text: str) -> tuple[float, float]:
    """`PAN,TILT` in degrees (argparse type of --through)."""
    parts = text.split(",")
    if len(parts) != 2:
        raise argparse.ArgumentTypeError(f"expected PAN,TILT (two numbers in degrees, e.g. 30,-10), got {text!r}")
    return finite_float(parts[0].strip()), finite_float(parts[1].strip())


def target_from_args(args: argparse.Namespace):
    """The one target the flags name; UsageError naming the flags otherwise."""
    forms = [name for name, given in (("--pan/--tilt", args.pan is not None or args.tilt is not None),
                                      ("--quat", args.quat is not None),
                                      ("--look-at", args.look_at is not None)) if given]
    if len(forms) != 1:
        raise UsageError("give exactly one target: --pan DEG --tilt DEG, --quat W X Y Z or --look-at X Y Z"
                         + (f" (got {' and '.join(forms)})" if forms else ""))
    if forms[0] == "--pan/--tilt":
        if args.pan is None or args.tilt is None:
            raise UsageError("--pan and --tilt go together: give both")
        return JointTarget(args.pan, args.tilt)
    if forms[0] == "--quat":
        norm = math.sqrt(sum(c * c for c in args.quat))
        if norm > 0 and abs(norm - 1.0) > QUAT_NORM_TOLERANCE:   # zero: QuatTarget says so
            raise UsageError(f"--quat has norm {norm:.4g}, not 1 (within {QUAT_NORM_TOLERANCE:g}), as in "
                             "sequence files; give a unit quaternion W X Y Z")
        return QuatTarget(tuple(args.quat))
    return LookAtTarget(tuple(args.look_at))


def motion_from_args(args: argparse.Namespace, head) -> dict:
    """speed_dps / accel_dps2 / jerk_dps3 / rate_hz: the flags, else the head's motion defaults;
    path_kind: --path. The rules are the API's (`Head.move_to`), named by the flags."""
    return move_motion(head, speed_dps=args.speed, accel_dps2=args.accel, jerk_dps3=args.jerk, rate_hz=args.rate,
                       path=args.path, duration_s=args.duration, names=FLAG_NAMES)


def through_from_args(args: argparse.Namespace) -> list[JointTarget]:
    """The --through waypoints, in order; UsageError when they cannot go with the other flags."""
    if not args.through:
        return []
    if args.path == JOINT:
        raise UsageError("--through makes the boresight follow a smooth curve through the waypoints; "
                         "it does not go with --path joint")
    return [JointTarget(pan, tilt) for pan, tilt in args.through]


def run(args: argparse.Namespace) -> int:
    check_local_flags(args)
    if args.remote:
        target_from_args(args)   # the same one-target rule, before anything is sent
        return remote.move_to(args)
    target = target_from_args(args)
    through = through_from_args(args)
    head = load_head_config(args)
    max_bytes = trace_max_bytes(args)
    check_output_paths(trace_outputs(args) + [("--plot", args.plot)], [("configuration file", head.source)],
                       port=head.bus.port)
    _check_plot_flag(args.plot)
    check_speed_flag(head, "--speed", args.speed)
    for k, waypoint in enumerate(through, start=1):
        check_joint_pose(head, waypoint.pan_deg, waypoint.tilt_deg, f"--through {k}")
    check_reachable(head, target)
    motion = motion_from_args(args, head)
    build = move_planner(head, target, motion, through=through)
    if args.dry_run:
        from_pan, from_tilt = dry_run_start_deg(head, args)
        plan = build(from_pan, from_tilt)
        print(summary(plan, from_pan, from_tilt, motion, quat_target=isinstance(target, QuatTarget)))
        if args.trace:
            write_plan_trace(args.trace, plan, max_bytes)
        if args.plot:
            _plot_plan(plan, args.plot, "move-to (planned)")
        return 0
    if args.from_pan is not None or args.from_tilt is not None:
        raise UsageError("--from-pan/--from-tilt only go with --dry-run (a real move starts where the head is)")
    try:
        from ..bus_run import execute_timeline
    except ImportError:
        raise UsageError("moving the head needs the bus driver; use --dry-run") from None

    planned: list[Plan] = []

    def announce(plan: Plan) -> None:  # the same summary as --dry-run
        planned.append(plan)
        print(summary(plan, float(plan.pan_deg[0]), float(plan.tilt_deg[0]), motion,
                      quat_target=isinstance(target, QuatTarget)), flush=True)

    _say_if_simulated(head)
    try:
        return execute_timeline(head, build, trace_path=args.trace, trace_max_bytes=max_bytes, on_planned=announce)
    finally:
        if args.plot and planned:   # also after a stop or a fault: what was planned, waypoints marked
            _plot_plan(planned[0], args.plot, "move-to (planned)")


def _check_plot_flag(plot: str | None) -> None:
    if plot is None:
        return
    if not plot.lower().endswith(".png"):
        raise UsageError(f"--plot {plot}: the plot is a PNG; give a file name ending in .png")
    from ..plot import require_matplotlib

    require_matplotlib()  # before anything moves


def _plot_plan(plan: Plan, path: str, title: str) -> None:
    from ...sequence.timeline import plan_columns
    from ..plot import plot_trace

    plot_trace(plan_columns(plan), path, title=title,
               waypoints=[(w.pan_deg, w.tilt_deg) for w in plan.waypoints])
    print(f"plot written to {path}")


def _say_if_simulated(head) -> None:
    note = simulated_note(head)
    if note:
        print(note, flush=True)


def summary(plan: Plan, from_pan: float, from_tilt: float, motion: dict, quat_target: bool = False) -> str:
    """One paragraph: where from and to, duration, path angle, peak joint speeds, dropped roll, slowing."""
    accel = motion["accel_dps2"]
    limits = (f"{motion['speed_dps']:g} deg/s (accel {'inf' if math.isinf(accel) else f'{accel:g} deg/s^2'}"
              + (f", jerk {motion['jerk_dps3']:g} deg/s^3" if motion.get("jerk_dps3") else "") + ")")
    if motion.get("duration_s") is not None:  # the speed was derived from the duration
        how = f"boresight path {plan.path_angle_deg:.2f} deg in a fixed {motion['duration_s']:g} s (speed derived)"
    elif motion.get("path_kind") == JOINT:     # speed is the faster joint's, not the boresight's
        how = f"boresight path {plan.path_angle_deg:.2f} deg, the faster joint at up to {limits}"
    else:
        how = f"boresight path {plan.path_angle_deg:.2f} deg at up to {limits}"
    text = (f"Move from pan {from_pan:.2f} deg, tilt {from_tilt:.2f} deg to pan {plan.pan_deg[-1]:.2f} deg, "
            f"tilt {plan.tilt_deg[-1]:.2f} deg: {plan.duration_s:.3f} s, {plan.n_samples} samples at "
            f"{plan.rate_hz:g} Hz, {how}; peak joint speeds pan {plan.peak_pan_speed_dps:.1f} deg/s, "
            f"tilt {plan.peak_tilt_speed_dps:.1f} deg/s.")
    if plan.route:
        text += " " + plan.route
    turn_deg, turn_dps = _turn_in_place(plan)
    if turn_deg > 0.05:
        text += (f" Turns pan {turn_deg:.1f} deg in place at the pole (the boresight stays put, the image "
                 f"turns) at up to {turn_dps:.1f} deg/s.")
    if plan.dropped_roll_deg > 0.05:
        text += f" Dropped {plan.dropped_roll_deg:.1f} deg of roll the head cannot realise."
    elif quat_target:
        text += " No roll dropped."
    if np.any(plan.slowed):
        index = np.flatnonzero(plan.slowed)
        t = plan.t_s[index]
        text += (" Slowed to keep the joints within their velocity/acceleration limits for "
                 f"{index.size / plan.rate_hz:.2f} s "
                 f"between t = {t[0]:.2f} s and {t[-1]:.2f} s.")
    else:
        text += " Not slowed."
    if len(plan.waypoints) > 1:
        text += "\n" + waypoint_table(plan)
    return text


def waypoint_table(plan: Plan) -> str:
    """One line per waypoint of a path through waypoints: when it is passed and at which joint angles."""
    lines = ["  waypoint   passed at       pan      tilt"]
    last = len(plan.waypoints)
    for k, waypoint in enumerate(plan.waypoints, start=1):
        lines.append(f"  {k:>8}  {waypoint.t_s:8.3f} s  {_show(waypoint.pan_deg):8.2f}  {_show(waypoint.tilt_deg):8.2f}"
                     + ("  (the end)" if k == last else ""))
    return "\n".join(lines)


def _show(angle_deg: float) -> float:
    return round(angle_deg, 2) + 0.0  # no "-0.00"


def _turn_in_place(plan: Plan) -> tuple[float, float]:
    """(deg, peak deg/s) pan turns while tilt is at +-90 deg (steps from or to a sample on the pole)."""
    on_pole = np.abs(np.abs(plan.tilt_deg) - 90.0) < 1e-9
    steps_deg = np.abs(np.diff(plan.pan_deg))[on_pole[1:] | on_pole[:-1]]
    if steps_deg.size == 0:
        return 0.0, 0.0
    return float(steps_deg.sum()), float(steps_deg.max()) * plan.rate_hz


def write_plan_trace(path: str, plan: Plan, max_bytes: int | None = None) -> None:
    columns = trace_columns()
    try:
        writer = TraceWriter(path, columns, max_bytes=max_bytes)
    except OSError as err:
        raise UsageError(f"--trace {path}: {err.strerror}") from err
    with writer:
        writer.write_rows({"t": plan.t_s, "qw": plan.quat_wxyz[:, 0], "qx": plan.quat_wxyz[:, 1],
                           "qy": plan.quat_wxyz[:, 2], "qz": plan.quat_wxyz[:, 3],
                           "pan_cmd": plan.pan_deg, "tilt_cmd": plan.tilt_deg})
        passes = (f"; waypoints passed at t = {', '.join(f'{w.t_s:.3f}' for w in plan.waypoints)} s"
                  if len(plan.waypoints) > 1 else "")
        writer.write_summary(f"dry run: {plan.n_samples} samples, {plan.duration_s:.3f} s{passes}")
