"""Time scaling of the arc angle, checked against the closed-form trapezoid and finite differences."""
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pantilt.controller.errors import InputValueError
from pantilt.controller.motion.path_profiles import LimitedProfile
from pantilt.controller.motion.time_scaling import profile_samples


def closed_form_trapezoid(t, distance, v, a):
    """Textbook trapezoid, written out independently of the module."""
    ramp = v / a
    total = distance / v + ramp
    out = []
    for ti in t:
        if ti <= ramp:
            out.append(0.5 * a * ti * ti)
        elif ti >= total - ramp:
            out.append(distance - 0.5 * a * (total - ti) ** 2)
        else:
            out.append(0.5 * a * ramp * ramp + v * (ti - ramp))
    return np.array(out)


def test_trapezoid_matches_closed_form_when_duration_is_whole_ticks():
    # 90 deg at 45 deg/s with 180 deg/s^2: ramps 0.25 s, duration 2.25 s = 225 ticks at 100 Hz
    s = profile_samples(90.0, speed=45.0, accel=180.0, rate_hz=100.0)
    assert s.shape == (226,)
    np.testing.assert_allclose(s, closed_form_trapezoid(np.arange(226) / 100.0, 90.0, 45.0, 180.0), atol=1e-9)
    assert s[-1] == 90.0 and s[0] == 0.0


@settings(max_examples=60, deadline=None)
@given(st.floats(0.5, 400.0), st.floats(1.0, 200.0), st.floats(5.0, 2000.0),
       st.sampled_from([50.0, 100.0, 200.0, 333.0]))
def test_trapezoid_limits_and_equal_cruise_steps(distance, speed, accel, rate):
    s = profile_samples(distance, speed=speed, accel=accel, rate_hz=rate)
    assert s[0] == 0.0 and s[-1] == distance
    stream = np.concatenate([[0.0], s, [distance]])          # at rest before and after
    steps = np.diff(stream)
    assert np.all(steps >= -1e-12)
    assert steps.max() <= speed / rate * (1 + 1e-9)
    assert np.abs(np.diff(stream, 2)).max() <= accel / rate ** 2 * (1 + 1e-6) + 1e-12
    # duration: the minimum time rounded up to a whole tick
    t_min = distance / speed + speed / accel if distance >= speed ** 2 / accel else 2 * math.sqrt(distance / accel)
    assert (s.shape[0] - 1) == math.ceil(t_min * rate - 1e-9)
    # cruise: every tick advances by exactly the same angle
    cruise = steps[1:-1][np.isclose(steps[1:-1], steps.max(), rtol=0, atol=1e-9)]
    if cruise.size > 3:
        assert np.ptp(cruise) < 1e-9


def test_triangle_when_cruise_speed_is_never_reached():
    s = profile_samples(2.0, speed=45.0, accel=180.0, rate_hz=1000.0)
    peak = np.max(np.diff(s)) * 1000.0
    assert peak == pytest.approx(math.sqrt(180.0 * 2.0), rel=1e-2)   # v_peak = sqrt(a d), less a dt / 2
    assert (s.shape[0] - 1) / 1000.0 == pytest.approx(2 * math.sqrt(2.0 / 180.0), abs=1e-3)


def test_infinite_accel_is_constant_velocity_from_first_to_last_sample():
    s = profile_samples(30.0, speed=10.0, accel=math.inf, rate_hz=50.0)
    steps = np.diff(s)
    assert s.shape == (151,)
    np.testing.assert_allclose(steps, 10.0 / 50.0, rtol=0, atol=1e-12)
    assert s[-1] == 30.0


def test_fixed_duration_is_exact_and_infeasible_is_refused():
    s = profile_samples(45.0, speed=1.0, accel=180.0, rate_hz=100.0, duration_s=3.0)
    assert s.shape == (301,) and s[-1] == 45.0
    with pytest.raises(InputValueError, match="needs at least"):
        profile_samples(90.0, speed=1.0, accel=10.0, rate_hz=100.0, duration_s=1.0)


def test_jerk_limited_s_curve_respects_all_three_limits():
    rate = 200.0
    v, a, j = 45.0, 180.0, 900.0
    s = profile_samples(90.0, speed=v, accel=a, jerk=j, rate_hz=rate)
    trapezoid = profile_samples(90.0, speed=v, accel=a, rate_hz=rate)
    assert s[-1] == 90.0 and s.shape[0] > trapezoid.shape[0]      # smoother costs time
    stream = np.concatenate([[0.0] * 3, s, [90.0] * 3])
    assert np.diff(stream).max() * rate <= v * (1 + 1e-6)
    assert np.abs(np.diff(stream, 2)).max() * rate ** 2 <= a * 1.01
    # third differences of a sampled jerk-limited curve are bounded by j (small sampling slack)
    assert np.abs(np.diff(stream, 3)).max() * rate ** 3 <= j * 1.05
    # a cruise at exactly v exists for this long move: equal steps
    steps = np.diff(s)
    cruise = steps[np.isclose(steps, v / rate, atol=1e-9)]
    assert cruise.size > 100


@pytest.mark.parametrize("kwargs, match", [
    (dict(speed=-1.0, accel=10.0), "speed must be a number > 0"),
    (dict(speed=math.nan, accel=10.0), "speed"),
    (dict(speed=10.0, accel=0.0), "accel must be a number > 0 or inf"),
    (dict(speed=10.0, accel=math.inf, jerk=100.0), "jerk limit needs a finite accel"),
])
def test_bad_numbers_are_refused(kwargs, match):
    with pytest.raises(InputValueError, match=match):
        profile_samples(10.0, rate_hz=100.0, **kwargs)


def test_zero_distance_is_one_sample():
    np.testing.assert_array_equal(profile_samples(0.0, speed=1.0, accel=1.0, rate_hz=10.0), [0.0])


def test_limited_profile_on_a_straight_path_approaches_the_trapezoid():
    # one coordinate c(lam) = lam: the limited timing is the trapezoid's minimum time
    lam = np.linspace(0.0, 90.0, 91)
    profile = LimitedProfile(lam, lam[None, :], v_max=[45.0], a_max=[180.0])
    assert profile.duration_s == pytest.approx(90.0 / 45.0 + 45.0 / 180.0, rel=2e-2)
    samples = profile.sample(100.0)
    assert samples[0] == 0.0 and samples[-1] == 90.0
    assert np.diff(samples).max() * 100.0 <= 45.0 * (1 + 1e-6)


def _stepped_passes(lam, coords, v_max, a_max):
    """(x, cap) Reference: the forward / backward passes of LimitedProfile's docstring, every grid point
    stepped in a plain loop (x = lam_dot^2; half of each acceleration budget kept for curvature)."""
    h = lam[1] - lam[0]
    d1 = np.abs(np.gradient(coords, h, axis=1))
    d2 = np.abs(np.gradient(np.gradient(coords, h, axis=1), h, axis=1))
    m = lam.shape[0]
    x = np.full(m, np.inf)
    for k in range(coords.shape[0]):
        with np.errstate(divide="ignore"):
            x = np.minimum(x, np.where(d1[k] > 1e-12, (v_max[k] / d1[k]) ** 2, np.inf))
            if math.isfinite(a_max[k]):
                x = np.minimum(x, np.where(d2[k] > 1e-12, a_max[k] / (2.0 * d2[k]), np.inf))
    x = np.where(np.isfinite(x), x, 1e12)
    cap = x.copy()
    x = x.tolist()

    def reach(i, from_x, x_):   # from x_ at point i: the furthest x one grid step away
        u = min([max(0.0, a_max[k] - d2[k, i] * x_) / d1[k, i] for k in range(len(a_max))
                 if math.isfinite(a_max[k]) and d1[k, i] > 1e-12], default=math.inf)
        return from_x + 2.0 * h * u

    x[0] = x[-1] = 0.0
    for i in range(m - 2, -1, -1):
        cand = min(x[i], reach(i + 1, x[i + 1], x[i + 1]))
        x[i] = min(cand, reach(i, x[i + 1], cand))
    for i in range(m - 1):
        cand = min(x[i + 1], reach(i, x[i], x[i]))
        x[i + 1] = min(cand, reach(i + 1, x[i], cand))
    return np.array(x), cap


@pytest.mark.slow   # about a second or more of emulator time or examples
@pytest.mark.parametrize("case", ["zenith_like", "one_coordinate", "constant_coordinate", "four_coordinates",
                                  "one_accel_unlimited"])
def test_limited_profile_skipping_passes_match_stepping_every_point(case):
    # LimitedProfile steps only where the cap cannot be followed; it must equal stepping everywhere
    lam = np.linspace(0.0, 60.0, 3001)
    swing = 170.0 * np.tanh((lam - 25.0) / 1.5)          # pan swinging round near a pole
    bump = 40.0 * np.exp(-((lam - 25.0) / 6.0) ** 2)
    wiggle = 5.0 * np.sin(lam / 3.0)
    coords, v_max, a_max = {
        "zenith_like": ([lam, swing, bump], [45.0, 150.0, 120.0], [180.0, 900.0, 600.0]),
        "one_coordinate": ([lam + wiggle], [45.0], [180.0]),
        "constant_coordinate": ([lam, np.full_like(lam, 3.0), bump], [45.0, 150.0, 120.0], [180.0, 900.0, 600.0]),
        "four_coordinates": ([lam, swing, bump, wiggle], [45.0, 150.0, 120.0, 20.0], [180.0, 900.0, 600.0, 90.0]),
        "one_accel_unlimited": ([lam, swing, bump], [45.0, 150.0, 120.0], [180.0, math.inf, 600.0]),
    }[case]
    coords = np.array(coords)
    profile = LimitedProfile(lam, coords, v_max=v_max, a_max=a_max)
    np.testing.assert_array_equal(profile.lam, lam)   # the grid is the knots: no interpolation
    expected, cap = _stepped_passes(lam, coords, v_max, a_max)
    np.testing.assert_allclose(profile.x, expected, rtol=1e-12, atol=0.0)
    # the passes did work: braking / accelerating stretches below the velocity cap
    assert np.count_nonzero(expected < 0.999 * cap) > 100
