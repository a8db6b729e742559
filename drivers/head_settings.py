"""What the driver reads of a head's configuration, as typed Protocols.

The configuration model (`pantilt.controller.settings.model.HeadConfig` and its parts) satisfies
these structurally: the driver takes the controller's validated, frozen objects as they are,
without importing them (the controller sits above the driver) and without a second copy of their
fields to convert to. Each Protocol lists only the attributes the driver uses, read-only.
"""
from __future__ import annotations

from typing import Protocol


class JointSettings(Protocol):
    """One axis: its servo and the limits it must never leave."""

    @property
    def name(self) -> str: ...               # "pan" or "tilt"
    @property
    def servo_id(self) -> int: ...
    @property
    def model(self) -> str: ...              # "XM430-W350"
    @property
    def zero_offset_ticks(self) -> int: ...  # raw position meaning 0 deg
    @property
    def direction(self) -> int: ...          # +1: positive angle = increasing ticks; -1: reversed
    @property
    def min_deg(self) -> float: ...
    @property
    def max_deg(self) -> float: ...
    @property
    def max_velocity_dps(self) -> float: ...
    @property
    def on_exit(self) -> str: ...            # "hold" or "torque_off"

    def contains(self, angle_deg: float, tolerance_deg: float = ...) -> bool:
        """True when `angle_deg` lies within [min_deg, max_deg] (up to `tolerance_deg`)."""
        ...


class BusSettings(Protocol):
    """Where the servos are and how to talk to them."""

    @property
    def port(self) -> str: ...               # a device path; "sim" is resolved above the driver
    @property
    def baud_rate(self) -> int: ...
    @property
    def protocol(self) -> float: ...         # Dynamixel protocol: 1 (AX, MX 1.0) or 2 (X-series)
    @property
    def watchdog_ms(self) -> int: ...        # Bus Watchdog while streaming; 0 disables it
    @property
    def max_consecutive_failures(self) -> int: ...
    @property
    def retries(self) -> int: ...            # re-sends of a timed-out / corrupt read within one tick


class MotionSettings(Protocol):
    """The motion settings the driver needs: its default read deadline and when a servo stands."""

    @property
    def control_rate_hz(self) -> float: ...
    @property
    def settle_tolerance_deg(self) -> float: ...


class HeadSettings(Protocol):
    """The whole head as the driver sees it; `source` and `key_lines` locate a limit in messages."""

    @property
    def bus(self) -> BusSettings: ...
    @property
    def motion(self) -> MotionSettings: ...
    @property
    def pan(self) -> JointSettings: ...
    @property
    def tilt(self) -> JointSettings: ...
    @property
    def source(self) -> str | None: ...      # the file it came from
    @property
    def key_lines(self) -> tuple[tuple[str, int], ...]: ...   # ("joints.tilt.max_deg", 14), ...
