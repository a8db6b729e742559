"""`--remote NAME`: move-to, home, status, torque and run on a served head (`pantilt serve --zenoh`).

Each command's `run()` hands over here when --remote is given; what the head replies is printed
as the command prints it locally, and its error ends the command with the error's exit code.
Not a command itself: the options of the network are shared with `serve`, `heads` and `group`.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from types import SimpleNamespace

from ...errors import UsageError
from ...network.zenoh_setup import DEFAULT_PREFIX, NetworkOptions
from ..bad_lines import BadLines

# flags of the local bus that mean nothing for a head served elsewhere (its own configuration rules)
LOCAL_ONLY = ("config", "port", "sim", "trace", "trace_max_mb", "dry_run", "from_pan", "from_tilt", "plot", "rate",
              "through", "timeout")


def add_network_arguments(parser: argparse.ArgumentParser, *, serving: bool = False) -> None:
    group = parser.add_argument_group("network (Eclipse Zenoh; multicast discovery off unless --scout)")
    group.add_argument("--connect", action="append", default=[], metavar="ENDPOINT",
                       help="a Zenoh endpoint to connect to, e.g. tcp/10.0.0.5:7447 (repeatable)")
    if serving:
        group.add_argument("--listen", action="append", default=[], metavar="ENDPOINT",
                           help="a Zenoh endpoint to listen on, e.g. tcp/0.0.0.0:7447 (repeatable)")
    group.add_argument("--zenoh-config", metavar="FILE",
                       help="a Zenoh configuration file (JSON5: TLS, access control, ...); flags apply on top")
    group.add_argument("--prefix", default=DEFAULT_PREFIX, metavar="PREFIX",
                       help=f"the key prefix of the group of heads (default {DEFAULT_PREFIX})")
    group.add_argument("--scout", action="store_true",
                       help="also find peers by multicast scouting (off by default: heads on one network "
                            "never find each other unless told where)")
    group.add_argument("--mode", choices=("peer", "client"), default="peer",
                       help="Zenoh mode: peer (default) or client (through a router)")


def add_remote_argument(parser: argparse.ArgumentParser) -> None:
    """--remote NAME and the network flags; the help names this command's flags LOCAL_ONLY refuses
    with it (call it after the command's other flags are added)."""
    local = [action.option_strings[0] for action in parser._actions
             if action.dest in LOCAL_ONLY and action.option_strings]
    parser.add_argument("--remote", metavar="NAME",
                        help="run on the head served as NAME (`pantilt serve --zenoh`) instead of a local bus"
                             + (f"; local only, not with --remote: {', '.join(local)}" if local else ""))
    add_network_arguments(parser)


def network_options(args: argparse.Namespace) -> NetworkOptions:
    return NetworkOptions(connect=tuple(args.connect), listen=tuple(getattr(args, "listen", ()) or ()),
                          config_file=args.zenoh_config, scout=args.scout, mode=args.mode, prefix=args.prefix)


def check_local_flags(args: argparse.Namespace) -> None:
    """Flags that need --remote, and local flags --remote cannot take: UsageError naming them."""
    network_given = args.connect or args.zenoh_config or args.scout or args.prefix != DEFAULT_PREFIX \
        or args.mode != "peer"
    if args.remote is None:
        if network_given:
            raise UsageError("--connect, --zenoh-config, --prefix, --scout and --mode go with --remote NAME")
        return
    for name in LOCAL_ONLY:
        value = getattr(args, name, None)
        if value not in (None, False):
            flag = "--" + name.replace("_", "-")
            raise UsageError(f"{flag} does not go with --remote (the served head uses its own configuration and bus)")


def _remote_head(args: argparse.Namespace):
    from ...network.remote import RemoteHead

    return RemoteHead(args.remote, network_options(args))


def _print_line(stream: str, text: str) -> None:
    print(text, file=sys.stderr if stream == "stderr" else sys.stdout, flush=True)


def move_to(args: argparse.Namespace) -> int:
    if args.accel == math.inf:   # a velocity step locally; the wire's JSON has no infinity
        raise UsageError("--accel inf does not go with --remote (a served head takes a finite --accel)")
    fields = {"pan_deg": args.pan, "tilt_deg": args.tilt, "quat": args.quat, "look_at": args.look_at}
    motion = {"speed_dps": args.speed, "accel_dps2": args.accel, "jerk_dps3": args.jerk, "path": args.path,
              "duration_s": args.duration}
    with _remote_head(args) as head:
        head.move_to(**fields, on_line=_print_line, **motion)
    return 0


def home(args: argparse.Namespace) -> int:
    with _remote_head(args) as head:
        head.home(args.speed, on_line=_print_line)
    return 0


def run_sequence(args: argparse.Namespace) -> int:
    with _remote_head(args) as head:
        head.run(args.file, on_line=_print_line)
    return 0


def torque(args: argparse.Namespace) -> int:
    with _remote_head(args) as head:
        head.torque(args.state == "on", on_line=_print_line)
    return 0


def status(args: argparse.Namespace) -> int:
    from ...errors import PantiltError
    from ..status_table import status_table

    try:
        with _remote_head(args) as head:
            document = head.status_document()
    except PantiltError as err:
        if args.json:   # as locally: a script reading stdout gets a document either way
            print(json.dumps({"remote": args.remote, "ok": False, "error": str(err), "exit_code": err.exit_code},
                             indent=2))
        raise
    problems, notes = document.pop("problems", []), document.pop("notes", [])
    if args.json:
        print(json.dumps(document, indent=2))
    else:
        where = f"sim ({document['device']})" if document["port"] == "sim" else document["device"]
        print(f"bus {where} at {document['baud_rate']} baud")
        # ServoStatus's one derived field, computed as it computes it
        print(status_table([SimpleNamespace(**servo, model_ok=servo.get("reported_model") == servo.get("model"))
                      for servo in document["servos"]]))
    for problem in problems:
        print(f"pantilt status: {problem}", file=sys.stderr)
    for note in notes:
        print(f"pantilt status: note: {note}", file=sys.stderr)
    return 0 if document["ok"] else 1


SETTLE_CAP_S = 600.0   # at the end of input, how long a head may take to come to rest at all
SETTLE_TIMEOUT_S = 2.0   # ... and to settle once at rest (the packaged motion.settle_timeout_s)


def follow(args: argparse.Namespace) -> int:
    """`pantilt follow --remote NAME`: each JSON line of stdin goes to the head's `target` key, as
    `pantilt follow` reads them (a bad line: one warning with its number, skipped). End of input:
    the last target stops moving (a zero offset from it), the head settles there, and the same
    summary line as locally. (For follow.py: `if args.remote: return remote.follow(args)`.)"""
    from ...errors import MotionError
    from ...network import wire
    from ...network.server import check_frame

    good = 0
    last: dict = {}
    bad_lines = BadLines(lambda text: print(f"pantilt follow: warning: {text}", file=sys.stderr, flush=True))
    with _remote_head(args) as head, head.follow() as live:
        commands_before = head.state().get("commands", 0)
        for number, line in enumerate(sys.stdin, start=1):
            if not line.strip():
                continue
            try:
                command = wire.decode(line.encode("utf-8", "surrogateescape"))
                check_frame(command)
            except UsageError as err:
                bad_lines.bad(number, str(err))
                continue
            live.command(command)
            good += 1
            last = command
        bad_lines.finish()
        bad = bad_lines.count
        sent = commands_before + good
        if good and any(last.get(k) for k in ("pan_rate", "tilt_rate", "omega")):
            # a moving target: once taken up (commands coalesce), held where it is now, not moving on
            _settled_state(head, sent, SETTLE_CAP_S, taken_only=True)
            live.command({"by": {"pan": 0, "tilt": 0}})
            sent += 1
        state = _settled_state(head, sent, SETTLE_TIMEOUT_S)
        if state is None:
            raise MotionError(f"end of input: head {head.name} did not settle on its last target")
    skipped = f", {bad} bad line{'s' * (bad != 1)} skipped" if bad else ""
    print(f"followed {good} command{'s' * (good != 1)}{skipped}; settled at pan {state['pan']:.2f} deg, "
          f"tilt {state['tilt']:.2f} deg")
    return 0


def _settled_state(head, commands: int, settle_timeout_s: float, taken_only: bool = False) -> dict | None:
    """The head's state once it got `commands` commands, took up every one and rests on its
    target (`taken_only`: once it took them up); None when it rests elsewhere for longer than
    `settle_timeout_s` (or never rests within SETTLE_CAP_S)."""
    import time

    deadline_s = time.monotonic() + SETTLE_CAP_S
    resting_since_s = None
    while time.monotonic() < deadline_s:
        state = head.state()
        received = state.get("commands", 0)
        taken = received >= commands and state.get("last_command") == received
        if taken and (taken_only or state.get("settled")):
            return state
        if received >= commands and state.get("pan_dps") == 0.0 and state.get("tilt_dps") == 0.0:
            resting_since_s = resting_since_s or time.monotonic()
            if time.monotonic() - resting_since_s > settle_timeout_s:
                return None
        else:
            resting_since_s = None
        time.sleep(0.05)
    return None
