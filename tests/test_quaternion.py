"""Quaternion identities from the seed, checked against scipy's Rotation (scalar LAST: converted here)."""
import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.spatial.transform import Rotation

from pantilt.controller.errors import InputValueError
from pantilt.controller.geometry import quaternion as q

FAST = settings(max_examples=40, deadline=None)  # keep the suite quick on a loaded machine

finite = st.floats(-10.0, 10.0, allow_nan=False)
quats = (arrays(float, 4, elements=finite).filter(lambda a: np.linalg.norm(a) > 1e-3)
         .map(lambda a: a / np.linalg.norm(a)))
vectors = arrays(float, 3, elements=finite)


def to_scipy(wxyz):
    wxyz = np.asarray(wxyz)
    return Rotation.from_quat(np.concatenate([wxyz[..., 1:], wxyz[..., :1]], axis=-1))


def from_scipy(rotation):
    xyzw = rotation.as_quat()
    return np.concatenate([xyzw[..., 3:], xyzw[..., :3]], axis=-1)


@FAST
@given(quats, vectors)
def test_rotation_keeps_the_scalar_part_zero(a, v):
    sandwich = q.multiply(q.multiply(a, q.pure(v)), q.inverse(a))
    assert sandwich[0] == pytest.approx(0.0, abs=1e-9 * (1 + np.linalg.norm(v)))
    np.testing.assert_allclose(sandwich[1:], q.rotate(a, v), atol=1e-9 * (1 + np.linalg.norm(v)))


@FAST
@given(quats, vectors)
def test_rotate_matches_scipy(a, v):
    np.testing.assert_allclose(q.rotate(a, v), to_scipy(a).apply(v), atol=1e-9 * (1 + np.linalg.norm(v)))


@FAST
@given(quats, quats, vectors)
def test_composition_rot_q_of_rot_p_is_rot_qp(a, b, v):
    tol = 1e-9 * (1 + np.linalg.norm(v))
    np.testing.assert_allclose(q.rotate(a, q.rotate(b, v)), q.rotate(q.multiply(a, b), v), atol=tol)
    # and the product equals scipy's composition (a * b applies b first)
    np.testing.assert_allclose(q.rotate(q.compose(a, b), v), (to_scipy(a) * to_scipy(b)).apply(v), atol=tol)


@FAST
@given(quats, vectors)
def test_inverse_undoes_rotation(a, v):
    np.testing.assert_allclose(q.rotate(q.inverse(a), q.rotate(a, v)), v, atol=1e-9 * (1 + np.linalg.norm(v)))


@FAST
@given(quats, vectors)
def test_q_and_minus_q_rotate_identically(a, v):
    np.testing.assert_allclose(q.rotate(a, v), q.rotate(-a, v), atol=1e-9 * (1 + np.linalg.norm(v)))
    assert q.angle_between(a, -a) == pytest.approx(0.0, abs=1e-7)


@FAST
@given(quats, quats)
def test_angle_between_matches_scipy(a, b):
    expected = (to_scipy(a) * to_scipy(b).inv()).magnitude()
    assert q.angle_between(a, b) == pytest.approx(expected, abs=1e-7)


@FAST
@given(quats)
def test_matrix_round_trip_and_scipy(a):
    np.testing.assert_allclose(q.to_matrix(a), to_scipy(a).as_matrix(), atol=1e-12)
    back = q.from_matrix(q.to_matrix(a))
    assert q.angle_between(back, a) == pytest.approx(0.0, abs=1e-7)


@FAST
@given(quats)
def test_axis_angle_round_trip_and_scipy(a):
    axis, angle = q.to_axis_angle(a)
    # at exactly 180 deg the axis sign is arbitrary: compare the rotations, not the vectors
    assert angle == pytest.approx(to_scipy(a).magnitude(), abs=1e-7)
    assert (Rotation.from_rotvec(axis * angle) * to_scipy(a).inv()).magnitude() == pytest.approx(0.0, abs=1e-6)
    assert q.angle_between(q.from_axis_angle(axis, angle), a) == pytest.approx(0.0, abs=1e-7)
    assert q.angle_between(q.from_rotvec(axis * angle), a) == pytest.approx(0.0, abs=1e-7)


@FAST
@given(st.floats(-360, 360), st.floats(-180, 180))
def test_pan_tilt_is_rz_then_ry_minus_tilt_as_scipy(pan_deg, tilt_deg):
    expected = Rotation.from_euler("ZY", [pan_deg, -tilt_deg], degrees=True)   # intrinsic: Rz(pan) Ry(-tilt)
    ours = q.from_pan_tilt(math.radians(pan_deg), math.radians(tilt_deg))
    assert q.angle_between(ours, from_scipy(expected)) == pytest.approx(0.0, abs=1e-7)
    p, t = math.radians(pan_deg), math.radians(tilt_deg)
    expected_xyz = [math.cos(t) * math.cos(p), math.cos(t) * math.sin(p), math.sin(t)]
    np.testing.assert_allclose(q.boresight_of(ours), expected_xyz, atol=1e-12)


def test_vectorised_over_batches_matches_elementwise():
    rng = np.random.default_rng(1)
    a = Rotation.random(500, random_state=2)
    b = Rotation.random(500, random_state=3)
    v = rng.normal(size=(500, 3))
    ours = q.rotate(q.multiply(from_scipy(a), from_scipy(b)), v)
    np.testing.assert_allclose(ours, (a * b).apply(v), atol=1e-12)


@FAST
@given(vectors, vectors)
def test_shortest_arc_takes_u_to_v_by_the_angle_between(u, v):
    assume(np.linalg.norm(u) >= 1e-3 and np.linalg.norm(v) >= 1e-3)    # a direction, not a zero vector
    u, v = u / np.linalg.norm(u), v / np.linalg.norm(v)
    arc = q.shortest_arc(u, v)
    np.testing.assert_allclose(q.rotate(arc, u), v, atol=1e-7)
    expected = math.acos(max(-1.0, min(1.0, float(np.dot(u, v)))))
    assert q.angle_between(arc, q.IDENTITY) == pytest.approx(expected, abs=1e-6)


@pytest.mark.parametrize("off_rad", [1e-4, 1e-7, 1.19e-7, 1e-9, 1e-12])
def test_shortest_arc_keeps_its_precision_near_antiparallel(off_rad):
    # found by hypothesis: u 1.19e-7 rad off -v went through the fallback axis, 1e-6 off v
    u = np.array([math.sin(off_rad), 0.0, -math.cos(off_rad)])
    v = np.array([0.0, 0.0, 1.0])
    np.testing.assert_allclose(q.rotate(q.shortest_arc(u, v), u), v, atol=1e-8)


def test_shortest_arc_antiparallel_is_half_turn():
    arc = q.shortest_arc([1.0, 0, 0], [-1.0, 0, 0])
    np.testing.assert_allclose(q.rotate(arc, [1.0, 0, 0]), [-1.0, 0, 0], atol=1e-12)


@FAST
@given(quats)
def test_swing_twist_recomposes_and_twist_is_about_the_axis(a):
    swing, twist = q.swing_twist(a, np.array([1.0, 0, 0]))
    assert q.angle_between(q.multiply(swing, twist), a) == pytest.approx(0.0, abs=1e-7)
    np.testing.assert_allclose(twist[2:], 0.0, atol=1e-12)
    # the swing moves the boresight exactly like the full rotation
    np.testing.assert_allclose(q.rotate(swing, [1.0, 0, 0]), q.rotate(a, [1.0, 0, 0]), atol=1e-9)


@pytest.mark.parametrize("bad", [[0, 0, 0, 0], [math.nan, 0, 0, 1], [math.inf, 0, 0, 0]])
def test_normalize_rejects_zero_nan_inf(bad):
    with pytest.raises(InputValueError):
        q.normalize(bad)


def test_wrong_shape_is_named():
    with pytest.raises(InputValueError, match=r"shape \(\.\.\., 4\), got \(3,\)"):
        q.normalize([1.0, 0.0, 0.0])
