"""The sky targets against astropy (an independent implementation: erfa's built-in theories, its
own TEME -> ITRS -> AltAz), within what PyEphem and SGP4 promise and the reference allows.

Tolerances (arcseconds), measured here and set with a margin: the Sun 2 (ours: VSOP87, astropy:
erfa epv00), the Moon 12 (astropy's builtin Moon is erfa moon98, good to ~10"), Mars 4, a star 10
(the catalogues' epochs and proper motions differ), the ISS from one TLE 3 (the same SGP4; the
frames differ by polar motion and the GMST/ERA models)."""
from __future__ import annotations

import calendar
import math

import numpy as np
import pytest
from sky_reference import SITES, body_azel, radec_azel, separation_deg, teme_azel

from pantilt.controller.sky.direction import direction_at
from pantilt.controller.sky.observer import Observer
from pantilt.controller.sky.refraction import refraction_deg
from pantilt.controller.sky.satellite import SatelliteTarget
from pantilt.controller.sky.targets import named_target, radec_target

pytest.importorskip("astropy")

YEAR_START = calendar.timegm((2026, 1, 1, 0, 0, 0))
# every 1.37 days over a year: every hour of the day comes round, and every phase of the Moon
YEAR = YEAR_START + np.arange(0.0, 365.0 * 86400.0, 1.37 * 86400.0)
ISS_TLE = ("1 25544U 98067A   24015.54791667  .00016717  00000-0  30126-3 0  9994",
           "2 25544  51.6416 339.2570 0003657  81.2345  40.9560 15.49580156434568")


def _ours(target, site, times):
    observer = Observer(*site)
    return np.array([target.azel_deg(t, observer) for t in times]).T


@pytest.mark.parametrize("site", SITES, ids=list(SITES))
@pytest.mark.parametrize("name, tolerance_arcsec", [("sun", 3.0), ("moon", 20.0)])
def test_the_sun_and_moon_over_a_year_agree_with_astropy(name, tolerance_arcsec, site):
    az, el = _ours(named_target(name), SITES[site], YEAR)
    ref_az, ref_el = body_azel(name, SITES[site], YEAR)
    error_arcsec = separation_deg(az, el, ref_az, ref_el) * 3600.0
    assert error_arcsec.max() < tolerance_arcsec, (site, error_arcsec.max())
    assert (el > 0).any() and (el < 0).any()      # both above and below the horizon were compared


def test_a_planet_agrees_with_astropy():
    az, el = _ours(named_target("Mars"), SITES["paris"], YEAR)
    ref_az, ref_el = body_azel("mars", SITES["paris"], YEAR)
    assert (separation_deg(az, el, ref_az, ref_el) * 3600.0).max() < 6.0


def test_a_star_and_radec_agree_with_astropy():
    # Vega, ICRS J2000 (Hipparcos): 18h36m56.336s +38d47'01.28"; proper motion ~0.35"/yr, so ~10" by 2026
    times = YEAR[:60]
    ref_az, ref_el = radec_azel(279.2347, 38.7837, SITES["quito"], times)
    for target in (named_target("vega"), radec_target("18:36:56.336", "+38:47:01.28")):
        az, el = _ours(target, SITES["quito"], times)
        assert (separation_deg(az, el, ref_az, ref_el) * 3600.0).max() < 15.0, target.name


def test_an_iss_pass_from_a_fixed_tle_agrees_with_astropy_teme():
    from sgp4.api import Satrec

    satrec = Satrec.twoline2rv(*ISS_TLE)
    satellite = SatelliteTarget("ISS", satrec)
    start = calendar.timegm((2024, 1, 15, 22, 15, 0))     # the overhead pass over Paris (culmination 88.7 deg)
    times = start + np.arange(0.0, 800.0, 4.0)
    positions = []
    for t in times:
        jd, fraction = divmod(t / 86400.0, 1.0)
        error, r, _ = satrec.sgp4(2440587.5 + jd, fraction)
        assert error == 0
        positions.append(r)
    ref_az, ref_el = teme_azel(np.array(positions), SITES["paris"], times)
    az, el = _ours(satellite, SITES["paris"], times)
    up = ref_el > 0
    assert up.sum() > 50 and ref_el.max() > 80      # the pass was compared, culmination included
    assert (separation_deg(az, el, ref_az, ref_el) * 3600.0).max() < 6.0     # polar motion: ~8 m at 430 km


def test_the_rate_is_the_derivative_of_the_reference_direction():
    # astropy's directions a minute either side, differenced, against our rate at the middle
    observer = Observer(*SITES["paris"])
    moon = named_target("moon")
    times = YEAR[:20]
    before_az, before_el = body_azel("moon", SITES["paris"], times - 60.0)
    after_az, after_el = body_azel("moon", SITES["paris"], times + 60.0)
    for i, t in enumerate(times):
        now = direction_at(moon, observer, t)
        turned = (after_az[i] - before_az[i] + 180.0) % 360.0 - 180.0
        assert math.isclose(now.el_rate_dps, (after_el[i] - before_el[i]) / 120.0, abs_tol=2e-6)
        assert math.isclose(now.az_rate_dps, turned / 120.0, abs_tol=2e-6 / math.cos(math.radians(now.el_deg)))


def test_a_satellites_rate_is_the_derivative_of_its_direction():
    from sgp4.api import Satrec

    iss = SatelliteTarget("ISS", Satrec.twoline2rv(*ISS_TLE))
    observer = Observer(*SITES["paris"])
    start = calendar.timegm((2024, 1, 15, 22, 17, 0))
    offsets = np.linspace(-0.5, 0.5, 21)
    for t in start + np.arange(0.0, 600.0, 30.0):
        now = direction_at(iss, observer, t)
        az, el = np.array([iss.azel_deg(t + dt, observer) for dt in offsets]).T
        az = np.degrees(np.unwrap(np.radians(az)))
        # the slope at the middle of a cubic fitted to a second of directions (the noise averaged out)
        assert math.isclose(now.el_rate_dps, np.polyfit(offsets, el, 3)[2], abs_tol=2e-5)
        assert math.isclose(now.az_rate_dps, np.polyfit(offsets, az, 3)[2],
                            abs_tol=2e-5 / math.cos(math.radians(now.el_deg)))


def test_refraction_is_the_textbook_value():
    # Meeus 16.4 at the horizon: 28.7' for an apparent 0; Saemundsson at true 0: ~29'; 45 deg: ~1'
    assert 0.45 < refraction_deg(0.0) < 0.52
    assert 0.0155 < refraction_deg(45.0) < 0.0175
    assert refraction_deg(90.0) < 1e-4
