"""The Sun, the Moon, the planets, the bright stars and fixed RA/Dec, from PyEphem's built-in
theories (no file, no network). Pure.

PyEphem (libastro: VSOP87 for the planets, ELP 2000-82 for the Moon, its own catalogue of ~115
stars) promises about an arcsecond for the Sun and planets and a few arcseconds for the Moon; it
gives the apparent topocentric direction (precession, nutation, aberration, light time, parallax).
Refraction is off here (pressure 0): sky/direction.py adds it when asked, for every target alike.
"""
from __future__ import annotations

import math
from typing import Callable

import ephem

from .observer import Observer, ephem_date

PLANETS = ("mercury", "venus", "mars", "jupiter", "saturn", "uranus", "neptune", "pluto")


def star_names() -> tuple[str, ...]:
    """The bright stars PyEphem knows by name (Sirius, Vega, Polaris, ...)."""
    import ephem.stars

    return tuple(sorted(ephem.stars.stars))


class BodyTarget:
    """A PyEphem body: `azel_deg(utc_s, observer)` -> (azimuth from north clockwise, elevation)."""

    rate_step_s = 20.0          # sky/direction.py: PyEphem's angles are quantised at ~5e-8 rad

    def __init__(self, name: str, make_body: Callable[[], ephem.Body]):
        self.name = name
        self._body = make_body()
        self._observers: dict[Observer, ephem.Observer] = {}

    def azel_deg(self, utc_s: float, observer: Observer) -> tuple[float, float]:
        site = self._observers.get(observer)
        if site is None:
            site = self._observers[observer] = _ephem_observer(observer)
        site.date = ephem_date(utc_s)
        self._body.compute(site)
        return math.degrees(float(self._body.az)), math.degrees(float(self._body.alt))

    def __repr__(self) -> str:
        return f"BodyTarget({self.name!r})"


def _ephem_observer(observer: Observer) -> ephem.Observer:
    site = ephem.Observer()
    site.lat, site.lon = math.radians(observer.latitude_deg), math.radians(observer.longitude_deg)
    site.elevation = observer.height_m
    site.pressure = 0.0           # no refraction here
    return site


def sun() -> BodyTarget:
    return BodyTarget("sun", ephem.Sun)


def moon() -> BodyTarget:
    return BodyTarget("moon", ephem.Moon)


def planet(name: str) -> BodyTarget:
    return BodyTarget(name, getattr(ephem, name.capitalize()))


def star(name: str) -> BodyTarget:
    return BodyTarget(name, lambda: ephem.star(name))


def radec(ra_deg: float, dec_deg: float) -> BodyTarget:
    """A fixed point of the sky, ICRS/J2000 right ascension and declination in degrees."""
    def make() -> ephem.FixedBody:
        body = ephem.FixedBody()
        body._ra, body._dec, body._epoch = math.radians(ra_deg), math.radians(dec_deg), ephem.J2000
        return body
    return BodyTarget(f"RA {ra_deg:.4f} Dec {dec_deg:+.4f}", make)
