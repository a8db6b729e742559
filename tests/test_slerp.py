"""Slerp: the seed's formula, short way, constant angular velocity, safe near theta = 0; vs scipy Slerp."""
import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.spatial.transform import Rotation, Slerp

from pantilt.controller.geometry import quaternion as q
from pantilt.controller.geometry.slerp import slerp

FAST = settings(max_examples=40, deadline=None)  # keep the suite quick on a loaded machine

quats = arrays(float, 4, elements=st.floats(-1, 1)).filter(lambda a: np.linalg.norm(a) > 1e-2).map(
    lambda a: a / np.linalg.norm(a))


def xyzw(wxyz):
    return np.concatenate([wxyz[..., 1:], wxyz[..., :1]], axis=-1)


@pytest.mark.slow   # about a second or more of emulator time or examples
@FAST
@given(quats, quats)
def test_matches_scipy_slerp(a, b):
    # at a 180 deg relative rotation (q1 . q2 = 0) both ways round are shortest: no unique answer
    assume(abs(float(np.dot(a, b))) > 1e-3)
    u = np.linspace(0.0, 1.0, 11)
    reference = Slerp([0.0, 1.0], Rotation.from_quat(np.stack([xyzw(a), xyzw(b)])))(u)
    ours = slerp(a, b, u)
    for mine, theirs in zip(ours, reference.as_quat()):
        assert q.angle_between(mine, np.concatenate([theirs[3:], theirs[:3]])) == pytest.approx(0.0, abs=1e-6)


@FAST
@given(quats, quats)
def test_equal_steps_give_equal_angles(a, b):
    samples = slerp(a, b, np.linspace(0.0, 1.0, 21))
    steps = q.angle_between(samples[1:], samples[:-1])
    total = q.angle_between(a, b)
    np.testing.assert_allclose(steps, total / 20, atol=1e-7)


@FAST
@given(quats, quats)
def test_short_way_and_unit_norm(a, b):
    samples = slerp(a, -b, np.linspace(0.0, 1.0, 9))   # sign-flipped target: same rotation
    np.testing.assert_allclose(np.linalg.norm(samples, axis=-1), 1.0, atol=1e-12)
    # never longer than the shortest rotation between them
    assert np.sum(q.angle_between(samples[1:], samples[:-1])) <= q.angle_between(a, b) + 1e-7


def test_endpoints_exact():
    a = q.from_axis_angle([0, 0, 1], 0.3)
    b = q.from_axis_angle([1, 1, 0], 2.0)
    np.testing.assert_allclose(slerp(a, b, 0.0), a, atol=1e-15)
    np.testing.assert_allclose(slerp(a, b, 1.0), b, atol=1e-15)


@pytest.mark.parametrize("tiny", [0.0, 1e-12, 1e-8, 3e-7])
def test_identical_and_nearly_identical_inputs_no_nan(tiny):
    a = q.from_axis_angle([0.2, -0.5, 1.0], 1.1)
    b = q.multiply(q.from_axis_angle([1.0, 0, 0], tiny), a)
    for target in (b, -b):
        samples = slerp(a, target, np.linspace(0.0, 1.0, 5))
        assert np.all(np.isfinite(samples))
        np.testing.assert_allclose(np.linalg.norm(samples, axis=-1), 1.0, atol=1e-12)
        assert q.angle_between(samples[-1], b) == pytest.approx(0.0, abs=1e-9)


def test_closed_form_quarter_turn():
    # slerp from identity to a 90 deg turn about z at u is a turn by 90 u deg about z
    b = q.from_axis_angle([0, 0, 1], np.pi / 2)
    for u in (0.1, 0.25, 0.5, 0.9):
        assert q.angle_between(slerp(q.IDENTITY, b, u), q.from_axis_angle([0, 0, 1], u * np.pi / 2)) < 1e-12
