"""`pantilt sim --factory-new [--hand PATH]`: the emulated head as it comes out of the box, and a
hand to turn it (for `pantilt setup` in CI, or to try the wizard without servos).

--factory-new serves every configured servo as shipped: ID 1 at its model's factory baud rate
(X-series and MX on 1.0 firmware 57600, AX-12A/18A 1 Mbps), their replies colliding when several
answer (`pantilt.sim.factory_new`); it implies --match-baud (a servo hears only its own baud rate,
which the setup changes). --collide ID puts every configured servo at ID ID instead, each at the
configured baud rate (two servos set up alike elsewhere), replies colliding too. --hand PATH
serves a Unix socket of JSON-lines commands that turn a servo whose torque is off or unplug it,
naming the servo by its joint in the configuration (`pantilt.sim.hand`): `{"joint": "pan",
"turn_deg": 30}`, `{"joint": "tilt", "plug": false}`. --hard-stop ID:MIN_DEG:MAX_DEG (repeatable) puts mechanical
stops on servo ID's shaft at those degrees of its own position from its centre tick (2048 on
X-series and MX, 512 on AX): driven into one, the servo stalls (the emulator's load model:
`set_hard_stops`).
"""
from __future__ import annotations

import argparse
import os
from dataclasses import dataclass

from pantilt.dynamixel.models import units_of
from pantilt.sim.factory_new import collide, factory_new
from pantilt.sim.hand import Hand, ticks_per_deg
from pantilt.sim.hand_socket import HandServer

from ..errors import UsageError
from ..settings.model import HeadConfig
from ..setup.emulator import factory_baud_rate
from .commands.common import servo_id


def add_new_head_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--factory-new", action="store_true",
                        help="every configured servo as shipped: ID 1 at its factory baud rate (X-series and MX "
                             "57600, AX 1000000), replies colliding when several answer (for `pantilt setup`)")
    parser.add_argument("--collide", type=servo_id, metavar="ID",
                        help="every configured servo at ID ID, at the configured baud rate (two servos set up "
                             "alike), replies colliding (for `pantilt setup`)")
    parser.add_argument("--hand", metavar="PATH",
                        help='serve a Unix socket at PATH of JSON-lines hand commands: {"joint": "pan", '
                             '"turn_deg": 30} turns a servo whose torque is off, {"joint": "tilt", "plug": false} '
                             "unplugs it")
    parser.add_argument("--hard-stop", type=hard_stop, action="append", default=[], metavar="ID:MIN_DEG:MAX_DEG",
                        help="mechanical stops of servo ID at MIN_DEG and MAX_DEG of its position from its centre "
                             "tick (repeatable): driven into one it stalls, its current rising (for --find-limits)")


@dataclass(frozen=True)
class HardStop:
    servo_id: int
    min_deg: float
    max_deg: float

    def ticks(self, servo) -> tuple[float, float]:
        """The stops in `servo`'s Present Position ticks (X-series and MX: 2048 at the centre, 4096
        a turn; AX: 512, 1023 over 300 deg)."""
        centre, per_deg = servo.rules.centre_ticks(servo), ticks_per_deg(servo)
        return centre + self.min_deg * per_deg, centre + self.max_deg * per_deg


def hard_stop(text: str) -> HardStop:
    """`--hard-stop ID:MIN_DEG:MAX_DEG`."""
    parts = text.split(":")
    try:
        if len(parts) != 3:
            raise ValueError
        stop = HardStop(int(parts[0]), float(parts[1]), float(parts[2]))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected ID:MIN_DEG:MAX_DEG (e.g. 1:-90:90), got {text!r}") from None
    if not (0 <= stop.servo_id <= 252 and -180.0 <= stop.min_deg < 0.0 < stop.max_deg <= 180.0):
        raise argparse.ArgumentTypeError(f"expected an ID 0..252 and -180 <= MIN_DEG < 0 < MAX_DEG <= 180 "
                                         f"(degrees from the centre tick), got {text!r}")
    return stop


def new_head_config(args: argparse.Namespace, head: HeadConfig) -> HeadConfig:
    """The head to build the emulator from: at the factory baud rate with --factory-new."""
    if args.hand and os.path.lexists(args.hand):
        raise UsageError(f"--hand {args.hand}: exists; refusing to replace it (remove it or choose another path)")
    models = {joint.servo_id: joint.model for joint in head.joints}
    for stop in args.hard_stop:
        if stop.servo_id not in models:
            raise UsageError(f"--hard-stop {stop.servo_id}:...: no servo with ID {stop.servo_id} in the "
                             f"configuration (IDs: {sorted(models)})")
        half_deg = _half_range_deg(models[stop.servo_id])
        if max(-stop.min_deg, stop.max_deg) > half_deg:
            raise UsageError(f"--hard-stop {stop.servo_id}:{stop.min_deg:g}:{stop.max_deg:g}: outside "
                             f"{models[stop.servo_id]}'s -{half_deg:g}..+{half_deg:g} deg from its centre tick")
    if args.factory_new and args.collide is not None:
        raise UsageError("--collide: not with --factory-new (which puts every servo at ID 1 already)")
    return head.with_bus(baud_rate=factory_baud_rate(head)) if args.factory_new else head


def _half_range_deg(model: str) -> float:
    """Half a model's position range, deg (X-series and MX 180, AX 150)."""
    units = units_of(model)
    count = units.max_ticks - units.min_ticks + 1
    full_turn = abs(count / units.ticks_per_deg - 360.0) < 1.0
    return round((count if full_turn else count - 1) / units.ticks_per_deg / 2, 1)


def prepare_new_head(args: argparse.Namespace, head: HeadConfig, bus) -> HandServer | None:
    """Make `bus` (not yet serving) factory-new if asked; the hand server to start, if asked."""
    for stop in args.hard_stop:       # by the configured ID: a factory-new servo's own is 1
        servo = next(s for s in bus.servos if s.spec.servo_id == stop.servo_id)
        servo.set_hard_stops(*stop.ticks(servo))
    if args.factory_new:
        factory_new(bus)
        bus.match_baud = True
    elif args.collide is not None:
        collide(bus, args.collide)
        bus.match_baud = True
    if not args.hand:
        return None
    return HandServer(Hand(bus, [joint.name for joint in head.joints]), args.hand)
