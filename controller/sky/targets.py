"""Sky targets by name (`sun`, `moon`, a planet, a bright star), by `--radec RA DEC`, or a satellite
from `--tle FILE [--name NAME]`. Each has `name` and `azel_deg(utc_s, observer)`: the true
(unrefracted) topocentric azimuth (compass bearing, deg) and elevation (deg).
"""
from __future__ import annotations

import difflib
import math
import re
from typing import Protocol

from . import bodies
from .elements import SkyError, read_elements
from .observer import Observer
from .satellite import SatelliteTarget

MAX_NAME_CHARS = 64
_SEXAGESIMAL = re.compile(r"^([+-]?)(\d{1,3})[:h ](\d{1,2})(?:[:m ](\d{1,2}(?:\.\d*)?))?s?$")


class SkyTarget(Protocol):
    name: str

    def azel_deg(self, utc_s: float, observer: Observer) -> tuple[float, float]: ...


def target_names() -> tuple[str, ...]:
    return ("sun", "moon", *bodies.PLANETS, *(n.lower() for n in bodies.star_names()))


def named_target(name: str) -> SkyTarget:
    """`sun`, `moon`, a planet or a bright star (any case); SkyError with the closest name otherwise."""
    if not isinstance(name, str) or not name.strip() or len(name) > MAX_NAME_CHARS:
        shown = str(name)[:MAX_NAME_CHARS]
        raise SkyError(f"sky target: expected a name such as sun, moon, mars or vega, got {shown!r}")
    key = name.strip().lower()
    if key == "sun":
        return bodies.sun()
    if key == "moon":
        return bodies.moon()
    if key in bodies.PLANETS:
        return bodies.planet(key)
    stars = {n.lower(): n for n in bodies.star_names()}
    if key in stars:
        return bodies.star(stars[key])
    close = difflib.get_close_matches(key, target_names(), n=1)
    hint = f"; did you mean {close[0]!r}?" if close else ""
    raise SkyError(f"unknown sky target {name!r}{hint} (sun, moon, {', '.join(bodies.PLANETS)}, a bright star "
                   "such as sirius or vega, --radec RA DEC, or --tle FILE)")


def satellite_target(path: str, name: str | None = None) -> SatelliteTarget:
    found = read_elements(path, name)
    return SatelliteTarget(found.name, found.satrec)


def radec_target(ra_text: str, dec_text: str) -> SkyTarget:
    """RA in degrees (`83.63`) or hours as `5:34:31.9` / `5h34m31.9s`; Dec in degrees (`22.01` or
    `+22:00:52`); ICRS (J2000)."""
    ra_deg = _angle("--radec RA", ra_text, hours=True)
    dec_deg = _angle("--radec DEC", dec_text, hours=False)
    if not 0.0 <= ra_deg < 360.0:
        raise SkyError(f"--radec RA {ra_text!r}: must be 0..360 deg (or 0..24 h)")
    if not -90.0 <= dec_deg <= 90.0:
        raise SkyError(f"--radec DEC {dec_text!r}: must be -90..90 deg")
    return bodies.radec(ra_deg, dec_deg)


def _angle(flag: str, text: str, hours: bool) -> float:
    text = str(text).strip()
    match = _SEXAGESIMAL.match(text)
    if match:
        sign, whole, minutes, seconds = match.groups()
        value = int(whole) + int(minutes) / 60.0 + float(seconds or 0.0) / 3600.0
        if int(minutes) >= 60 or float(seconds or 0.0) >= 60.0:
            raise SkyError(f"{flag} {text!r}: minutes and seconds must be under 60")
        value = -value if sign == "-" else value
        return value * 15.0 if hours else value
    try:
        value = float(text)
    except ValueError:
        unit = "degrees or hours as hh:mm:ss" if hours else "degrees or +dd:mm:ss"
        raise SkyError(f"{flag} {text[:30]!r}: expected {unit}") from None
    if not math.isfinite(value):
        raise SkyError(f"{flag} {text!r}: expected a finite number")
    return value
