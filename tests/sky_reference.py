"""astropy as the independent reference for the sky targets: its built-in solar system ephemeris
(erfa's own theories: no download) and its TEME -> AltAz frames, with IERS downloads switched off
(the data astropy ships is used). Vectorised: one call for many times."""
from __future__ import annotations

import numpy as np

SITES = {"paris": (48.85, 2.35, 50.0), "quito": (-0.18, -78.47, 2850.0), "mcmurdo": (-77.85, 166.67, 10.0)}


def _astropy():
    from astropy.utils import iers

    iers.conf.auto_download = False
    iers.conf.iers_degraded_accuracy = "warn"
    import astropy.units as u
    from astropy import coordinates as coords
    from astropy.time import Time
    return u, coords, Time


def altaz(site: tuple[float, float, float], utc_s: np.ndarray):
    u, coords, Time = _astropy()
    lat, lon, height = site
    location = coords.EarthLocation(lat=lat * u.deg, lon=lon * u.deg, height=height * u.m)
    times = Time(utc_s, format="unix", scale="utc")
    return coords.AltAz(obstime=times, location=location), times, location


def body_azel(name: str, site, utc_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(az, el) deg of a solar-system body, astropy 'builtin' ephemeris, no refraction."""
    u, coords, _ = _astropy()
    frame, times, location = altaz(site, utc_s)
    with coords.solar_system_ephemeris.set("builtin"):
        seen = coords.get_body(name, times, location).transform_to(frame)
    return seen.az.deg, seen.alt.deg


def radec_azel(ra_deg: float, dec_deg: float, site, utc_s: np.ndarray):
    u, coords, _ = _astropy()
    frame, _, _ = altaz(site, utc_s)
    seen = coords.SkyCoord(ra=ra_deg * u.deg, dec=dec_deg * u.deg, frame="icrs").transform_to(frame)
    return seen.az.deg, seen.alt.deg


def teme_azel(r_teme_km: np.ndarray, site, utc_s: np.ndarray):
    """(az, el) of TEME positions (N x 3 km), through astropy's TEME -> ITRS -> AltAz."""
    u, coords, _ = _astropy()
    frame, times, location = altaz(site, utc_s)
    teme = coords.TEME(coords.CartesianRepresentation(r_teme_km.T * u.km), obstime=times)
    itrs = teme.transform_to(coords.ITRS(obstime=times))
    # topocentric ITRS (astropy's recipe for nearby objects: no stellar aberration, no geocentre)
    topocentric = itrs.cartesian.without_differentials() - location.get_itrs(times).cartesian
    seen = coords.ITRS(topocentric, obstime=times, location=location).transform_to(frame)
    return seen.az.deg, seen.alt.deg


def separation_deg(az1, el1, az2, el2) -> np.ndarray:
    """The great-circle angle between two directions (deg)."""
    a1, e1, a2, e2 = (np.radians(np.asarray(x, dtype=float)) for x in (az1, el1, az2, el2))
    cos = np.sin(e1) * np.sin(e2) + np.cos(e1) * np.cos(e2) * np.cos(a1 - a2)
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
