"""A target's direction at a UTC moment with its angular rate: the feed-forward of tracking. Pure.

The rate is a central difference over the target's `rate_step_s` (the direction half a step before
and after): one formula for every theory. Satellites: 0.1 s, whose error (step^2/24 of the third
derivative) stays under 1e-5 deg/s on an ISS pass near the zenith (SGP4's own rounding makes
shorter steps noisier: 0.01 s is 5e-5 deg/s off). PyEphem's bodies: 20 s, because its
angles come in steps of ~5e-8 rad (a 0.2 s difference would be 1e-5 deg/s noisy) while their
motion bends over hours (the error is under 1e-8 deg/s away from the zenith).
Refraction (`refraction=True`) is applied to the elevations before differencing, so the rate is
the apparent one.
"""
from __future__ import annotations

from dataclasses import dataclass

from .observer import Observer
from .refraction import apparent_el_deg
from .targets import SkyTarget

DEFAULT_RATE_STEP_S = 0.1


@dataclass(frozen=True)
class SkyDirection:
    utc_s: float
    az_deg: float            # compass bearing 0..360
    el_deg: float
    az_rate_dps: float       # deg of bearing per second of UTC
    el_rate_dps: float


def direction_at(target: SkyTarget, observer: Observer, utc_s: float, refraction: bool = False) -> SkyDirection:
    az, el = _azel(target, observer, utc_s, refraction)
    step_s = getattr(target, "rate_step_s", DEFAULT_RATE_STEP_S)
    half = step_s / 2.0
    az_before, el_before = _azel(target, observer, utc_s - half, refraction)
    az_after, el_after = _azel(target, observer, utc_s + half, refraction)
    turned = (az_after - az_before + 180.0) % 360.0 - 180.0      # the short way across north
    return SkyDirection(utc_s, az % 360.0, el, turned / step_s, (el_after - el_before) / step_s)


def _azel(target: SkyTarget, observer: Observer, utc_s: float, refraction: bool) -> tuple[float, float]:
    az, el = target.azel_deg(utc_s, observer)
    return az, (apparent_el_deg(el) if refraction else el)
