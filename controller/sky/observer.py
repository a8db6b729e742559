"""The site as the sky sees it: the observer's position (WGS-84) and time in the forms the
ephemeris libraries take. Pure.

Times are UTC as Unix seconds (`utc_s`) everywhere in sky/; `ephem_date` and `julian_date` turn
them into PyEphem's Dublin Julian Date and the (jd, fraction) pair sgp4 takes.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..settings.model import SiteConfig

UNIX_EPOCH_JD = 2440587.5            # 1970-01-01T00:00Z as a Julian Date
UNIX_EPOCH_EPHEM = 25567.5           # ... as PyEphem's date (days from 1899-12-31T12:00Z)
WGS84_A_KM = 6378.137
WGS84_F = 1.0 / 298.257223563


def ephem_date(utc_s: float) -> float:
    return UNIX_EPOCH_EPHEM + utc_s / 86400.0


def julian_date(utc_s: float) -> tuple[float, float]:
    """(whole part, fraction) of the Julian Date: sgp4 keeps the two apart for precision."""
    days = utc_s / 86400.0
    whole = math.floor(days)
    return UNIX_EPOCH_JD + whole, days - whole


@dataclass(frozen=True)
class Observer:
    """A site with its Earth-fixed position and local east/north/up axes (km, unit vectors)."""

    latitude_deg: float
    longitude_deg: float
    height_m: float

    @classmethod
    def of(cls, site: SiteConfig) -> "Observer":
        return cls(site.latitude_deg, site.longitude_deg, site.height_m)

    @cached_property
    def ecef_km(self) -> np.ndarray:
        lat, lon = math.radians(self.latitude_deg), math.radians(self.longitude_deg)
        e2 = WGS84_F * (2.0 - WGS84_F)
        n = WGS84_A_KM / math.sqrt(1.0 - e2 * math.sin(lat) ** 2)
        h = self.height_m / 1000.0
        return np.array([(n + h) * math.cos(lat) * math.cos(lon), (n + h) * math.cos(lat) * math.sin(lon),
                         (n * (1.0 - e2) + h) * math.sin(lat)])

    @cached_property
    def enu_axes(self) -> np.ndarray:
        """Rows: east, north, up in Earth-fixed coordinates."""
        lat, lon = math.radians(self.latitude_deg), math.radians(self.longitude_deg)
        return np.array([[-math.sin(lon), math.cos(lon), 0.0],
                         [-math.sin(lat) * math.cos(lon), -math.sin(lat) * math.sin(lon), math.cos(lat)],
                         [math.cos(lat) * math.cos(lon), math.cos(lat) * math.sin(lon), math.sin(lat)]])
