"""`pantilt setup --sim`: the wizard on an emulated head out of the box (every servo of the
packaged configuration, or of `--config FILE`'s, at ID 1 and its model's factory baud rate: X-series
57600, AX 1 Mbps, MX on 1.0 57600; their replies colliding), with a hand to turn it.

The hand's words (an answers file's `hand:`, or a line `hand ...` at the terminal): one or more
actions separated by commas, each `JOINT DEG` (turn that servo's horn by DEG, its own
increasing-ticks sense), `JOINT unplug` or `JOINT plug`: "pan 30", "tilt unplug, pan -12.5".
"""
from __future__ import annotations

import contextlib
import math
from typing import Any, Callable, Iterator

from pantilt.drivers.protocol1_models import FACTORY_BAUD_RATES as PROTOCOL1_FACTORY_BAUD_RATES
from pantilt.sim.factory_new import FACTORY_BAUD_RATE, factory_new
from pantilt.sim.hand import Hand
from pantilt.sim.virtual import VirtualBus

from ..runtime import sim_factory
from ..settings.model import DEFAULT_HEAD, HeadConfig


def hand_action(hand: Hand) -> Callable[[str], None]:
    """Runs the hand's words (module docstring) on `hand`; ValueError naming what is wrong."""
    def act(text: str) -> None:
        for part in (p.strip() for p in text.split(",")):
            words = part.split()
            if len(words) != 2:
                raise ValueError(f"expected JOINT DEG, JOINT plug or JOINT unplug, got {part!r}")
            name, what = words
            if what in ("plug", "unplug"):
                hand.plug(name, what == "plug")
                continue
            try:
                degrees = float(what)
            except ValueError:
                raise ValueError(f"{name}: expected degrees, plug or unplug, got {what!r}") from None
            if not math.isfinite(degrees):
                raise ValueError(f"{name}: expected a finite number of degrees, got {what!r}")
            hand.turn_deg(name, degrees)
    return act


@contextlib.contextmanager
def configured_head(head: HeadConfig) -> Iterator[tuple[Any, Callable[[str], None]]]:
    """(device, hand action) of `head`'s servos as configured (IDs, baud rate, horns at the zero)."""
    with sim_factory.kept_emulator(head.with_bus(port=sim_factory.SIM_PORT)) as emulator:
        device = emulator.link if isinstance(emulator, VirtualBus) else emulator.port_path
        yield device, hand_action(Hand(emulator, [joint.name for joint in head.joints]))


def factory_baud_rate(head: HeadConfig) -> int:
    """The bit rate `head`'s pan servo ships at (X-series and MX 57600, AX 1 Mbps): the emulator's
    bus rate; each servo's own Baud Rate register is its model's (`sim.factory_new`)."""
    if int(head.bus.protocol) == 2:
        return FACTORY_BAUD_RATE
    return PROTOCOL1_FACTORY_BAUD_RATES[head.pan.model[:2]]


@contextlib.contextmanager
def factory_new_head(head: HeadConfig = DEFAULT_HEAD) -> Iterator[tuple[Any, Callable[[str], None]]]:
    """(device, hand action) of a factory-new emulated `head` for the block; port `sim` within it
    is that emulator (`sim_factory.kept_emulator`). On virtual time inside `virtual_sim()`."""
    shipped = head.with_bus(port=sim_factory.SIM_PORT, baud_rate=factory_baud_rate(head))
    with sim_factory.kept_emulator(shipped, prepare=factory_new) as emulator:
        device = emulator.link if isinstance(emulator, VirtualBus) else emulator.port_path
        yield device, hand_action(Hand(emulator, [joint.name for joint in head.joints]))
