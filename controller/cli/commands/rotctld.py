"""`pantilt rotctld`: the head as a Hamlib rotctld-compatible az/el rotator on TCP.

gpredict, SatNOGS, Hamlib's `rotctl -m 2 -r HOST:PORT` and other rotator clients drive it as they
drive Hamlib's own `rotctld`. Prints `pantilt rotctld: listening on HOST:PORT` (flushed) once the
head is started and the port is open (`--listen 127.0.0.1:0` picks a free port: read it there);
serves until SIGINT/SIGTERM (the head decelerates, the exit policy applies, exit 130/143) or a
fault (exit 1). Only loopback by default: the protocol has no authentication, so another address
needs `--allow-from NETWORK` as well (the clients allowed, by address) and is warned about.
"""
from __future__ import annotations

import argparse
import ipaddress
import sys

from ...errors import UsageError
from ...runtime.head import Head
from .common import (
    add_bus_arguments,
    add_config_argument,
    add_trace_cap_argument,
    at_least,
    check_output_paths,
    finite_float,
    load_head_config,
    simulated_note,
    trace_max_bytes,
    trace_outputs,
)

DEFAULT_LISTEN = "127.0.0.1:4533"
MAX_CLIENTS = 64
MAX_TOLERANCE_DEG = 90.0
MAX_JOG_TIMEOUT_S = 60.0      # the live session's own bound on a jog's dead-man


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--listen", metavar="HOST:PORT", default=DEFAULT_LISTEN,
                        help=f"address to serve (default {DEFAULT_LISTEN}; IPv6 as [::1]:4533; port 0: any "
                             "free port, printed); a non-loopback address also needs --allow-from")
    parser.add_argument("--allow-from", type=_network, action="append", default=[], metavar="NETWORK",
                        help="client addresses served besides loopback, e.g. 192.168.1.20 or 192.168.1.0/24 "
                             "(repeatable; needed for a non-loopback --listen): the rotctld protocol carries no "
                             "credentials, so the client's address is what is checked; any other client is "
                             "refused (prefer an SSH tunnel to 127.0.0.1 across untrusted networks)")
    add_config_argument(parser)
    add_bus_arguments(parser)
    parser.add_argument("--trace", metavar="FILE.csv", help="write one row per control tick")
    add_trace_cap_argument(parser)
    parser.add_argument("--tolerance", type=_tolerance, default=0.0, metavar="DEG",
                        help="ignore a P closer than DEG (boresight angle) to the current target: tiny updates "
                             "do not move the head (default 0: every P counts)")
    parser.add_argument("--track", choices=("smooth", "plain"), default="smooth",
                        help="smooth: estimate the target's rate from successive Ps and move on with it "
                             "between them (default); plain: go to each P and stop there")
    parser.add_argument("--max-clients", type=_max_clients, default=8, metavar="N",
                        help=f"connections served at once (1..{MAX_CLIENTS}, default 8); more are closed at once")
    parser.add_argument("--idle-timeout", type=at_least(0.1, "s"), metavar="S",
                        help="drop a client silent for S seconds (default: never)")
    parser.add_argument("--jog-timeout", type=at_least(0.1, "s", maximum=MAX_JOG_TIMEOUT_S), default=30.0,
                        metavar="S", help="an M jog stops after S seconds unless renewed by another M "
                                          f"(default 30, at most {MAX_JOG_TIMEOUT_S:g}); S stops it at once")


def _tolerance(text: str) -> float:
    value = finite_float(text)
    if not 0.0 <= value <= MAX_TOLERANCE_DEG:
        raise argparse.ArgumentTypeError(f"expected 0..{MAX_TOLERANCE_DEG:g} deg, got {text!r}")
    return value


def _max_clients(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer 1..{MAX_CLIENTS}, got {text!r}") from None
    if not 1 <= value <= MAX_CLIENTS:
        raise argparse.ArgumentTypeError(f"expected an integer 1..{MAX_CLIENTS}, got {text!r}")
    return value


def parse_listen(text: str) -> tuple[str, int, bool]:
    """(host, port, loopback) of a --listen value; UsageError naming the grammar otherwise."""
    grammar = "expected HOST:PORT with an IP address or localhost, e.g. 127.0.0.1:4533, [::1]:4533, 0.0.0.0:4533"
    host, sep, port_text = text.rpartition(":")
    if not sep or not host:
        raise UsageError(f"--listen {text!r}: {grammar}")
    if host.startswith("[") and host.endswith("]"):
        host = host[1:-1]
    if host == "localhost":
        host = "127.0.0.1"
    try:
        address = ipaddress.ip_address(host)
    except ValueError:
        raise UsageError(f"--listen {text!r}: {host!r} is not an IP address; {grammar}") from None
    if not port_text.isdigit() or not 0 <= int(port_text) <= 65535:
        raise UsageError(f"--listen {text!r}: the port must be 0..65535 (0: any free port); {grammar}")
    return str(address), int(port_text), address.is_loopback


def _network(text: str):
    """argparse type of --allow-from: an address or a network (CIDR)."""
    import ipaddress

    try:
        return ipaddress.ip_network(text.strip(), strict=False)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an IP address or network such as 192.168.1.0/24, "
                                         f"got {text!r}") from None


def run(args: argparse.Namespace) -> int:
    from ...rotator.server import RotctldServer
    from ...rotator.service import RotatorService
    from ...service import HeadService

    host, port, loopback = parse_listen(args.listen)
    if not loopback and not args.allow_from:
        raise UsageError(f"--listen {args.listen} is not a loopback address: anyone who can reach it could move "
                         "the head (the rotctld protocol has no authentication); name the clients to serve with "
                         "--allow-from NETWORK (their addresses are checked), or use an SSH tunnel to 127.0.0.1")
    head_config = load_head_config(args)
    max_bytes = trace_max_bytes(args)
    check_output_paths(trace_outputs(args), [("configuration file", head_config.source)], port=head_config.bus.port)
    if not loopback:
        allowed = ", ".join(str(n) for n in args.allow_from)
        _err(f"warning: serving {host}:{port}, not loopback, to clients from {allowed}: the rotctld protocol has "
             "no authentication, only their addresses are checked (which a host on that network can forge); "
             "keep it behind a firewall or use an SSH tunnel")
    try:
        server_socket = RotctldServer(None, host, port, max_clients=args.max_clients,
                                      idle_timeout_s=args.idle_timeout, log=_err, allowed=args.allow_from)
    except OSError as err:          # the port is taken, the address is not this machine's, ...
        raise UsageError(f"--listen {args.listen}: cannot serve it: {err.strerror or err}") from err
    with server_socket as server, Head.open(head_config, warn=_err, handle_signals=True) as head:
        note = simulated_note(head_config)
        if note:
            print(note, flush=True)
        service = HeadService(head_config, head=head, restart=False,
                              follow={"trace": args.trace, "trace_max_bytes": max_bytes})
        service.start()      # in the main thread: its stop signals end the session (exit 130/143)
        try:
            server.service = RotatorService(head_config, service, tolerance_deg=args.tolerance,
                                            jog_timeout_s=args.jog_timeout, feed_forward=args.track == "smooth",
                                            note=_err)
            bound_host, bound_port = server.address
            shown = f"[{bound_host}]" if ":" in bound_host else bound_host
            print(f"pantilt rotctld: listening on {shown}:{bound_port}", flush=True)
            server.serve(keep_going=lambda: service.running)
        except BaseException:
            service.close(raise_errors=False)
            raise
        service.close()      # what ended the session (a signal: exit 130/143, a fault: 1)
    return 0


def _err(text: str) -> None:
    print(f"pantilt rotctld: {text}", file=sys.stderr, flush=True)
