"""`pantilt sim`: serve the configured servos on an emulated bus behind a pseudo-terminal.

Prints the pty path as the first line of stdout (flushed) so a script can read it, optionally
links it at --link PATH (removed at exit), and serves until SIGINT/SIGTERM, then exits 0.
"""
from __future__ import annotations

import argparse
import os
import signal
import sys
import threading

from ...sim.bus import SimBus
from ...sim.embedded import head_servo_specs
from ...sim.faults import FaultConfig, parse_fault_spec
from ..errors import BusError, UsageError
from .common import add_config_argument, load_head_config


def _rate(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a probability 0..1, got {text!r}") from None
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"expected a probability 0..1, got {text!r}")
    return value


def _non_negative(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got {text!r}") from None
    if not value >= 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got {text!r}")
    return value


def _fault(text: str):
    try:
        return parse_fault_spec(text)
    except UsageError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def configure(parser: argparse.ArgumentParser) -> None:
    add_config_argument(parser)
    parser.add_argument("--link", metavar="PATH", help="also make a symlink to the pty at PATH")
    parser.add_argument("--drop-rate", type=_rate, default=0.0, metavar="P",
                        help="fraction of replies to drop (0..1)")
    parser.add_argument("--corrupt-rate", type=_rate, default=0.0, metavar="P",
                        help="fraction of reply bytes to corrupt (0..1)")
    parser.add_argument("--garbage-rate", type=_rate, default=0.0, metavar="P",
                        help="fraction of replies preceded by random bytes (0..1)")
    parser.add_argument("--latency-ms", type=_non_negative, default=0.0, metavar="MS",
                        help="extra delay before every reply, milliseconds")
    parser.add_argument("--wire-timing", action="store_true",
                        help="delay replies by their byte time at the configured baud rate")
    parser.add_argument("--fault", type=_fault, action="append", default=[], metavar="KIND:ID@SECONDS",
                        help="scheduled fault, repeatable; KIND: unplug, overload, overheat, voltage "
                             "(e.g. unplug:1@2.5 = servo 1 goes silent 2.5 s after start)")
    parser.add_argument("--match-baud", action="store_true",
                        help="servos answer only when the client's pty speed matches their Baud Rate")
    parser.add_argument("--seed", type=int, default=None, help="seed of the fault random draws")
    parser.add_argument("--stats", action="store_true",
                        help="at exit, print on stderr how long the emulator took per request")


def run(args: argparse.Namespace) -> int:
    head = load_head_config(args)
    ids = {j.servo_id for j in head.joints}
    for fault in args.fault:
        if fault.servo_id not in ids:
            raise UsageError(f"--fault {fault.kind}:{fault.servo_id}@{fault.at_s:g}: no servo with ID "
                             f"{fault.servo_id} in the configuration (IDs: {sorted(ids)})")
    if args.link and os.path.lexists(args.link) and not os.path.islink(args.link):
        raise UsageError(f"--link {args.link}: exists and is not a symlink; refusing to replace it")
    faults = FaultConfig(drop_rate=args.drop_rate, corrupt_rate=args.corrupt_rate,
                         garbage_rate=args.garbage_rate, latency_ms=args.latency_ms,
                         scheduled=args.fault, seed=args.seed)
    stop = threading.Event()
    previous = {sig: signal.signal(sig, lambda *_: stop.set()) for sig in (signal.SIGINT, signal.SIGTERM)}
    bus = SimBus(head_servo_specs(head), faults=faults, wire_timing=args.wire_timing,
                 baud_rate=head.bus.baud_rate, match_baud=args.match_baud)
    linked = False
    try:
        bus.start()
        if args.link:
            if os.path.islink(args.link):
                os.unlink(args.link)
            os.symlink(bus.port_path, args.link)
            linked = True
        print(bus.port_path, flush=True)
        servos = ", ".join(f"{j.name} ID {j.servo_id} {j.model}" for j in head.joints)
        print(f"pantilt sim: serving {servos} on {bus.port_path}"
              + (f" (link {args.link})" if linked else "") + "; Ctrl-C to stop", file=sys.stderr, flush=True)
        while not stop.wait(0.5):
            if not bus.running:
                raise BusError("the simulated bus stopped unexpectedly")
    except OSError as err:
        raise UsageError(f"cannot serve the simulated bus: {err}") from err
    finally:
        bus.close()
        if args.stats:
            _print_stats(bus)
        if linked:
            try:
                os.unlink(args.link)
            except OSError:
                pass
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return 0


def _print_stats(bus: SimBus) -> None:
    times_us = sorted(t * 1e6 for t in bus.service_times_s)
    if not times_us:
        print("pantilt sim: no requests answered", file=sys.stderr)
        return
    cpu_us = sorted(t * 1e6 for t in bus.service_cpu_s)

    def median_p99(values):
        return values[len(values) // 2], values[min(len(values) - 1, int(len(values) * 0.99))]

    print(f"pantilt sim: {len(times_us)} requests answered; emulator time per request "
          "median {:.1f} us, p99 {:.1f} us; ".format(*median_p99(times_us))
          + "cpu median {:.1f} us, p99 {:.1f} us".format(*median_p99(cpu_us)), file=sys.stderr, flush=True)
