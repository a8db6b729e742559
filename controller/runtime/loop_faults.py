"""The live loop's invariant: any exception inside it, of any type, takes the fault path.

The loop runs each part of a tick (taking a command, the generator's step, the read-back, the
state published to a callback, ...) inside `FaultGuard.part(name)`. The first exception there
becomes the loop's stop reason: the generator is told to stop (within the acceleration and jerk
limits) and the loop keeps ticking until the head rests, then raises it; the session applies the
exit policy. A foreign exception (an AttributeError, a callback's ZeroDivisionError) is raised
as `LiveLoopFault`, a `PantiltError`, `from` the original. A generator that itself fails is
replaced by a fresh one braking from the same state (`braking_generator`).
"""
from __future__ import annotations

from contextlib import contextmanager
from typing import Callable, Iterator

from ..errors import MotionError, PantiltError
from ..live.generator import OnlineGenerator, Stop


class LiveLoopFault(MotionError):
    """An unexpected error inside the live loop (a bug, a callback's error): the head was braked
    to rest within its limits and the exit policy applied. Its `__cause__` is the original."""


def as_pantilt_error(err: BaseException, where: str) -> PantiltError:
    """`err` itself when it is a PantiltError, else a LiveLoopFault saying what and where, from it."""
    if isinstance(err, PantiltError):
        return err
    fault = LiveLoopFault(f"live loop: unexpected {type(err).__name__} while {where}: {err}")
    fault.__cause__ = err
    return fault


def at_rest_fault(fault: LiveLoopFault, pan_deg: float, tilt_deg: float) -> LiveLoopFault:
    """The same fault, worded with where the head came to rest."""
    rested = LiveLoopFault(f"{fault}; decelerated to a stop at pan {pan_deg:.1f} deg, tilt {tilt_deg:.1f} deg")
    rested.__cause__ = fault.__cause__
    return rested


class FaultGuard:
    """Holds the loop's stop reason; `part(where)` turns an exception in a part of a tick into it."""

    def __init__(self, brake: Callable[[], None]):
        self.stopping: BaseException | None = None
        self._brake = brake

    def stop_for(self, reason: BaseException) -> None:
        """The first reason wins; the generator is told to stop."""
        if self.stopping is None:
            self.stopping = reason
            self._brake()

    @contextmanager
    def part(self, where: str) -> Iterator[None]:
        try:
            yield
        except BaseException as err:     # any type: the invariant (the loop goes on braking)
            if self.stopping is None:
                self.stopping = as_pantilt_error(err, where)
                self._brake()


def braking_generator(broken: OnlineGenerator) -> OnlineGenerator:
    """A fresh generator with `broken`'s limits, in its state (position, velocity, acceleration),
    braking to rest: for when the generator itself raised."""
    pan, tilt = broken.limits
    fresh = OnlineGenerator(pan, tilt, broken.period_s, (broken.state[0].position_deg, broken.state[1].position_deg),
                            jerk_dps3=broken.jerk_dps3)
    fresh.state = broken.state
    fresh.set_goal(Stop())
    return fresh
