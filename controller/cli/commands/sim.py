"""`pantilt sim`: serve the configured servos on an emulated bus behind a pseudo-terminal.

Prints the pty path as the first line of stdout (flushed) so a script can read it, optionally
links it at --link PATH (removed at exit), and serves until SIGINT/SIGTERM, then exits 0. With
--camera HOST:PORT it also serves a simulated camera on the emulated head (controller/simcam/) and
prints the stream's http:// URL as the second line.

A link is owned through `PATH.pid` ("pantilt sim PID PTY"), written next to it: a link whose owner
is still a running `pantilt sim` is never taken over (that would cut its clients off, and delete the
link at exit); a link left by one that died (SIGKILL, a crash) is replaced, even when its
/dev/pts/N has since been reused. A link without a pid file is replaced only when it dangles.
"""
from __future__ import annotations

import argparse
import os
import signal
import sys
import threading

from pantilt.sim.bus import SimBus
from pantilt.sim.faults import SCHEDULED_KINDS, FaultConfig, FaultSpecError, parse_fault_spec

from ...errors import BusError, UsageError
from ...runtime.sim_factory import sim_bus_for
from ..sim_camera import add_camera_arguments, prepare_camera
from ..sim_new_head import add_new_head_arguments, new_head_config, prepare_new_head
from .common import add_config_argument, load_head_config


def _rate(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a probability 0..1, got {text!r}") from None
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"expected a probability 0..1, got {text!r}")
    return value


MAX_LATENCY_MS = 10_000.0   # far beyond any servo's reply (and any client's timeout)


def _latency_ms(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got {text!r}") from None
    if not 0 <= value <= MAX_LATENCY_MS:
        raise argparse.ArgumentTypeError(f"expected a number >= 0 and at most {MAX_LATENCY_MS:g} ms, got {text!r}")
    return value


def _fault(text: str):
    try:
        return parse_fault_spec(text)
    except FaultSpecError as err:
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
    parser.add_argument("--latency-ms", type=_latency_ms, default=0.0, metavar="MS",
                        help="extra delay before every reply, milliseconds")
    parser.add_argument("--wire-timing", action="store_true",
                        help="delay replies by their byte time at the configured baud rate")
    parser.add_argument("--fault", type=_fault, action="append", default=[], metavar="KIND:ID@SECONDS",
                        help=f"scheduled fault, repeatable; KIND: {', '.join(SCHEDULED_KINDS)} "
                             "(e.g. unplug:1@2.5 = servo 1 goes silent 2.5 s after start)")
    parser.add_argument("--match-baud", action="store_true",
                        help="servos answer only when the client's pty speed is within 3 %% (the UART "
                             "tolerance) of their Baud Rate, at any standard or custom rate")
    parser.add_argument("--seed", type=int, default=None, help="seed of the fault random draws")
    parser.add_argument("--stats", action="store_true",
                        help="at exit, print on stderr how long the emulator took per request (with --camera, "
                             "also how many frames it captured and skipped)")
    add_camera_arguments(parser)
    add_new_head_arguments(parser)
    parser.epilog = OUTPUT_FLUSH_NOTE


# Measured by benchmarks/flush_loss.py (docs/cli.md#pantilt-sim): no emulator can avoid it on a pty.
OUTPUT_FLUSH_NOTE = (
    "A client's output flush can lose its last packet here: pyserial's reset_output_buffer() "
    "(tcflush TCOFLUSH; pypot calls it before every packet) discards bytes the kernel has not yet "
    "passed from the pty to the emulator, so a packet with no reply (SYNC_WRITE, a broadcast) "
    "written just before it is often lost, where a USB adapter has already sent it. Workaround: "
    "do not flush the output on the emulator (a pty has no transmit queue to empty), e.g. "
    "serial.Serial.reset_output_buffer = lambda self: None in the client.")


def run(args: argparse.Namespace) -> int:
    head = new_head_config(args, load_head_config(args))
    faults = _faults(args, head)
    bus = sim_bus_for(head, faults, wire_timing=args.wire_timing, match_baud=args.match_baud)
    hand = prepare_new_head(args, head, bus)
    # the camera's flags, scene file and address are checked before anything is served
    camera = prepare_camera(args, head, bus, warn=lambda text: print(f"pantilt sim: {text}", file=sys.stderr))
    stop = threading.Event()
    previous = {sig: signal.signal(sig, lambda *_: stop.set()) for sig in (signal.SIGINT, signal.SIGTERM)}
    _raise_priority()
    linked = False
    try:
        bus.start()
        if hand is not None:     # listening before the pty is printed: a script may connect at once
            hand.start()
        if args.link:
            _claim_link(args.link, bus.port_path)
            linked = True
        print(bus.port_path, flush=True)
        if camera is not None:
            print(camera.start().url, flush=True)
        shared_id = 1 if args.factory_new else args.collide
        servos = ", ".join(f"{j.name} ID {j.servo_id if shared_id is None else shared_id} {j.model}"
                           for j in head.joints)
        print(f"pantilt sim: serving {servos} on {bus.port_path}"
              + (f" (link {args.link})" if linked else "") + "; Ctrl-C to stop", file=sys.stderr, flush=True)
        while not stop.wait(0.5):
            if not bus.running:
                raise BusError("the simulated bus stopped unexpectedly")
    except OSError as err:
        raise UsageError(f"cannot serve the simulated bus: {err}") from err
    finally:
        if hand is not None:
            hand.close()
        if camera is not None:
            camera.close()
        bus.close()
        if args.stats:
            _print_stats(bus, camera)
        if linked:
            _release_link(args.link, bus.port_path)
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return 0


def _faults(args: argparse.Namespace, head) -> FaultConfig:
    """The --fault and rate flags checked against the configured servos (before anything is served)."""
    ids = {j.servo_id for j in head.joints}
    for fault in args.fault:
        if fault.servo_id not in ids:
            raise UsageError(f"--fault {fault.kind}:{fault.servo_id}@{fault.at_s:g}: no servo with ID "
                             f"{fault.servo_id} in the configuration (IDs: {sorted(ids)})")
        if int(head.bus.protocol) == 1 and fault.kind in ("encoder", "shock"):
            raise UsageError(f"--fault {fault.kind}:{fault.servo_id}@{fault.at_s:g}: Protocol 1.0 servos report "
                             "no such error (their status byte has overload, overheat and voltage)")
    if args.link:
        _check_link_free(args.link)
    try:
        return FaultConfig(drop_rate=args.drop_rate, corrupt_rate=args.corrupt_rate,
                           garbage_rate=args.garbage_rate, latency_ms=args.latency_ms,
                           scheduled=args.fault, seed=args.seed)
    except FaultSpecError as err:   # the flags' own checks come first; this is the emulator's word
        raise UsageError(str(err)) from err


# ------------------------------------------------------------------ --link ownership
PID_FILE_SUFFIX = ".pid"
_PID_FILE_TAG = "pantilt sim"


def _pid_file(link: str) -> str:
    return link + PID_FILE_SUFFIX


def _link_owner(link: str) -> tuple[int, str] | None:
    """(pid, pty) from the link's pid file; None when there is none. UsageError when a file of
    that name is not one of ours (never overwritten)."""
    path = _pid_file(link)
    try:
        with open(path, encoding="utf-8") as f:
            words = f.read().split()
    except FileNotFoundError:
        return None
    except (OSError, UnicodeDecodeError) as err:
        raise UsageError(f"--link {link}: cannot read {path}: {err}") from None
    if len(words) != 4 or " ".join(words[:2]) != _PID_FILE_TAG or not words[2].isdigit():
        raise UsageError(f"--link {link}: {path} exists and is not a `pantilt sim` pid file; "
                         "refusing to replace it")
    return int(words[2]), words[3]


def _is_running_sim(pid: int) -> bool:
    """True when process `pid` exists and (where /proc tells) is a `pantilt sim`."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass                               # exists, another user's
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as f:
            argv = f.read().decode(errors="replace").split("\0")
    except OSError:
        return True                        # no /proc to tell: assume it is
    return "sim" in argv and any("pantilt" in arg for arg in argv)


def _check_link_free(link: str) -> None:
    """UsageError unless --link PATH may be (re)made by this sim (see the module docstring)."""
    if os.path.lexists(link) and not os.path.islink(link):
        raise UsageError(f"--link {link}: exists and is not a symlink; refusing to replace it")
    owner = _link_owner(link)
    if owner is not None:
        pid, pty = owner
        if pid != os.getpid() and _is_running_sim(pid):
            raise UsageError(f"--link {link}: served by another `pantilt sim` (pid {pid}, on {pty}); "
                             "stop it or choose another --link")
    elif os.path.islink(link) and os.path.exists(link):
        raise UsageError(f"--link {link}: points to {os.path.realpath(link)}, which exists, and no "
                         f"`pantilt sim` owns it (no {_pid_file(link)}); remove the link or choose another --link")


def _claim_link(link: str, pty: str) -> None:
    """Write the pid file (exclusively: two sims starting at once cannot both win), then the link."""
    _check_link_free(link)
    path = _pid_file(link)
    if _link_owner(link) is not None:      # its owner is gone: checked just above
        os.unlink(path)
    try:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
    except FileExistsError:
        raise UsageError(f"--link {link}: another `pantilt sim` claimed it just now") from None
    with os.fdopen(fd, "w", encoding="utf-8") as f:
        f.write(f"{_PID_FILE_TAG} {os.getpid()} {pty}\n")
    try:
        if os.path.islink(link):
            os.unlink(link)
        os.symlink(pty, link)
    except OSError:
        os.unlink(path)
        raise


def _release_link(link: str, pty: str) -> None:
    """Remove the link and pid file, each only if it is still this sim's."""
    try:
        if os.readlink(link) == pty:
            os.unlink(link)
    except OSError:
        pass
    try:
        if _link_owner(link) == (os.getpid(), pty):
            os.unlink(_pid_file(link))
    except (OSError, UsageError):
        pass


SIM_NICE = -10   # the emulator stands in for hardware, which never waits for a CPU


def _raise_priority() -> None:
    """Run ahead of CPU-bound processes where allowed (root, CAP_SYS_NICE): a descheduled emulator
    answers late, which a client takes for lost replies. Without the right it runs as it is."""
    try:
        os.setpriority(os.PRIO_PROCESS, 0, min(os.getpriority(os.PRIO_PROCESS, 0), SIM_NICE))
    except (OSError, AttributeError):
        pass


def _print_stats(bus: SimBus, camera) -> None:
    _print_bus_stats(bus)
    if camera is not None:
        frames = camera.frames
        print(f"pantilt sim: camera: {frames.captured} frames captured, {frames.dropped} slots skipped "
              f"(too busy), {frames.failed} failed", file=sys.stderr, flush=True)


def _print_bus_stats(bus: SimBus) -> None:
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
