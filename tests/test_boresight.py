"""geometry/boresight.py, the one boresight module, against scipy's Rotation as the reference."""
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pantilt.controller.errors import InputValueError
from pantilt.controller.geometry import kinematics as kin
from pantilt.controller.geometry.boresight import arc_deg, boresight, boresight_of, cross, norm


def test_boresight_of_is_the_rotated_x_axis():
    rng = np.random.default_rng(11)
    q_xyzw = rng.normal(size=(200, 4))
    q_xyzw /= np.linalg.norm(q_xyzw, axis=1, keepdims=True)
    reference = Rotation.from_quat(q_xyzw).apply([1.0, 0.0, 0.0])
    wxyz = q_xyzw[:, [3, 0, 1, 2]]
    np.testing.assert_allclose(boresight_of(wxyz), reference, atol=1e-12)
    for one, expected in zip(wxyz[:5], reference[:5]):     # the single-quaternion path agrees
        np.testing.assert_allclose(boresight_of(one), expected, atol=1e-12)


def test_joint_boresight_is_the_orientation_boresight():
    pan, tilt = np.meshgrid(np.linspace(-270, 270, 19), np.linspace(-120, 120, 17))
    rotation = Rotation.from_euler("ZY", np.stack([pan.ravel(), -tilt.ravel()], axis=1), degrees=True)
    expected = rotation.apply([1.0, 0.0, 0.0])
    np.testing.assert_allclose(boresight(pan.ravel(), tilt.ravel()), expected, atol=1e-12)
    np.testing.assert_allclose(boresight(30.0, 10.0), boresight(np.array(30.0), np.array(10.0)), atol=1e-15)
    assert kin.boresight is boresight     # one implementation, also under the kinematics' name


def test_arc_deg_is_precise_near_zero_and_half_a_turn():
    a = np.array([1.0, 0.0, 0.0])
    for angle_deg in (1e-7, 0.5, 90.0, 179.0, 180.0 - 1e-7):
        b = np.array([math.cos(math.radians(angle_deg)), math.sin(math.radians(angle_deg)), 0.0])
        assert arc_deg(a, b) == pytest.approx(angle_deg, rel=1e-9)
        assert arc_deg(3.0 * a, 0.5 * b) == pytest.approx(angle_deg, rel=1e-9)   # any lengths
    rng = np.random.default_rng(3)
    u, v = rng.normal(size=(50, 3)), rng.normal(size=(50, 3))
    reference = np.degrees(np.arccos(np.sum(u * v, axis=1) / np.linalg.norm(u, axis=1) / np.linalg.norm(v, axis=1)))
    np.testing.assert_allclose(arc_deg(u, v), reference, atol=1e-9)
    np.testing.assert_allclose([arc_deg(x, y) for x, y in zip(u, v)], reference, atol=1e-9)


def test_cross_and_norm_match_numpy():
    rng = np.random.default_rng(5)
    for a, b in rng.normal(size=(20, 2, 3)):
        np.testing.assert_allclose(cross(a, b), np.cross(a, b), atol=1e-15)
        assert norm(a) == pytest.approx(np.linalg.norm(a), rel=1e-15)


def test_boresight_of_rejects_other_shapes():
    with pytest.raises(InputValueError, match=r"shape \(\.\.\., 4\), got \(3,\)"):
        boresight_of([1.0, 0.0, 0.0])
