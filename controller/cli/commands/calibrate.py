"""`pantilt calibrate --config FILE [--zero] [--limits] [--yes] [--out NEW.yaml]`: the zero and the
range of an existing head measured again by hand (controller/setup/calibrate.py), the old and new
values shown before writing. Without --zero or --limits, both. --yes writes without asking;
--out writes a new file instead of changing FILE (a backup of what is replaced is kept)."""
from __future__ import annotations

import argparse

from ...errors import UsageError
from .common import SIMULATED_NOTE, add_bus_arguments, load_head_config, positive_float
from .setup_flags import add_find_limits_arguments, stop_search


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--config", metavar="FILE", required=True, help="the head configuration to calibrate")
    add_bus_arguments(parser)
    parser.add_argument("--zero", action="store_true", help="measure the zero again (straight ahead and level)")
    parser.add_argument("--limits", action="store_true", help="measure the range again (each end by hand)")
    add_find_limits_arguments(parser)
    parser.add_argument("--margin-deg", type=positive_float, default=2.0, metavar="DEG",
                        help="how far inside the ends the limits go (default: 2)")
    parser.add_argument("--answers", metavar="FILE",
                        help="answer every step from this YAML file (`-`: from standard input) instead of asking")
    parser.add_argument("--yes", action="store_true", help="write without asking for confirmation")
    parser.add_argument("--out", metavar="FILE", help="write the result here instead of changing --config")
    parser.add_argument("--force", action="store_true", help="replace an existing --out file (a copy is kept)")


def run(args: argparse.Namespace) -> int:
    from ...setup.calibrate import ANSWER_KEYS, CalibrateOptions, run_calibrate
    from ...setup.config_out import check_writable
    from ...setup.session import answers_for, wizard_wire

    head = load_head_config(args)
    both = not (args.zero or args.limits)
    assert head.source is not None          # --config is required: it came from a file
    options = CalibrateOptions(out=args.out or head.source, zero=args.zero or both, limits=args.limits or both,
                               margin_deg=args.margin_deg, yes=args.yes, force=args.force,
                               find_limits=stop_search(args))
    if args.find_limits and not options.limits:
        raise UsageError("--find-limits finds the range: give it with --limits (or without --zero)")
    check_writable(options.out, options.force or options.out == head.source)
    say = lambda text: print(text, flush=True)
    sim = head.bus.port == "sim"
    with wizard_wire(head.bus.port, sim, head) as (wire, hand):
        answers = answers_for(args.answers, ANSWER_KEYS, hand, say)   # a bad answers file: refused first
        if sim:
            say(f"pantilt: {SIMULATED_NOTE}")
        result = run_calibrate(wire, head, options, answers.ask, say)
    return 0 if result.written else 1
