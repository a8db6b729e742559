"""`pantilt setup (--port PATH | --sim) [--out FILE] [--force] [--answers FILE]`: set up a new
head step by step (controller/setup/wizard.py): find the servos, give them IDs and a baud rate,
tell pan from tilt and their directions, the zero and the range by hand, write the configuration,
a test move and the status. `--answers FILE` (`-`: standard input) answers every step from a YAML
file; --sim runs it on an emulated factory-new head (whose hand the answers can move): the packaged
configuration's servos, or those of --config FILE (e.g. config/ax12_head.yaml, Protocol 1.0)."""
from __future__ import annotations

import argparse

from ...errors import UsageError
from ..status_table import status_table
from .common import SIMULATED_NOTE, add_bus_arguments, load_head_config, positive_float
from .setup_flags import add_find_limits_arguments, stop_search

DEFAULT_OUT = "pantilt-head.yaml"


def configure(parser: argparse.ArgumentParser) -> None:
    add_bus_arguments(parser)
    parser.add_argument("--config", metavar="FILE",
                        help="with --sim: the head to emulate, factory-new (its servos' models and protocol; "
                             "default: the packaged configuration's two XM430-W350)")
    parser.add_argument("--out", metavar="FILE", default=DEFAULT_OUT,
                        help=f"the configuration to write (default: {DEFAULT_OUT})")
    parser.add_argument("--force", action="store_true",
                        help="replace an existing --out file (a copy is kept at FILE.bak)")
    parser.add_argument("--answers", metavar="FILE",
                        help="answer every step from this YAML file (`-`: from standard input) instead of asking")
    add_find_limits_arguments(parser)
    parser.add_argument("--margin-deg", type=positive_float, default=2.0, metavar="DEG",
                        help="how far inside the ends turned to by hand the limits go (default: 2)")


def run(args: argparse.Namespace) -> int:
    from ...setup.config_out import check_writable
    from ...setup.session import answers_for, wizard_wire
    from ...setup.wizard import ANSWER_KEYS, SetupOptions, run_setup

    if not args.sim and args.port is None:
        raise UsageError("give the bus: --port PATH (the serial adapter, e.g. /dev/ttyUSB0) or --sim (an "
                         "emulated head out of the box)")
    if args.config is not None and not args.sim:
        raise UsageError("--config: only with --sim (the head to emulate); on a real bus the setup finds the servos")
    check_writable(args.out, args.force)     # before any servo is touched
    emulated = load_head_config(args) if args.config is not None else None
    say = lambda text: print(text, flush=True)
    options = SetupOptions(port="sim" if args.sim else args.port, out=args.out, force=args.force,
                           margin_deg=args.margin_deg, find_limits=stop_search(args))
    with wizard_wire(args.port, args.sim, new=emulated) as (wire, hand):
        answers = answers_for(args.answers, ANSWER_KEYS, hand, say)   # a bad answers file: refused first
        if args.sim:
            say(f"pantilt: {SIMULATED_NOTE}")
        result = run_setup(wire, options, answers.ask, say, confirm_again=args.answers is None)
    if result.status is not None:
        print(status_table(result.status.servos))
    print(f"pantilt setup: done; try `pantilt move-to --config {result.path} --pan 10 --tilt 5`")
    return 0 if result.status is None or result.status.ok else 1
