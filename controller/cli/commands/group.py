"""`pantilt group look-at X Y Z --heads a,b,c [--arrive-together]` and `pantilt group follow --heads a,b`:
several served heads pointed at one world point (each head's `mount:` places it in the world)."""
from __future__ import annotations

import argparse
import sys

from .common import at_least, finite_float
from .remote import add_network_arguments, network_options


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("action", choices=("look-at", "follow"),
                        help="look-at: point every head at X Y Z and wait for them; follow: stream world "
                             "targets from stdin (NDJSON, as `pantilt follow` reads) to every head")
    parser.add_argument("point", type=finite_float, nargs="*", metavar="X Y Z",
                        help="look-at: the world point, metres")
    parser.add_argument("--heads", required=True, metavar="A,B,C", help="the heads' names, comma-separated")
    parser.add_argument("--arrive-together", action="store_true",
                        help="look-at: every head takes the longest head's time, so they arrive together")
    parser.add_argument("--speed", type=at_least(0.1, "deg/s"), metavar="DEG/S",
                        help="look-at: boresight speed (default: each head's motion.speed_dps)")
    add_network_arguments(parser)


def run(args: argparse.Namespace) -> int:
    from ...errors import UsageError
    from ...network.group import head_names
    from ...network.zenoh_setup import open_session

    names = head_names(args.heads)
    if args.action == "look-at":
        if len(args.point) != 3:
            raise UsageError(f"look-at takes X Y Z (metres, the world frame), got {len(args.point)} numbers")
        if args.arrive_together and args.speed is not None:
            raise UsageError("--arrive-together sets each head's duration: not with --speed")
    else:
        if args.point:
            raise UsageError("follow reads its targets from stdin: no X Y Z")
        if args.arrive_together or args.speed is not None:
            raise UsageError("--arrive-together and --speed go with look-at")
    options = network_options(args)
    session = open_session(options, serving=False)
    try:
        if args.action == "look-at":
            return _look_at(session, options.prefix, names, args)
        return _follow(session, options.prefix, names)
    finally:
        session.close()


def _look_at(session, prefix: str, names: list[str], args) -> int:
    from ...network.group import group_look_at

    outcomes = group_look_at(session, prefix, names, args.point, arrive_together=args.arrive_together,
                             speed_dps=args.speed)
    ends = []
    for outcome in outcomes:
        if outcome.error is not None or outcome.reply is None:
            print(f"{outcome.name}: error: {outcome.error}", file=sys.stderr)
            continue
        for stream, text in outcome.reply.get("lines", []):
            print(f"{outcome.name}: {text}", file=sys.stderr if stream == "stderr" else sys.stdout)
        end = outcome.reply["result"].get("path_end_unix_s")
        if end is not None:
            ends.append(end)
    if args.arrive_together and len(ends) > 1:
        print(f"group: paths ended within {1000 * (max(ends) - min(ends)):.1f} ms of each other")
    failed = [o for o in outcomes if o.error is not None]
    if failed:
        print(f"group: {len(failed)} of {len(outcomes)} heads failed: {', '.join(o.name for o in failed)}",
              file=sys.stderr)
        return max(o.exit_code for o in failed)
    return 0


def _follow(session, prefix: str, names: list[str]) -> int:
    """Each stdin line (a JSON command; `frame` defaults to world) goes to every head's target."""
    from ...network import wire
    from ...network.group import publish_to_all

    publishers = publish_to_all(session, prefix, names)
    bad = 0
    for number, line in enumerate(sys.stdin, start=1):
        if not line.strip():
            continue
        try:
            command = wire.decode(line.encode("utf-8"))
        except wire.PayloadError as err:
            bad += 1
            print(f"pantilt group: stdin:{number}: {err}", file=sys.stderr)
            continue
        command.setdefault("frame", "world")
        for publisher in publishers:
            publisher.command(command)
    for publisher in publishers:
        publisher.close()
    return 2 if bad else 0
