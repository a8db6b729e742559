"""The emulated head's actual pose, for the simulated camera: the joints' angles from the emulated
servos' Present Position (what the horns are at now, not where they were told to go), through
the one ticks -> degrees conversion (`drivers.units`: zero offset, direction, model scale).

`EmulatedServo.read_register` takes the servo's lock, so this is safe from the camera's thread
while the bus thread serves the same servos.
"""
from __future__ import annotations

from typing import Any, Callable

from pantilt.drivers.units import JointUnits

from ..settings.model import HeadConfig


def servo_pose_source(bus: Any, head: HeadConfig) -> Callable[[], tuple[float, float]]:
    """() -> (pan_deg, tilt_deg) read from the servos of `bus` (a SimBus or VirtualBus serving `head`)."""
    joints = [(bus.servo(j.servo_id), JointUnits.of(j)) for j in (head.pan, head.tilt)]

    def pose() -> tuple[float, float]:
        (pan_servo, pan_units), (tilt_servo, tilt_units) = joints
        return (pan_units.ticks_to_deg(pan_servo.read_register("Present Position")),
                tilt_units.ticks_to_deg(tilt_servo.read_register("Present Position")))

    return pose
