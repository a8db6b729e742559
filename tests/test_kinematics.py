"""Kinematics: forward vs scipy's Euler angles, inverse round trips, branch choice, flips, limit messages."""
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from pantilt.controller.errors import TargetError
from pantilt.controller.geometry import kinematics as kin
from pantilt.controller.geometry import quaternion as q
from pantilt.controller.settings.model import DEFAULT_HEAD, HeadConfig, JointConfig

FAST = settings(max_examples=50, deadline=None)

FLIP_HEAD = HeadConfig(tilt=JointConfig("tilt", 2, min_deg=-30.0, max_deg=180.0))


def scipy_quat(pan_deg, tilt_deg):
    xyzw = Rotation.from_euler("ZY", [pan_deg, -tilt_deg], degrees=True).as_quat()
    return np.concatenate([xyzw[3:], xyzw[:3]])


@FAST
@given(st.floats(-180, 180), st.floats(-90, 90))
def test_forward_matches_scipy_and_boresight_formula(pan, tilt):
    assert q.angle_between(kin.forward(pan, tilt), scipy_quat(pan, tilt)) == pytest.approx(0.0, abs=1e-7)
    p, t = math.radians(pan), math.radians(tilt)
    expected = [math.cos(t) * math.cos(p), math.cos(t) * math.sin(p), math.sin(t)]
    np.testing.assert_allclose(kin.boresight(pan, tilt), expected, atol=1e-12)
    # the boresight is the head's +x axis
    np.testing.assert_allclose(q.boresight_of(kin.forward(pan, tilt)), kin.boresight(pan, tilt), atol=1e-12)


@FAST
@given(st.floats(-179.9, 179.9), st.floats(-89.9, 89.9))
def test_inverse_round_trip(pan, tilt):
    p, t = kin.inverse(kin.forward(pan, tilt)[None, :], DEFAULT_HEAD, pan, tilt)
    assert p[0] == pytest.approx(pan, abs=1e-6) and t[0] == pytest.approx(tilt, abs=1e-6)


@FAST
@given(st.floats(-179.9, 179.9), st.floats(-89.0, 89.0), st.floats(-180, 180))
def test_inverse_drops_roll_and_keeps_the_boresight(pan, tilt, roll_deg):
    rolled = q.multiply(kin.forward(pan, tilt), q.from_axis_angle([1.0, 0, 0], math.radians(roll_deg)))
    p, t = kin.inverse(rolled[None, :], DEFAULT_HEAD, pan, tilt)
    np.testing.assert_allclose(kin.boresight(p[0], t[0]), kin.boresight(pan, tilt), atol=1e-9)
    assert kin.dropped_roll_deg(rolled) == pytest.approx(abs(roll_deg), abs=1e-5)


def test_pan_is_unwrapped_across_180_without_a_full_turn():
    pans = np.linspace(170.0, 190.0, 21)
    quats = kin.forward(pans, 10.0)
    p, t = kin.inverse(quats, HeadConfig(pan=JointConfig("pan", 1, min_deg=-270.0, max_deg=270.0)), 170.0, 10.0)
    np.testing.assert_allclose(p, pans, atol=1e-9)     # continues to 190, does not jump to -170
    assert np.max(np.abs(np.diff(p))) < 1.5


def test_nearest_solution_prefers_the_branch_near_the_current_pan():
    head = HeadConfig(pan=JointConfig("pan", 1, min_deg=-270.0, max_deg=270.0))
    d = kin.boresight(-170.0, 0.0)
    assert kin.nearest_solution(head, d, 175.0, 0.0)[0] == pytest.approx(190.0)
    assert kin.nearest_solution(head, d, -100.0, 0.0)[0] == pytest.approx(-170.0)
    # with +-180 limits the 190 branch does not exist
    assert kin.nearest_solution(DEFAULT_HEAD, d, 175.0, 0.0)[0] == pytest.approx(-170.0)


def test_flip_solution_used_when_the_tilt_range_allows():
    d = kin.boresight(180.0, 60.0)     # behind and up
    found = kin.solutions(FLIP_HEAD, d)
    assert any(abs(p) < 1e-9 and abs(t - 120.0) < 1e-9 for p, t in found)   # (0, 120): tilt over the top
    assert kin.nearest_solution(FLIP_HEAD, d, 0.0, 80.0) == pytest.approx((0.0, 120.0))
    np.testing.assert_allclose(kin.boresight(0.0, 120.0), d, atol=1e-12)
    assert not any(t > 90 for _, t in kin.solutions(DEFAULT_HEAD, d))


def test_unreachable_direction_names_the_limit():
    head = HeadConfig(tilt=JointConfig("tilt", 2, min_deg=-30.0, max_deg=60.0))
    with pytest.raises(TargetError, match="tilt 80.0 deg is above the tilt limit 60.0 deg"):
        kin.nearest_solution(head, kin.boresight(0.0, 80.0), 0.0, 0.0)
    narrow_pan = HeadConfig(pan=JointConfig("pan", 1, min_deg=-90.0, max_deg=90.0))
    with pytest.raises(TargetError, match="pan 180.0 deg is above the pan limit 90.0 deg"):
        kin.nearest_solution(narrow_pan, kin.boresight(180.0, 0.0), 0.0, 0.0)


def test_joint_pose_outside_limits_is_an_error_never_wrapped():
    with pytest.raises(TargetError, match="tilt 95.0 deg is above the tilt limit 90.0 deg"):
        kin.check_joint_pose(DEFAULT_HEAD, 0.0, 95.0)
    with pytest.raises(TargetError, match="pan -190.0 deg is below the pan limit -180.0 deg"):
        kin.check_joint_pose(DEFAULT_HEAD, -190.0, 0.0)
    kin.check_joint_pose(DEFAULT_HEAD, 180.0, -90.0)   # the limits themselves are fine


def test_pole_samples_keep_their_neighbours_pan():
    d = np.array([kin.boresight(30.0, 80.0), [0.0, 0.0, 1.0], kin.boresight(30.0, 85.0)])
    p, t = kin.track(d, 30.0)
    np.testing.assert_allclose(p, 30.0, atol=1e-9)
    np.testing.assert_allclose(t, [80.0, 90.0, 85.0], atol=1e-9)


def test_inverse_takes_the_flipped_branch_when_nearer_and_names_limits():
    # samples looking behind and up, starting from a pose tilted over the top
    quats = kin.forward(np.array([180.0, 180.0]), np.array([60.0, 50.0]))
    p, t = kin.inverse(quats, FLIP_HEAD, 0.0, 115.0)
    np.testing.assert_allclose(p, [0.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(t, [120.0, 130.0], atol=1e-9)
    with pytest.raises(TargetError, match="above the tilt limit 60.0 deg"):
        kin.inverse(kin.forward(0.0, np.array([50.0, 70.0])), HeadConfig(tilt=JointConfig("tilt", 2, max_deg=60.0)),
                    0.0, 50.0)


@FAST
@given(st.lists(st.tuples(st.floats(-400, 400), st.floats(-180, 180)), min_size=1, max_size=6))
def test_one_pose_and_arrays_of_poses_give_the_same_orientation_and_boresight(poses):
    # forward / boresight / boresight_of take a plain-float path for one pose: it must agree with the array path
    pan, tilt = np.array(poses).T
    q_batch, d_batch = kin.forward(pan, tilt), kin.boresight(pan, tilt)
    np.testing.assert_allclose(q.boresight_of(q_batch), d_batch, atol=1e-12)
    for k, (p, t) in enumerate(poses):
        np.testing.assert_allclose(kin.forward(p, t), q_batch[k], atol=1e-12)
        np.testing.assert_allclose(kin.boresight(p, t), d_batch[k], atol=1e-12)
        np.testing.assert_allclose(q.boresight_of(q_batch[k]), d_batch[k], atol=1e-12)


@FAST
@given(st.lists(st.floats(-720, 720), min_size=1, max_size=30), st.booleans())
def test_unwrap_deg_is_numpys_unwrap_in_degrees(angles, small_steps):
    # unwrap_deg skips the work when no step reaches 180 deg; either way it must equal np.unwrap
    angles = np.array(angles)
    if small_steps:
        angles = np.cumsum(np.clip(angles, -179.0, 179.0))
    expected = np.degrees(np.unwrap(np.radians(angles)))
    np.testing.assert_allclose(kin.unwrap_deg(angles), expected, atol=1e-9)
