"""The engine's one stop: whatever the cause (a signal, STOP, a fault, the dead-man, torque off,
the end of a session), the motion under way is swapped for its braking motion, made here from
the commanded position, velocity and acceleration and the head's limits.

- A planned path (`PathSource`): a stop plan from the commanded pose and velocity, each joint to
  rest within its acceleration limit and the position limits (`motion.planner.plan_stop`).
- The online generator (`OnlineSource`): its own jerk-limited brake (ruckig, `live.generator.Stop`),
  from its state.

This is the seam for the stop law of `motion/` (a planned move braking along its own path, both
joints off a path braking synchronised): `brake()` is the only function that decides.
"""
from __future__ import annotations

from typing import Any

from ..motion.planner import plan_stop
from ..settings.model import HeadConfig
from .motion_source import Commanded, MotionSource


def brake(source: MotionSource, commanded: Commanded, head: HeadConfig) -> MotionSource:
    """The motion that brings the head to rest from `commanded`, within `head`'s limits."""
    braked: Any = source
    if hasattr(braked, "then"):       # a planned path: a stop plan from the commanded motion
        pan_deg, tilt_deg = commanded.position_deg
        stop = plan_stop(head, pan_deg, tilt_deg, *commanded.velocity_dps, 1.0 / commanded.period_s)
        return braked.then(stop, stopping=True)
    return braked.braking()           # the online generator brakes from its own state
