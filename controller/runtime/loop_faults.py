"""The live loop's invariant: any exception inside it, of any type, takes the fault path.

The engine (`engine.py`) and the live session's source (`live_source.py`) catch an exception in
each part of a tick (taking a command, the generator's step, the read-back, the state published to
a callback, ...). The first one becomes the engine's stop reason: the generator is told to stop
(within the acceleration and jerk limits) and the loop keeps ticking until the head rests, then
raises it; the session applies the exit policy. A foreign exception (an AttributeError, a
callback's ZeroDivisionError) is raised as `LiveLoopFault`, a `PantiltError`, `from` the original.
A generator that itself fails is replaced by a fresh one braking from the same state
(`braking_generator`).
"""
from __future__ import annotations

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


def braking_generator(broken: OnlineGenerator) -> OnlineGenerator:
    """A fresh generator with `broken`'s limits, in its state (position, velocity, acceleration),
    braking to rest: for when the generator itself raised."""
    pan, tilt = broken.limits
    fresh = OnlineGenerator(pan, tilt, broken.period_s, (broken.state[0].position_deg, broken.state[1].position_deg),
                            jerk_dps3=broken.jerk_dps3)
    fresh.state = broken.state
    fresh.set_goal(Stop())
    return fresh
