"""The live commands, and their JSON form (one object a line for `pantilt follow`; the same objects
on the web console's WebSocket and the Zenoh `target` key).

    {"pan": 10, "tilt": 5}                     joint pose, deg
    {"look_at": [1, 0.5, 0.2]}                 a point in the base frame, m
    {"quat": [w, x, y, z]}                     a head orientation (its boresight; roll dropped)
    {"by": {"pan": 2, "tilt": -1}}             an offset from the current target (else the pose), deg
      + "pan_rate", "tilt_rate"                the target's own motion, deg/s (feed-forward)
      + "omega": [wx, wy, wz]                  ... or as the boresight's angular velocity, deg/s
    {"jog": {"pan": 5, "tilt": -2}, "timeout": 1.0}   joint rates, deg/s, for `timeout` s (0.5)
    {"stop": true}                             decelerate to rest
    {"sky": "sun"}                             track a sky target (sun, moon, a planet, a bright star)
    {"tle": ["1 ...", "2 ..."], "name": "ISS"} track a satellite from its element set (controller/sky/)
    {"pixel": [u, v], "age_s": 0.08}           what the camera saw at a pixel, in a picture this old
      (or "t_capture_s": the picture's time on the session's clock), + "distance_m" (parallax)
    {"lost": true}                             the camera lost the target (hold, then camera.on_lost)

`parse_command` raises `CommandError` (a `UsageError`: exit 2) naming the key at fault;
`parse_command_text` reads the raw JSON first, within the bounds of `wire_json.py` (size, depth,
numbers a float holds).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, Union

from ..motion.targets import JointTarget, LookAtTarget, QuatTarget, RelativeTarget
from .wire_json import MAX_DEPTH, MAX_MESSAGE_BYTES, CommandError, describe, known_keys, loads, number

# A quaternion whose norm is further than this from 1 is refused (a typo, not rounding).
QUAT_NORM_TOLERANCE = 1e-3
DEFAULT_JOG_TIMEOUT_S = 0.5
MAX_JOG_TIMEOUT_S = 60.0
MAX_RATE_DPS = 3600.0      # a rate beyond this is a typo (the joints' limits cap any rate anyway)
MAX_ANGLE = 1e6            # deg (pan, tilt, by) or m (look_at): beyond this a typo


@dataclass(frozen=True)
class TargetCommand:
    """Go to `target` (JointTarget, LookAtTarget, QuatTarget or RelativeTarget), moving with it at
    the given joint rates or boresight angular velocity (`omega_dps`, base frame)."""

    target: Union[JointTarget, LookAtTarget, QuatTarget, RelativeTarget]
    pan_rate_dps: float = 0.0
    tilt_rate_dps: float = 0.0
    omega_dps: tuple[float, float, float] | None = None

    @property
    def moving(self) -> bool:
        return self.pan_rate_dps != 0.0 or self.tilt_rate_dps != 0.0 or (
            self.omega_dps is not None and any(self.omega_dps))


@dataclass(frozen=True)
class JogCommand:
    pan_dps: float = 0.0
    tilt_dps: float = 0.0
    timeout_s: float = DEFAULT_JOG_TIMEOUT_S


@dataclass(frozen=True)
class StopCommand:
    pass


Command = Union[TargetCommand, JogCommand, StopCommand]


@dataclass(frozen=True)
class PixelCommand:
    """The target seen at pixel (u, v) of a picture taken `age_s` ago or at `t_capture_s` (the
    session's clock; neither: the camera's configured latency), `distance_m` from the head if known.
    The pixel tracker (controller/camera/) turns it into a direction and a rate."""

    u_px: float
    v_px: float
    age_s: float | None = None
    t_capture_s: float | None = None
    distance_m: float | None = None


@dataclass(frozen=True)
class LostCommand:
    """The camera no longer sees the target."""


ImageCommand = Union[PixelCommand, LostCommand]

_TARGET_KEYS = ("pan", "tilt", "look_at", "quat", "by")
_RATE_KEYS = ("pan_rate", "tilt_rate", "omega")


def parse_command_text(raw: bytes | str, *, max_bytes: int = MAX_MESSAGE_BYTES,
                       max_depth: int = MAX_DEPTH) -> Command | ImageCommand | SkyCommand:
    """The command one JSON message stands for (bounded: see `wire_json.loads`)."""
    return parse_command(loads(raw, max_bytes=max_bytes, max_depth=max_depth))


def parse_command(obj: Any) -> Command | ImageCommand | SkyCommand:
    """The command a JSON object stands for; CommandError naming the key otherwise."""
    if not isinstance(obj, Mapping):
        raise CommandError(f"expected a JSON object such as {{\"pan\": 10, \"tilt\": 5}}, got {_kind(obj)}")
    if "pixel" in obj or "lost" in obj:
        return parse_image_target(obj)
    if is_sky_command(obj):
        return parse_sky_command(obj)
    known = set(_TARGET_KEYS) | set(_RATE_KEYS) | {"jog", "timeout", "stop"} | {"pixel", "lost"} | set(_SKY_KEYS)
    unknown = sorted(str(k) for k in obj if k not in known)
    if unknown:
        raise CommandError(f"unknown key {unknown[0]!r} (known: {', '.join(sorted(known))})")
    if "stop" in obj:
        _check_alone(obj, "stop")
        return StopCommand()
    if "jog" in obj:
        others = sorted(k for k in obj if k not in ("jog", "timeout"))
        if others:
            raise CommandError(f"jog goes alone (with timeout), not with {', '.join(others)}")
        return parse_jog(obj["jog"], obj.get("timeout"))
    if "timeout" in obj:
        raise CommandError("timeout belongs to a jog: {\"jog\": {\"pan\": 5}, \"timeout\": 1.0}")
    return parse_target(obj)


def parse_jog(rates: Any, timeout: Any = None) -> JogCommand:
    if not isinstance(rates, Mapping) or not rates:
        raise CommandError(f"jog: expected an object of joint rates such as {{\"pan\": 5}}, got {_kind(rates)}")
    for key in rates:
        if key not in ("pan", "tilt"):
            raise CommandError(f"jog: unknown joint {key!r} (pan, tilt)")
    pan = _number("jog.pan", rates.get("pan", 0.0), MAX_RATE_DPS)
    tilt = _number("jog.tilt", rates.get("tilt", 0.0), MAX_RATE_DPS)
    timeout_s = DEFAULT_JOG_TIMEOUT_S if timeout is None else _number("timeout", timeout, MAX_JOG_TIMEOUT_S)
    if timeout_s <= 0:
        raise CommandError(f"timeout {timeout_s:g}: must be more than 0 s")
    return JogCommand(pan, tilt, timeout_s)


def parse_target(obj: Mapping) -> TargetCommand:
    forms = [k for k in ("look_at", "quat", "by") if k in obj] + (["pan/tilt"] if "pan" in obj or "tilt" in obj else [])
    if len(forms) != 1:
        raise CommandError("give one target: pan and tilt, look_at, quat or by"
                           + (f" (got {' and '.join(forms)})" if forms else ""))
    form = forms[0]
    if form == "pan/tilt":
        if "pan" not in obj or "tilt" not in obj:
            raise CommandError("pan and tilt go together: give both (or use by for an offset)")
        target: Any = JointTarget(_number("pan", obj["pan"]), _number("tilt", obj["tilt"]))
    elif form == "look_at":
        x, y, z = _vector("look_at", obj["look_at"], 3)
        if not (x or y or z):
            raise CommandError("look_at [0, 0, 0] is the head itself: no direction")
        target = LookAtTarget((x, y, z))
    elif form == "quat":
        w, qx, qy, qz = _vector("quat", obj["quat"], 4)
        norm = math.sqrt(w * w + qx * qx + qy * qy + qz * qz)
        if abs(norm - 1.0) > QUAT_NORM_TOLERANCE:
            raise CommandError(f"quat has norm {norm:.4g}, not 1 (within {QUAT_NORM_TOLERANCE:g}): "
                               "give a unit quaternion [w, x, y, z]")
        target = QuatTarget((w, qx, qy, qz))
    else:
        offsets = obj["by"]
        if not isinstance(offsets, Mapping) or not offsets or any(k not in ("pan", "tilt") for k in offsets):
            raise CommandError(f"by: expected an object such as {{\"pan\": 2}} (keys pan, tilt), got {_kind(offsets)}")
        target = RelativeTarget(_number("by.pan", offsets.get("pan", 0.0)),
                                _number("by.tilt", offsets.get("tilt", 0.0)))
    omega: tuple[float, float, float] | None = None
    if "omega" in obj:
        if "pan_rate" in obj or "tilt_rate" in obj:
            raise CommandError("give the target's motion as pan_rate/tilt_rate or as omega, not both")
        if form == "pan/tilt" or form == "by":
            raise CommandError("omega (a boresight rate) goes with look_at or quat; "
                               "joint targets take pan_rate/tilt_rate")
        wx, wy, wz = _vector("omega", obj["omega"], 3, MAX_RATE_DPS)
        omega = (wx, wy, wz)
    return TargetCommand(target, _number("pan_rate", obj.get("pan_rate", 0.0), MAX_RATE_DPS),
                         _number("tilt_rate", obj.get("tilt_rate", 0.0), MAX_RATE_DPS), omega)


# -- image targets (the camera in the loop) ------------------------------------------------------

MAX_PIXEL = 1e6            # px: beyond this a typo (the tracker checks the picture's own size)
MAX_AGE_S = 10.0           # a picture older than the pose history (runtime/pose_history.py) has no pose
MAX_DISTANCE_M = 1e6
_PIXEL_KEYS = frozenset({"pixel", "age_s", "t_capture_s", "distance_m"})


def _check_alone(obj: Mapping, key: str) -> None:
    """`{key: true}` and nothing else (`stop`, `lost`); CommandError naming what is wrong."""
    if obj[key] is not True:
        raise CommandError(f"{key}: expected true, got {_kind(obj[key])}")
    if len(obj) > 1:
        raise CommandError(f"{key} goes alone, not with {', '.join(sorted(str(k) for k in obj if k != key))}")


def parse_image_target(obj: Mapping) -> ImageCommand:
    """`{"pixel": [u, v], ...}` or `{"lost": true}`."""
    if "lost" in obj:
        _check_alone(obj, "lost")
        return LostCommand()
    known_keys(dict(obj), _PIXEL_KEYS, "a pixel target")
    return parse_pixel(obj)


def parse_pixel(obj: Mapping) -> PixelCommand:
    u_px, v_px = _vector("pixel", obj["pixel"], 2, MAX_PIXEL)
    if "age_s" in obj and "t_capture_s" in obj:
        raise CommandError("give the picture's age_s or its t_capture_s, not both")
    age_s = None if "age_s" not in obj else number("age_s", obj["age_s"], low=0.0, high=MAX_AGE_S)
    t_capture_s = None if "t_capture_s" not in obj else number("t_capture_s", obj["t_capture_s"])
    distance_m = None
    if "distance_m" in obj and obj["distance_m"] is not None:
        distance_m = number("distance_m", obj["distance_m"], low=0.0, high=MAX_DISTANCE_M)
        if distance_m <= 0.0:
            raise CommandError(f"distance_m {distance_m:g}: must be more than 0 m (or left out: far away)")
    return PixelCommand(u_px, v_px, age_s, t_capture_s, distance_m)


def _number(name: str, value: Any, magnitude: float = MAX_ANGLE) -> float:
    return number(name, value, low=-magnitude, high=magnitude)


def _vector(name: str, value: Any, size: int, magnitude: float = MAX_ANGLE) -> tuple[float, ...]:
    if not isinstance(value, (list, tuple)) or len(value) != size:
        raise CommandError(f"{name}: expected a list of {size} numbers, got {_kind(value)}")
    return tuple(_number(f"{name}[{i}]", v, magnitude) for i, v in enumerate(value))


def _kind(value: Any) -> str:
    return describe(value)


# ---------------------------------------------------------------------- sky targets
@dataclass(frozen=True)
class SkyCommand:
    """Track a sky target computed every tick (controller/sky/, from the head's `site:`): `sky` a
    name, or `tle` an element set's two lines (a name line first is allowed) and `name`. The names
    and the lines are checked when the session takes it (CommandError naming the field)."""

    sky: str | None = None
    tle: tuple[str, ...] | None = None
    name: str | None = None


_SKY_KEYS = ("sky", "tle", "name")
MAX_SKY_TEXT = 200          # characters of a name or of one TLE line (69 in a real one)


def is_sky_command(obj: Mapping) -> bool:
    return "sky" in obj or "tle" in obj


def parse_sky_command(obj: Mapping) -> SkyCommand:
    others = sorted(str(k) for k in obj if k not in _SKY_KEYS)
    if others:
        raise CommandError(f"a sky target goes alone (sky, or tle with name), not with {', '.join(others)}")
    if ("sky" in obj) == ("tle" in obj):
        raise CommandError("give sky (a name such as \"sun\") or tle (an element set), not both")
    name = None if obj.get("name") is None else _sky_text("name", obj["name"])
    if "sky" in obj:
        if name is not None:
            raise CommandError("name goes with tle: {\"tle\": [\"1 ...\", \"2 ...\"], \"name\": \"ISS\"}")
        return SkyCommand(sky=_sky_text("sky", obj["sky"]))
    lines = obj["tle"]
    if isinstance(lines, str):
        lines = lines.splitlines()
    if not isinstance(lines, list) or not 2 <= len(lines) <= 3:
        raise CommandError(f"tle: expected the element set's 2 lines (or 3, with a name line), got {describe(lines)}")
    return SkyCommand(tle=tuple(_sky_text(f"tle[{i}]", line) for i, line in enumerate(lines)), name=name)


def _sky_text(name: str, value: Any) -> str:
    if not isinstance(value, str) or not value.strip():
        raise CommandError(f"{name}: expected text, got {describe(value)}")
    if len(value) > MAX_SKY_TEXT:
        raise CommandError(f"{name}: {len(value)} characters, more than {MAX_SKY_TEXT}")
    return value
