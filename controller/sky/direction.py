"""A target's direction at a UTC moment with its angular rate: the feed-forward of tracking. Pure.

The rate is a central difference over RATE_STEP_S (the direction half a step before and after):
one formula for every theory, whose error (step^2/24 of the third derivative) is under 1e-6 deg/s
for the ISS at its fastest, far below the servos' resolution; the theories are smooth at that scale.
Refraction (`refraction=True`) is applied to the elevations before differencing, so the rate is
the apparent one.
"""
from __future__ import annotations

from dataclasses import dataclass

from .observer import Observer
from .refraction import apparent_el_deg
from .targets import SkyTarget

RATE_STEP_S = 0.2


@dataclass(frozen=True)
class SkyDirection:
    utc_s: float
    az_deg: float            # compass bearing 0..360
    el_deg: float
    az_rate_dps: float       # deg of bearing per second of UTC
    el_rate_dps: float


def direction_at(target: SkyTarget, observer: Observer, utc_s: float, refraction: bool = False) -> SkyDirection:
    az, el = _azel(target, observer, utc_s, refraction)
    half = RATE_STEP_S / 2.0
    az_before, el_before = _azel(target, observer, utc_s - half, refraction)
    az_after, el_after = _azel(target, observer, utc_s + half, refraction)
    turned = (az_after - az_before + 180.0) % 360.0 - 180.0      # the short way across north
    return SkyDirection(utc_s, az % 360.0, el, turned / RATE_STEP_S, (el_after - el_before) / RATE_STEP_S)


def _azel(target: SkyTarget, observer: Observer, utc_s: float, refraction: bool) -> tuple[float, float]:
    az, el = target.azel_deg(utc_s, observer)
    return az, (apparent_el_deg(el) if refraction else el)
