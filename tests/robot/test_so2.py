"""Matrix operators (eqs. 1, 4): exact identities, so tolerances are a few ulps."""

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from phr_sim.robot import so2

angles = st.floats(-10.0, 10.0, allow_nan=False)


@given(angles)
def test_rotation_is_orthogonal_with_unit_determinant(theta):
    r = so2.R(theta)
    assert np.allclose(r @ r.T, np.eye(2), atol=1e-14)
    assert abs(np.linalg.det(r) - 1.0) < 1e-14


@given(angles)
def test_pq_split_rebuilds_the_rotation(theta):
    p, q = so2.pq(theta)
    assert abs(p**2 + q**2 - 1.0) < 1e-14
    assert np.allclose(so2.from_pq(p, q), p * np.eye(2) + q * so2.S1, atol=0)
    assert np.allclose(so2.from_pq(p, q), so2.R(theta), atol=1e-15)


@given(angles, st.floats(-5, 5, allow_nan=False))
def test_rotation_derivative_is_R_S(theta, omega):
    h = 1e-6
    numeric = (so2.R(theta + h * omega) - so2.R(theta - h * omega)) / (2 * h)
    assert np.allclose(numeric, so2.R(theta) @ so2.S(omega), atol=1e-7 * (1 + abs(omega)))


def test_skew_and_unit_vectors():
    assert np.array_equal(so2.S1 @ so2.E1, so2.E2)
    assert np.array_equal(so2.S(2.0), 2.0 * so2.S1)
    assert np.allclose(so2.R(np.pi / 2) @ so2.E1, so2.E2)


def test_stacked_rotation_matches_scalar():
    theta = np.linspace(-3, 3, 7)
    stacked = so2.apply(so2.R(theta), np.array([1.0, 2.0]))
    for i, t in enumerate(theta):
        assert np.allclose(stacked[:, i], so2.R(t) @ [1.0, 2.0], atol=1e-15)
    assert np.allclose(so2.angle(stacked), so2.wrap(theta + np.arctan2(2, 1)))


@given(st.floats(-100, 100, allow_nan=False))
def test_wrap_range(theta):
    w = so2.wrap(theta)
    assert -np.pi < w <= np.pi
    assert abs(np.sin(w) - np.sin(theta)) < 1e-9 and abs(np.cos(w) - np.cos(theta)) < 1e-9
