"""`pantilt serve --zenoh`: serve one head on Eclipse Zenoh until a stop signal (see controller/network).

The head is surveyed and started first (a joint outside its limits is refused: nothing moves and
nothing is served), then its keys are declared and `serving <prefix>/<name>/ ...` is printed.
Refusals, malformed payloads and events go to stderr, one line each. Ctrl-C or SIGTERM stops the
head within its limits, applies the exit policy and ends with the signal's exit code.
"""
from __future__ import annotations

import argparse
import os
import signal
import sys
import time

from ...errors import MotionInterrupted, UsageError
from ...network.server import DEFAULT_STATE_RATE_HZ, MAX_STATE_RATE_HZ
from ...runtime.control_loop import SignalLatch
from ...safe_text import printable
from .common import add_bus_arguments, add_config_argument, at_least, load_head_config, simulated_note
from .remote import add_network_arguments, network_options


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--zenoh", action="store_true", required=True,
                        help="serve on Eclipse Zenoh (the one transport there is; required, for clarity)")
    parser.add_argument("--name", metavar="NAME",
                        help="the head's name in the keys <prefix>/NAME/... (default: the configuration's "
                             "`name`, else the host name)")
    parser.add_argument("--state-rate", type=at_least(0.1, "Hz", maximum=MAX_STATE_RATE_HZ), metavar="HZ",
                        default=DEFAULT_STATE_RATE_HZ,
                        help=f"how often the state is published (default {DEFAULT_STATE_RATE_HZ:g} Hz)")
    parser.add_argument("--sequences", metavar="DIR",
                        help="the folder `run` requests name sequences from (then the packaged ones)")
    add_config_argument(parser)
    add_bus_arguments(parser)
    add_network_arguments(parser, serving=True)


def run(args: argparse.Namespace) -> int:
    from ...network.server import CommandTexts, HeadServer
    from ...network.zenoh_setup import default_head_name, zenoh_module
    from .move_to import summary

    zenoh_module()   # installed? said before the head is touched
    head = load_head_config(args)
    options = network_options(args)
    name = args.name if args.name is not None else default_head_name(head.name)
    if args.sequences is not None and not os.path.isdir(args.sequences):
        raise UsageError(f"--sequences {args.sequences}: not a folder")

    def log(text: str) -> None:
        print(f"pantilt serve: {printable(text)}", file=sys.stderr, flush=True)

    note = simulated_note(head)
    if note:
        print(note, flush=True)
    with SignalLatch(handle_signals=True) as signals:
        texts = CommandTexts(move_summary=summary, simulated_note=note)
        server = HeadServer(head, name, options, state_rate_hz=args.state_rate, sequences_dir=args.sequences, log=log,
                            texts=texts)
        try:
            server.start()
            print(f"serving {options.prefix}/{name}/ (state at {args.state_rate:g} Hz); Ctrl-C stops", flush=True)
            while signals.signal_number is None:
                time.sleep(0.2)
        finally:
            server.close()
    number = signals.signal_number
    raise MotionInterrupted(f"{signal.Signals(number).name}: stopped serving {name}; exit policy applied", number)

