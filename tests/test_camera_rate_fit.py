"""The angular-velocity fit of the pixel tracker (camera/rate_fit.py) and the lost target's scan
(camera/scan.py), against closed forms: a direction turning at a constant angular velocity about
an axis is R(omega t) d0 (scipy's rotation as the reference)."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pantilt.controller.camera.rate_fit import MAX_DETECTIONS, RateFit
from pantilt.controller.camera.scan import ScanPath

D0 = np.array([math.cos(math.radians(10.0)), 0.0, math.sin(math.radians(10.0))])


def turning(omega_dps, t_s):
    return Rotation.from_rotvec(np.radians(omega_dps) * t_s).apply(D0)


@pytest.mark.parametrize("omega_dps, rate_tolerance_dps, ahead_tolerance_deg", [
    ((0.0, -15.0, 0.0), 1e-6, 1e-7),       # about an axis across the direction: a great circle, exact
    ((0.0, 0.0, 20.0), 0.2, 0.04),         # a pan at tilt 10 deg: a small circle, a line fitted to a curve
    ((3.0, 8.0, -12.0), 0.2, 0.04),
])
def test_a_constant_angular_velocity_is_recovered_from_irregular_detections(omega_dps, rate_tolerance_dps,
                                                                            ahead_tolerance_deg):
    fit = RateFit()
    times = np.cumsum([0.03, 0.05, 0.02, 0.04, 0.033, 0.07, 0.01, 0.03])     # dropped and bunched frames
    for t in times:
        assert fit.add(float(t), turning(omega_dps, t))
    # only the part of omega across the direction moves it: d' = omega x d
    d_last = turning(omega_dps, times[-1])
    np.testing.assert_allclose(np.cross(np.degrees(fit.omega_rps), d_last), np.cross(omega_dps, d_last),
                               atol=rate_tolerance_dps)
    # extrapolated 0.1 s on (a camera's latency): where the target is then (1 px is 0.1 deg at 640 px, 60 deg)
    ahead = fit.direction_at(times[-1] + 0.1)
    cos = float(np.dot(ahead, turning(omega_dps, times[-1] + 0.1)))
    assert math.degrees(math.atan2(np.linalg.norm(np.cross(ahead, turning(omega_dps, times[-1] + 0.1))), cos)) \
        < ahead_tolerance_deg


def test_noise_averages_down_over_the_window():
    rng = np.random.default_rng(7)
    fit = RateFit()
    noise_rad = math.radians(0.05)         # half a pixel at 640 px over 60 deg
    errors = []
    for k in range(60):
        t = k / 30.0
        noisy = turning((0.0, 0.0, 20.0), t) + rng.normal(0.0, noise_rad, 3)
        fit.add(t, noisy)
        if k > 10:
            d = fit.direction_at(t)
            errors.append(math.degrees(math.acos(min(1.0, float(np.dot(d, turning((0.0, 0.0, 20.0), t)))))))
    assert np.sqrt(np.mean(np.square(errors))) < 0.05     # below the single detection's noise


def test_memory_is_bounded_and_old_or_repeated_detections_are_ignored():
    fit = RateFit()
    for k in range(1000):
        fit.add(k * 0.01, turning((0.0, 0.0, 5.0), k * 0.01))
    assert len(fit._times_s) <= MAX_DETECTIONS
    assert not fit.add(5.0, D0) and not fit.add(9.99, D0)       # older than, or as old as, the newest
    single = RateFit()
    single.add(1.0, D0)
    np.testing.assert_allclose(single.omega_rps, 0.0)
    np.testing.assert_allclose(single.direction_at(3.0), D0)


def test_the_scan_runs_round_its_corners_at_its_speed():
    scan = ScanPath((10.0, 5.0), [(-10.0, 0.0), (10.0, 0.0)], speed_dps=20.0)
    assert scan.at(0.0) == pytest.approx((10.0, 5.0, -20.0, 0.0))           # from where it was seen, left
    assert scan.at(0.5) == pytest.approx((0.0, 5.0, 20.0, 0.0))             # the left corner, turning back
    assert scan.at(1.0)[:2] == pytest.approx((10.0, 5.0))
    assert scan.at(1.5)[:2] == pytest.approx((20.0, 5.0))                   # the right corner
    assert scan.at(2.5)[:2] == pytest.approx((0.0, 5.0))                    # and round again
    one = ScanPath((0.0, 0.0), [(0.0, 10.0)], speed_dps=10.0)
    assert one.at(0.5) == pytest.approx((0.0, 5.0, 0.0, 10.0)) and one.at(3.0) == pytest.approx((0.0, 10.0, 0.0, 0.0))
