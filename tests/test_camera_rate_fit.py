"""The angular-velocity fit of the pixel tracker (camera/rate_fit.py) and the lost target's scan
(camera/scan.py), against closed forms: a direction turning at a constant angular velocity about
an axis is R(omega t) d0 (scipy's rotation as the reference), a target moving in a straight line
in the world is its position normalised, and a least-squares line's error at its newest point has
a closed form. The tracker in the loop: a target crossing at tilt 45 deg on the emulated head, on
virtual time (test_camera_tracking.py's synthetic camera)."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from test_camera_tracking import PATIENT_S, SyntheticCamera, virtual_live

from pantilt.controller.camera.rate_fit import MAX_DETECTIONS, MIN_SPAN_S, RateFit
from pantilt.controller.camera.scan import ScanPath
from pantilt.controller.camera.tracker import PixelTracker
from pantilt.controller.geometry import kinematics as kin

D0 = np.array([math.cos(math.radians(10.0)), 0.0, math.sin(math.radians(10.0))])
IRREGULAR_S = np.cumsum([0.03, 0.05, 0.02, 0.04, 0.033, 0.07, 0.01, 0.03, 0.03, 0.04])   # dropped, bunched
AHEAD_S = 0.11          # a camera's latency and a control tick: how far the tracker extrapolates


def turning(omega_dps, t_s, d0=D0):
    return Rotation.from_rotvec(np.radians(omega_dps) * t_s).apply(d0)


def at_elevation(elevation_deg: float, azimuth_deg: float = 0.0) -> np.ndarray:
    return kin.boresight(azimuth_deg, elevation_deg)


def angle_deg(a, b) -> float:
    return math.degrees(math.atan2(np.linalg.norm(np.cross(a, b)), float(np.dot(a, b))))


def fitted(times, direction_at, **kwargs) -> RateFit:
    fit = RateFit(**kwargs)
    for t in times:
        assert fit.add(float(t), direction_at(t))
    return fit


@pytest.mark.parametrize("omega_dps, rate_tolerance_dps, ahead_tolerance_deg", [
    ((0.0, -15.0, 0.0), 1e-6, 1e-7),       # about an axis across the direction: a great circle
    ((0.0, 0.0, 20.0), 1e-6, 1e-7),        # a pan at tilt 10 deg: a small circle about the pan axis
    ((3.0, 8.0, -12.0), 0.2, 0.04),        # neither: a small circle about a tilted axis, approximated
])
def test_a_constant_angular_velocity_is_recovered_from_irregular_detections(omega_dps, rate_tolerance_dps,
                                                                            ahead_tolerance_deg):
    fit = fitted(IRREGULAR_S, lambda t: turning(omega_dps, t))
    # only the part of omega across the direction moves it: d' = omega x d
    d_last = turning(omega_dps, IRREGULAR_S[-1])
    np.testing.assert_allclose(np.cross(np.degrees(fit.omega_rps), d_last), np.cross(omega_dps, d_last),
                               atol=rate_tolerance_dps)
    # extrapolated on: where the target is then (1 px is 0.1 deg at 640 px over 60 deg)
    t_ahead = IRREGULAR_S[-1] + AHEAD_S
    assert angle_deg(fit.direction_at(t_ahead), turning(omega_dps, t_ahead)) < ahead_tolerance_deg


@pytest.mark.parametrize("elevation_deg", [0.0, 30.0, 45.0, 60.0, 75.0])
def test_a_target_circling_the_head_at_a_constant_elevation_is_followed_round_its_small_circle(elevation_deg):
    omega_dps = (0.0, 0.0, 20.0)          # 20 deg/s in pan, about the pan axis
    truth = lambda t: turning(omega_dps, t, at_elevation(elevation_deg))     # noqa: E731
    fit = fitted(IRREGULAR_S, truth)
    t_ahead = IRREGULAR_S[-1] + AHEAD_S
    assert angle_deg(fit.direction_at(t_ahead), truth(t_ahead)) < 1e-7
    assert angle_deg(fit.direction_at(IRREGULAR_S[3]), truth(IRREGULAR_S[3])) < 1e-7     # and back in the window
    # the whole angular velocity, not only its part across the direction: the circle's own axis
    np.testing.assert_allclose(np.degrees(fit.omega_rps), omega_dps, atol=1e-6)
    assert fit.residual_rad < 1e-9
    # a great circle through the same detections misses by the circle's curvature, tan(elevation)
    # per radian travelled: a tenth of a pixel and more from 30 deg up
    line = fitted(IRREGULAR_S, truth, model="great_circle")
    missed_deg = angle_deg(line.direction_at(t_ahead), truth(t_ahead))
    assert (missed_deg > 0.01) == (elevation_deg >= 30.0), missed_deg


def test_a_small_circle_through_azimuth_180_and_a_pass_over_the_zenith_are_followed():
    # the azimuth wraps from +180 to -180 inside the window: unwrapped, the rate is still 20 deg/s
    round_the_back = lambda t: turning((0.0, 0.0, 20.0), t, at_elevation(40.0, 176.0))     # noqa: E731
    fit = fitted(IRREGULAR_S, round_the_back)
    t_ahead = IRREGULAR_S[-1] + AHEAD_S
    assert angle_deg(fit.direction_at(t_ahead), round_the_back(t_ahead)) < 1e-7
    assert fit.fitted_model == "azel"
    # straight over the top (a great circle through the zenith, where the azimuth jumps by 180 deg):
    # no azimuth model there, the great circle is exact
    overhead = lambda t: turning((0.0, -15.0, 0.0), t, at_elevation(87.0))     # noqa: E731
    assert [float(kin.principal_angles(overhead(t))[0]) for t in (IRREGULAR_S[0], IRREGULAR_S[-1])] == \
        pytest.approx([0.0, 180.0])      # over the top inside the window
    fit = fitted(IRREGULAR_S, overhead)
    assert angle_deg(fit.direction_at(t_ahead), overhead(t_ahead)) < 1e-7 and fit.fitted_model == "great_circle"
    assert fitted(IRREGULAR_S, overhead, model="azel").fitted_model == "great_circle"     # even when asked for


def test_a_target_moving_in_a_straight_line_in_the_world_is_followed_along_its_great_circle():
    # 6 m/s past the head, 20 m off and 17 m up: through 60 deg elevation, where its azimuth and
    # elevation rates change fast and a constant-rate azel model misses by a quarter of a degree
    def truth(t_s):
        position = np.array([10.0, -20.0 + 6.0 * t_s, 17.0])
        return position / np.linalg.norm(position)
    times = 3.0 + IRREGULAR_S
    fit = fitted(times, truth)
    assert fit.fitted_model == "great_circle"
    t_ahead = times[-1] + AHEAD_S
    # the fitted rate is the window's mean, and the rate changes as it passes: 0.01 deg left of a 0.4 px
    assert angle_deg(fit.direction_at(t_ahead), truth(t_ahead)) < 0.01
    assert angle_deg(fitted(times, truth, model="azel").direction_at(t_ahead), truth(t_ahead)) > 0.1


@pytest.mark.parametrize("elevation_deg", [0.0, 45.0])
def test_noise_averages_down_over_the_window_as_a_least_squares_line_does(elevation_deg):
    # the closed form for a line fitted to n equally spaced samples with independent noise sigma:
    # at the newest sample, variance sigma^2 (4n - 2) / (n (n + 1)), per axis of the tangent plane
    rng = np.random.default_rng(3)
    sigma_rad = math.radians(0.05)       # half a pixel at 640 px over 60 deg
    truth = lambda t: turning((0.0, 0.0, 20.0), t, at_elevation(elevation_deg))     # noqa: E731
    errors_rad = {}
    for n in (3, 6, 12):
        times = np.arange(n) / 30.0
        squared = []
        for _ in range(200):
            noisy = [truth(t) + rng.normal(0.0, sigma_rad, 3) for t in times]
            fit = fitted(times, lambda t, noisy=noisy: noisy[int(round(t * 30.0))], max_detections=n)
            squared.append(math.radians(angle_deg(fit.direction_at(times[-1]), truth(times[-1]))) ** 2)
        errors_rad[n] = math.sqrt(np.mean(squared))
        # the noise across the direction (two of its three axes) is what moves it
        closed_form_rad = sigma_rad * math.sqrt(2.0 * (4 * n - 2) / (n * (n + 1)))
        assert errors_rad[n] == pytest.approx(closed_form_rad, rel=0.2), (n, errors_rad[n] / closed_form_rad)
    assert errors_rad[12] < errors_rad[6] < errors_rad[3]


def test_the_residual_is_the_rms_angle_of_the_detections_from_the_fitted_path():
    # a still target seen alternately eps above and below, in a pattern with no mean and no trend:
    # the least-squares path is the target itself, and every detection is eps from it
    eps_deg = 0.2
    signs = [1, -1, -1, 1, 1, -1, -1, 1]
    for model in ("auto", "great_circle", "azel"):
        fit = RateFit(model=model)
        for k, sign in enumerate(signs):
            fit.add(k / 30.0, kin.boresight(30.0, 20.0 + sign * eps_deg))
            if k < 2:
                assert fit.residual_rad == 0.0        # one or two detections: fitted exactly
        assert fit.residual_rad == pytest.approx(math.radians(eps_deg), rel=1e-6), model
        assert angle_deg(fit.direction_at(1.0), kin.boresight(30.0, 20.0)) < 1e-6


def test_one_detection_two_or_two_at_almost_the_same_time_give_a_still_target():
    single = RateFit()
    assert single.direction_at(0.0) is None and single.last_s is None and single.residual_rad == 0.0
    single.add(1.0, 2.0 * D0)                               # any length: normalised
    np.testing.assert_allclose(single.omega_rps, 0.0)
    np.testing.assert_allclose(single.direction_at(3.0), D0)
    close = RateFit()
    close.add(1.0, D0)
    close.add(1.0 + MIN_SPAN_S / 2, kin.boresight(1.0, 10.0))    # a degree off, 0.5 ms on: no rate from that
    np.testing.assert_allclose(close.omega_rps, 0.0)
    assert single.fitted_model == close.fitted_model == "still"
    assert angle_deg(close.direction_at(2.0), kin.boresight(1.0, 10.0)) < 1e-9 and close.last_s == 1.0 + MIN_SPAN_S / 2
    # two: no rate yet (two fit any motion exactly: one mistimed picture would set it), held at the newest;
    # a third gives the great circle through them, at their rate
    two = fitted([0.0, 0.1], lambda t: turning((0.0, -15.0, 0.0), t))
    np.testing.assert_allclose(two.omega_rps, 0.0)
    assert two.fitted_model == "still" and angle_deg(two.direction_at(0.3), turning((0.0, -15.0, 0.0), 0.1)) < 1e-9
    three = fitted([0.0, 0.1, 0.2], lambda t: turning((0.0, -15.0, 0.0), t))
    assert angle_deg(three.direction_at(0.4), turning((0.0, -15.0, 0.0), 0.4)) < 1e-9 and three.residual_rad < 1e-12


def test_memory_is_bounded_and_old_or_repeated_detections_are_ignored():
    fit = RateFit()
    for k in range(1000):
        fit.add(k * 0.01, turning((0.0, 0.0, 5.0), k * 0.01))
    assert len(fit._times_s) <= MAX_DETECTIONS
    assert not fit.add(5.0, D0) and not fit.add(9.99, D0)       # older than, or as old as, the newest
    fit.clear()
    assert fit.direction_at(10.0) is None and fit.add(5.0, D0)
    with pytest.raises(ValueError, match="rate fit model 'parabola': one of auto, great_circle"):
        RateFit(model="parabola")


def crossing_at_45(t_s: float) -> np.ndarray:
    return kin.boresight(-22.0 + 20.0 * t_s, 45.0)        # 20 deg/s in pan at tilt 45: a small circle


def crossing_rms_px(monkeypatch, model: str) -> float:
    with virtual_live(monkeypatch) as v:
        v.live.target(-25.0, 40.0)
        assert v.live.wait_settled(PATIENT_S)
        tracker = PixelTracker(v.live)
        tracker._fit = RateFit(model=model)      # the tracker's own fit, or the great circle for comparison
        camera = SyntheticCamera(v, lambda u, w, age: tracker.look_at_pixel(u, w, age_s=age),
                                 crossing_at_45, duration_s=2.6)
        camera.run()
        return camera.rms_px(1.0)


def test_a_target_crossing_at_tilt_45_stays_centred_in_the_loop(monkeypatch):
    # 100 ms latency, 30 fps, the emulated head on virtual time: under 2 px RMS is the goal (an
    # encoder tick is 0.9 px); a great-circle fit misses the small circle by more than a pixel
    rms_px = crossing_rms_px(monkeypatch, "auto")
    great_circle_px = crossing_rms_px(monkeypatch, "great_circle")
    assert rms_px < 2.0 and rms_px < 0.6 * great_circle_px, (rms_px, great_circle_px)


def test_the_scan_runs_round_its_corners_at_its_speed():
    scan = ScanPath((10.0, 5.0), [(-10.0, 0.0), (10.0, 0.0)], speed_dps=20.0)
    assert scan.at(0.0) == pytest.approx((10.0, 5.0, -20.0, 0.0))           # from where it was seen, left
    assert scan.at(0.5) == pytest.approx((0.0, 5.0, 20.0, 0.0))             # the left corner, turning back
    assert scan.at(1.0)[:2] == pytest.approx((10.0, 5.0))
    assert scan.at(1.5)[:2] == pytest.approx((20.0, 5.0))                   # the right corner
    assert scan.at(2.5)[:2] == pytest.approx((0.0, 5.0))                    # and round again
    one = ScanPath((0.0, 0.0), [(0.0, 10.0)], speed_dps=10.0)
    assert one.at(0.5) == pytest.approx((0.0, 5.0, 0.0, 10.0)) and one.at(3.0) == pytest.approx((0.0, 10.0, 0.0, 0.0))
