"""`pantilt run FILE`: validate and plan a YAML motion sequence, then run it (or only plan it).

The whole file is read, validated and planned before the bus is opened, so a mistake anywhere in it
stops the command with `file:line:column: ...` and exit code 2 while nothing has moved. On the bus
the sequence is planned again from the read-back position (the first move is the approach).
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile

from ...errors import EXIT_FAILURE, EXIT_OK, PantiltError, UsageError
from ...motion.plan import Plan
from ...motion.targets import JOINT
from ...runtime.sequence_run import SequencePlanner, check_before_the_bus
from ...runtime.trace import TraceWriter, read_trace, trace_columns
from ...safe_text import printable
from ...sequence.packaged import sequence_path
from ...sequence.reader import SequenceFile, check_speed_limits, load_sequence
from ...sequence.timeline import (
    LoopPasses,
    Timeline,
    check_forever_loop,
    plan_columns,
    plan_sequence,
    step_names,
)
from ...settings.model import HeadConfig
from . import remote
from .common import (
    add_bus_arguments,
    add_config_argument,
    add_trace_cap_argument,
    check_output_paths,
    dry_run_start_deg,
    finite_float,
    load_head_config,
    simulated_note,
    trace_max_bytes,
    trace_outputs,
)
from .remote import add_remote_argument, check_local_flags

MAX_LISTED_STEPS = 40   # the dry run lists steps up to this many, then summarises


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", metavar="FILE", help="sequence YAML (see docs/sequences.md), or the name of a "
                                                     "packaged example (`pantilt sequences` lists them)")
    add_config_argument(parser)
    add_bus_arguments(parser)
    parser.add_argument("--dry-run", action="store_true",
                        help="validate and plan only; no bus is opened")
    parser.add_argument("--from-pan", type=finite_float, metavar="DEG",
                        help="dry run: the pan angle the head starts at (default 0)")
    parser.add_argument("--from-tilt", type=finite_float, metavar="DEG",
                        help="dry run: the tilt angle the head starts at (default 0)")
    parser.add_argument("--trace", metavar="FILE.csv", help="write every control tick (or planned sample) as CSV")
    add_trace_cap_argument(parser)
    parser.add_argument("--plot", metavar="FILE.png",
                        help="draw angles, speeds and the sky path to a PNG (needs pantilt[plot])")
    parser.add_argument("--all", action="store_true",
                        help=f"dry run: list every step (default: the first {MAX_LISTED_STEPS})")
    add_remote_argument(parser)


def run(args: argparse.Namespace) -> int:
    check_local_flags(args)
    if args.remote:   # NAME: a sequence in the served head's folder, or a packaged one
        return remote.run_sequence(args)
    seq = load_sequence(sequence_path(args.file))
    head = _head_config(args, seq)
    if not args.dry_run and (args.from_pan is not None or args.from_tilt is not None):
        raise UsageError("--from-pan/--from-tilt apply to --dry-run only; "
                         "a run starts from the head's read-back position")
    trace_max_bytes(args)   # --trace-max-mb without --trace: refused here
    check_output_paths(trace_outputs(args) + [("--plot", args.plot)],
                       [("sequence file", seq.path), ("configuration file", head.source)], port=head.bus.port)
    check_speed_limits(seq, head)
    if args.plot and not args.plot.lower().endswith(".png"):
        raise UsageError(f"--plot {args.plot}: the plot is a PNG; give a file name ending in .png")
    if args.plot:
        from ..plot import require_matplotlib

        require_matplotlib()  # before anything moves
    label = seq.name or printable(os.path.basename(seq.path))   # seq.name is printable already
    if args.dry_run:
        from_pan_deg, from_tilt_deg = dry_run_start_deg(head, args)
        timeline = plan_sequence(seq, head, from_pan_deg, from_tilt_deg)
        passes = check_forever_loop(seq, head, timeline)
        return _dry_run(seq, timeline, args, label, from_pan_deg, from_tilt_deg, passes)
    check_before_the_bus(seq, head)   # what does not depend on where the head is, before the bus opens
    return _run_on_bus(seq, head, step_names(seq), args, label)


def _head_config(args: argparse.Namespace, seq: SequenceFile) -> HeadConfig:
    """--config wins over the file's `config:`; --port/--sim over either's port."""
    if args.config is None and seq.config_path is not None:
        args = argparse.Namespace(**{**vars(args), "config": seq.config_path})
    return load_head_config(args)


def _dry_run(seq: SequenceFile, timeline: Timeline, args, label: str, from_pan_deg: float,
             from_tilt_deg: float, passes: LoopPasses) -> int:
    plan = timeline.plan
    print(f"{label}: {len(timeline.steps)} steps ({timeline.n_moves} moves, {timeline.n_waits} waits), "
          f"total {timeline.duration_s:.2f} s at {timeline.rate_hz:g} Hz, "
          f"from pan {from_pan_deg:g} deg, tilt {from_tilt_deg:g} deg")
    print(f"peak joint speeds: pan {plan.peak_pan_speed_dps:.1f} deg/s, tilt {plan.peak_tilt_speed_dps:.1f} deg/s")
    listed = len(timeline.steps) if args.all else MAX_LISTED_STEPS
    for step in timeline.steps[:listed]:
        print(f"  {step.index + 1:>4}  {step.start_s:8.2f} s  +{step.duration_s:6.2f} s  "
              f"-> pan {_show(step.to_pan_deg):8.2f}  tilt {_show(step.to_tilt_deg):7.2f}  {step.name}"
              + ("  (joint-space line)" if step.kind == "move" and step.path_kind == JOINT else ""))
        for k, waypoint in enumerate(step.waypoints[:-1], start=1):   # the last is the step's end, above
            print(f"        {'':>8}  passes waypoint {k} at {waypoint.t_s:8.2f} s: pan {_show(waypoint.pan_deg):8.2f}  "
                  f"tilt {_show(waypoint.tilt_deg):7.2f}")
    if len(timeline.steps) > listed:
        print(f"  ... {len(timeline.steps) - listed} more steps (--all lists them)")
    for step in timeline.steps:
        if step.dropped_roll_deg > 0.5:
            print(f"note: step {step.index + 1} ({step.name}): {step.dropped_roll_deg:.1f} deg of roll "
                  "cannot be realised by a pan-tilt head and is dropped")
    if plan.slowed.any():
        print("note: some moves are slowed near the zenith to respect the joint speed limits")
    if seq.loop_forever:
        starts = " or ".join(f"pan {pan:g} deg, tilt {tilt:g} deg" for pan, tilt in passes.starts)
        print(f"loop: forever — planned one pass; a run repeats it until Ctrl-C, each later pass "
              f"(checked) from {starts}")
    if args.trace:
        with TraceWriter(args.trace, trace_columns(with_step=True), max_bytes=trace_max_bytes(args)) as trace:
            trace.write_rows(plan_columns(plan))
            trace.write_summary(f"dry run: {len(timeline.steps)} steps, {timeline.duration_s:.3f} s")
    if args.plot:
        from ..plot import plot_trace

        plot_trace(plan_columns(plan), args.plot, step_names=timeline.step_names,
                   title=f"{label} (planned)", waypoints=_waypoints(plan))
        print(f"plot written to {args.plot}")
    return EXIT_OK


def _show(angle_deg: float) -> float:
    return round(angle_deg, 2) + 0.0  # no "-0.00"


def _run_on_bus(seq: SequenceFile, head: HeadConfig, names: list[str], args, label: str) -> int:
    try:
        from ..bus_run import execute_timeline
    except ImportError as err:
        raise UsageError("running on the bus needs the driver; use --dry-run") from err

    trace_path = args.trace
    temporary = None
    if args.plot and not trace_path:  # the plot is drawn from the trace, measured angles included
        handle, temporary = tempfile.mkstemp(prefix="pantilt-run-", suffix=".csv")
        os.close(handle)
        trace_path = temporary
    code = EXIT_OK

    def announce_pass(done: int) -> None:
        print(f"{label}: pass {done} done; looping (Ctrl-C stops)", file=sys.stderr)

    if simulated_note(head):
        print(simulated_note(head), flush=True)
    ran = False
    planned: list[Plan] = []      # the first pass, for the waypoints of the plot
    try:
        # One bus session for every pass: the head holds between passes and the trace continues.
        code = execute_timeline(head, SequencePlanner(seq, head), trace_path=trace_path,
                                trace_max_bytes=trace_max_bytes(args), step_names=names,
                                progress_label=label, passes=None if seq.loop_forever else 1,
                                on_pass_done=announce_pass, on_planned=planned.append)
        ran = True
    finally:
        # Also after a Ctrl-C or a fault: the plot of what did happen is the most useful one.
        if args.plot and trace_path and os.path.exists(trace_path):
            try:
                _plot_after_run(trace_path, args.plot, names, label, _waypoints(planned[0]) if planned else [])
            except PantiltError as err:
                if not ran:   # the run's own error is the one to report
                    print(f"pantilt run: warning: no plot: {printable(str(err))}", file=sys.stderr)
                else:         # the head is done; the output asked for is not: say so, exit 1
                    print(f"pantilt run: error: {printable(str(err))}", file=sys.stderr)
                    code = EXIT_FAILURE
        if temporary:
            os.unlink(temporary)
    return code


def _waypoints(plan: Plan) -> list[tuple[float, float]]:
    return [(w.pan_deg, w.tilt_deg) for w in plan.waypoints]


def _plot_after_run(trace_path: str, plot_path: str, step_names, label: str, waypoints) -> None:
    from ..plot import plot_trace

    columns, _ = read_trace(trace_path)
    if len(columns.get("t", ())) == 0:
        print(f"no samples were run; {plot_path} not written", file=sys.stderr)
        return
    plot_trace(columns, plot_path, step_names=step_names, title=label, waypoints=waypoints)
    print(f"plot written to {plot_path}")
