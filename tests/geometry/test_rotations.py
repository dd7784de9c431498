"""Rotation distances and angle wrapping."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from pivot_testbed.geometry import geodesic_angle_deg, geodesic_angle_rad, wrap_deg

from .strategies import SETTINGS, rotations


@SETTINGS
@given(rotations, rotations)
def test_geodesic_angle_matches_scipy(a: Rotation, b: Rotation) -> None:
    expected = (a.inv() * b).magnitude()
    assert geodesic_angle_rad(a.as_matrix(), b.as_matrix()) == pytest.approx(expected, abs=1e-6)
    assert geodesic_angle_deg(a.as_matrix(), b.as_matrix()) == pytest.approx(np.degrees(expected), abs=1e-4)


@SETTINGS
@given(rotations)
def test_identical_rotations_give_zero_not_nan(a: Rotation) -> None:
    matrix = a.as_matrix()
    angle = geodesic_angle_rad(matrix, matrix)
    assert np.isfinite(angle)
    assert angle == pytest.approx(0.0, abs=1e-6)


def test_rounding_beyond_one_does_not_give_nan() -> None:
    # trace slightly above 3 by rounding must clip to angle 0
    almost_identity = np.eye(3) * (1.0 + 1e-15)
    assert geodesic_angle_rad(almost_identity, almost_identity) == 0.0


def test_geodesic_angle_vectorized() -> None:
    a = Rotation.from_euler("z", [[0.0], [30.0], [180.0]], degrees=True).as_matrix()
    np.testing.assert_allclose(geodesic_angle_deg(a, np.eye(3)), [0.0, 30.0, 180.0], atol=1e-6)


@SETTINGS
@given(st.floats(min_value=-1e4, max_value=1e4))
def test_wrap_deg_range_and_equivalence(angle: float) -> None:
    wrapped = float(wrap_deg(angle))
    assert -180.0 <= wrapped < 180.0
    assert np.cos(np.radians(wrapped)) == pytest.approx(np.cos(np.radians(angle)), abs=1e-9)
    assert np.sin(np.radians(wrapped)) == pytest.approx(np.sin(np.radians(angle)), abs=1e-9)


def test_wrap_deg_fixed_cases() -> None:
    np.testing.assert_array_equal(
        wrap_deg(np.array([180.0, -180.0, 190.0, 360.0, -190.0])), [-180.0, -180.0, -170.0, 0.0, 170.0]
    )
