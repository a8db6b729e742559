"""A satellite from its element set, propagated with `sgp4` (the reference SGP4/SDP4 of Vallado et
al.). Pure.

SGP4 gives the position in TEME; TEME -> Earth-fixed by the Greenwich mean sidereal time (IAU
1982, as the model defines it), polar motion ignored (under 0.5 arcsec: metres at the ground).
The direction is geometric: light time (a few ms: a few metres along the orbit) is ignored, as
every rotator client does. What SGP4 promises is the element set's own accuracy: about a
kilometre at epoch, growing by kilometres a day; the propagation itself is exact to metres.
"""
from __future__ import annotations

import math

import numpy as np

from .observer import Observer, julian_date


class SatelliteError(ValueError):
    """The propagator could not place the satellite (decayed, elements out of range)."""


_SGP4_ERRORS = {1: "mean eccentricity out of range", 2: "mean motion below zero", 3: "perturbed eccentricity "
                "out of range", 4: "semi-latus rectum below zero", 6: "orbit decayed"}


def gmst_rad(jd_ut1: float) -> float:
    """Greenwich mean sidereal time (IAU 1982), radians."""
    t = (jd_ut1 - 2451545.0) / 36525.0
    seconds = (67310.54841 + (876600.0 * 3600.0 + 8640184.812866) * t + 0.093104 * t * t - 6.2e-6 * t ** 3)
    return math.radians((seconds % 86400.0) / 240.0)


class SatelliteTarget:
    """`azel_deg(utc_s, observer)` of an `sgp4.api.Satrec`."""

    rate_step_s = 0.1           # sky/direction.py

    def __init__(self, name: str, satrec):
        self.name = name
        self.satrec = satrec

    def azel_deg(self, utc_s: float, observer: Observer) -> tuple[float, float]:
        east, north, up = self.enu_km(utc_s, observer)
        return math.degrees(math.atan2(east, north)) % 360.0, math.degrees(math.atan2(up, math.hypot(east, north)))

    def enu_km(self, utc_s: float, observer: Observer) -> np.ndarray:
        jd, fraction = julian_date(utc_s)
        error, r_teme, _ = self.satrec.sgp4(jd, fraction)
        if error:
            raise SatelliteError(f"{self.name}: SGP4 cannot place it at that time ({_SGP4_ERRORS.get(error, error)})")
        angle = gmst_rad(jd + fraction)
        c, s = math.cos(angle), math.sin(angle)
        x, y, z = r_teme
        ecef = np.array([c * x + s * y, -s * x + c * y, z])
        return observer.enu_axes @ (ecef - observer.ecef_km)

    def __repr__(self) -> str:
        return f"SatelliteTarget({self.name!r})"
