"""Validated, frozen configuration of a pan-tilt head.

Angles are joint angles in degrees (the user's unit); `zero_offset_ticks` is the raw servo position
that means 0 deg; `direction` is +1 when a positive angle means increasing ticks. The YAML reader
lives in `head_file.py`; this module only holds the shapes and the built-in default head
(pan = ID 1, tilt = ID 2, XM430-W350, 1 Mbps, port `sim`: the embedded simulated bus).
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Literal

from .camera_config import CameraConfig

ExitPolicy = Literal["hold", "torque_off"]

# Bounds of the motion settings wherever they are given (head configuration, command-line flags,
# sequence files). Below the minimums one move would take hours and its plan gigabytes: surely a
# typo. A Dynamixel bus cannot stream two servos faster than MAX_RATE_HZ; no Dynamixel turns faster
# than MAX_SPEED_DPS (a Velocity Limit of 1023 units is ~1400 deg/s) or needs a sharper ramp than
# MAX_ACCEL_DPS2 / MAX_JERK_DPS3. A speed is also refused above the slowest joint's
# max_velocity_dps (`speed_limit_problem`), the same way for every entry point.
MIN_SPEED_DPS = 0.1
MAX_SPEED_DPS = 2000.0
MIN_ACCEL_DPS2 = 0.1
MAX_ACCEL_DPS2 = 1e6
MIN_JERK_DPS3 = 1.0
MAX_JERK_DPS3 = 1e8
MIN_RATE_HZ = 1.0
MAX_RATE_HZ = 1000.0
# The longest one move, wait or pass of a sequence may take, wherever it is given or planned
# (--duration, `duration:`, `wait:`, plan_move, a path through waypoints, a slow speed): refused
# before its samples are allocated (4 h at 100 Hz is 1.44 M samples, ~90 MB of plan).
MAX_DURATION_S = 4 * 3600.0
# Samples of one plan (a move, a wait, a pass of a sequence), at most: ~65 B each, so ~235 MB. 4 h at
# up to 250 Hz, 1 h at 1000 Hz; a longer plan at a high control rate is refused before allocating.
MAX_PLAN_SAMPLES = 3_600_001    # 1 h at 1000 Hz, both ends
MAX_SETTLE_TOLERANCE_DEG = 10.0   # and at least one encoder tick of each joint's model
MIN_SETTLE_TIMEOUT_S = 0.05
MAX_SETTLE_TIMEOUT_S = 60.0


def accel_and_jerk(accels: tuple[float | None, ...], jerks: tuple[float | None, ...]) -> tuple[float, float | None]:
    """The accel and jerk of a move from settings given at levels, narrowest first (a step, the
    sequence, the configuration; or a flag, the configuration): each from the narrowest level that
    sets it, except that a jerk from a broader level than an infinite accel is dropped: asking for
    the velocity step there turns the inherited S-curve off. (A jerk and an infinite accel at the
    same level stay a contradiction, which the planner refuses.)"""
    level, accel = next((i, accel) for i, accel in enumerate(accels) if accel is not None)
    usable = jerks if accel != float("inf") else jerks[:level + 1]
    return accel, next((jerk for jerk in usable if jerk is not None), None)


def speed_limit_problem(head: "HeadConfig", what: str, speed_dps: float) -> str | None:
    """Why `speed_dps`, given as `what` ("--speed", "step speed"), is refused: above the slowest
    joint's max_velocity_dps (naming where that limit is set); None when it is allowed."""
    slowest = min(head.joints, key=lambda joint: joint.max_velocity_dps)
    if speed_dps <= slowest.max_velocity_dps:
        return None
    where = head.where(f"joints.{slowest.name}.max_velocity_dps")
    return (f"{what} {speed_dps:g} deg/s is above the {slowest.name} joint's max_velocity_dps "
            f"{slowest.max_velocity_dps:g}" + (f" ({where})" if where else ""))


@dataclass(frozen=True)
class JointConfig:
    """One axis: the servo that drives it and the limits it must never leave."""

    name: str                        # "pan" or "tilt"
    servo_id: int
    model: str = "XM430-W350"
    zero_offset_ticks: int = 2048    # raw position meaning 0 deg
    direction: int = 1               # +1: positive angle = increasing ticks; -1: reversed
    min_deg: float = -180.0
    max_deg: float = 180.0
    max_velocity_dps: float = 180.0
    max_accel_dps2: float = 720.0
    on_exit: ExitPolicy = "hold"

    def contains(self, angle_deg: float, tolerance_deg: float = 1e-9) -> bool:
        """True when `angle_deg` lies within [min_deg, max_deg] (up to `tolerance_deg`)."""
        return self.min_deg - tolerance_deg <= angle_deg <= self.max_deg + tolerance_deg


@dataclass(frozen=True)
class BusConfig:
    """Where the servos are and how to talk to them."""

    port: str = "sim"                # "sim" = embedded emulator; or /dev/ttyUSB0, a pty path
    baud_rate: int = 1_000_000
    protocol: float = 2.0
    watchdog_ms: int = 100           # Bus Watchdog while streaming; 0 disables it
    max_consecutive_failures: int = 5  # failed ticks in a row before a controlled stop
    retries: int = 2                 # re-sends of a timed-out / corrupt read within one tick


@dataclass(frozen=True)
class MotionConfig:
    """Defaults for moves that do not say otherwise."""

    control_rate_hz: float = 100.0
    speed_dps: float = 45.0          # angular speed of the boresight
    accel_dps2: float = 180.0        # angular acceleration of the boresight; inf = no ramps
    jerk_dps3: float | None = None   # None = trapezoidal ramps; a value = S-curve (ruckig)
    approach_speed_dps: float = 30.0  # cap on the first move of a script from wherever the head is
    settle_tolerance_deg: float = 0.5
    settle_timeout_s: float = 2.0
    following_tolerance_deg: float = 10.0   # read-back this far from the command ...
    following_timeout_s: float = 0.25        # ... for this long stops the move (following_error.py)


AZIMUTH_RANGES = ("-180..180", "0..360")


@dataclass(frozen=True)
class RotatorConfig:
    """The head as an az/el rotator (`pantilt rotctld`): azimuth is a compass bearing (0 = north,
    clockwise seen from above), elevation up from the horizon."""

    north_pan_deg: float = 0.0       # the pan angle that points north
    azimuth: str = "-180..180"       # how azimuths are reported: one of AZIMUTH_RANGES
    park: tuple[float, float] | None = None   # (az_deg, el_deg) of `K`; None: pan 0, tilt 0


@dataclass(frozen=True)
class MountConfig:
    """Where the head's base sits in a world frame shared by several heads (metres, degrees):
    intrinsic z-y'-x'' angles, right-handed (yaw turns the forward axis left, pitch tips it down,
    roll lifts the left side); geometry/mount.py turns world points into base-frame ones."""

    position_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    yaw_deg: float = 0.0
    pitch_deg: float = 0.0
    roll_deg: float = 0.0


@dataclass(frozen=True)
class SiteConfig:
    """Where on Earth the head stands (`site:`, for `pantilt track` and `pantilt sky`): geodetic
    latitude (north positive) and longitude (east positive) on WGS-84, height above the ellipsoid."""

    latitude_deg: float = 0.0
    longitude_deg: float = 0.0
    height_m: float = 0.0


@dataclass(frozen=True)
class HeadConfig:
    """The whole head: bus, motion defaults and the two joints. `source` names the file it came from."""

    bus: BusConfig = field(default_factory=BusConfig)
    motion: MotionConfig = field(default_factory=MotionConfig)
    pan: JointConfig = field(default_factory=lambda: JointConfig(
        name="pan", servo_id=1, min_deg=-180.0, max_deg=180.0))
    tilt: JointConfig = field(default_factory=lambda: JointConfig(
        name="tilt", servo_id=2, min_deg=-90.0, max_deg=90.0))
    rotator: RotatorConfig = field(default_factory=RotatorConfig)
    name: str | None = None          # the head's name on a network (`pantilt serve --zenoh`)
    mount: MountConfig = field(default_factory=MountConfig)
    camera: CameraConfig | None = None   # the camera on the head (`camera:`), if any: pixel targets need it
    site: SiteConfig | None = None   # None: no `site:` section (the sky commands then refuse to run)
    source: str | None = None
    # ("joints.tilt.max_deg", 70), ...: where each key was given in `source` (not compared)
    key_lines: tuple[tuple[str, int], ...] = field(default=(), compare=False, repr=False)

    def where(self, key: str) -> str:
        """`file:line` of a configuration key ("joints.tilt.max_deg"); just the file when the key took
        its default; "" for the built-in configuration."""
        if not self.source:
            return ""
        line = dict(self.key_lines).get(key)
        return f"{self.source}:{line}" if line else self.source

    def with_bus(self, **changes) -> "HeadConfig":
        """This head with bus settings changed, e.g. `head.with_bus(port="/dev/pts/3")`."""
        return replace(self, bus=replace(self.bus, **changes))

    @property
    def joints(self) -> tuple[JointConfig, JointConfig]:
        return (self.pan, self.tilt)


DEFAULT_HEAD = HeadConfig()
