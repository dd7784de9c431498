"""WGS84 <-> local ENU through pymap3d."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from pivot_testbed.geometry import enu_from_geodetic, geodetic_from_enu
from pivot_testbed.scene.model import GeodeticOrigin

from .strategies import SETTINGS

WGS84_A = 6378137.0
WGS84_E2 = 6.69437999014e-3

origins = st.builds(
    GeodeticOrigin,
    latitude_deg=st.floats(min_value=-85.0, max_value=85.0),
    longitude_deg=st.floats(min_value=-180.0, max_value=180.0),
    height_m=st.floats(min_value=-100.0, max_value=4000.0),
)
horizontal = st.floats(min_value=-7000.0, max_value=7000.0)
enu_points = st.tuples(horizontal, horizontal, st.floats(min_value=-500.0, max_value=3000.0)).map(np.array)
"""ENU points within 10 km of the origin."""

ORIGIN = GeodeticOrigin(latitude_deg=45.0, longitude_deg=7.0, height_m=300.0)


@SETTINGS
@given(origins, st.lists(enu_points, min_size=1, max_size=5).map(np.stack))
def test_enu_round_trip_within_a_millimetre(origin: GeodeticOrigin, enu: np.ndarray) -> None:
    back = enu_from_geodetic(*geodetic_from_enu(enu, origin), origin)
    assert back.shape == enu.shape
    assert np.abs(back - enu).max() < 1e-3


@SETTINGS
@given(origins, st.floats(-0.05, 0.05), st.floats(-0.05, 0.05), st.floats(-200.0, 2000.0))
def test_geodetic_round_trip(origin: GeodeticOrigin, dlat: float, dlon: float, height: float) -> None:
    lat = float(np.clip(origin.latitude_deg + dlat, -89.0, 89.0))
    lon = origin.longitude_deg + dlon
    lat_back, lon_back, height_back = geodetic_from_enu(enu_from_geodetic(lat, lon, height, origin), origin)
    # 1e-8 degrees is about a millimetre
    assert lat_back[0] == pytest.approx(lat, abs=1e-8)
    assert (lon_back[0] - lon + 180.0) % 360.0 - 180.0 == pytest.approx(0.0, abs=1e-8)
    assert height_back[0] == pytest.approx(height, abs=1e-3)


def test_origin_maps_to_zero() -> None:
    enu = enu_from_geodetic(ORIGIN.latitude_deg, ORIGIN.longitude_deg, ORIGIN.height_m, ORIGIN)
    np.testing.assert_allclose(enu, [[0.0, 0.0, 0.0]], atol=1e-9)


def test_small_step_north_is_the_meridian_arc() -> None:
    enu = enu_from_geodetic(ORIGIN.latitude_deg + 1e-5, ORIGIN.longitude_deg, ORIGIN.height_m, ORIGIN)[0]
    # meridian radius of curvature on WGS84 (a sphere of 6371 km would be off by ~0.6 mm here)
    sin2 = math.sin(math.radians(ORIGIN.latitude_deg)) ** 2
    meridian_radius = WGS84_A * (1.0 - WGS84_E2) / (1.0 - WGS84_E2 * sin2) ** 1.5
    expected_north = (meridian_radius + ORIGIN.height_m) * math.radians(1e-5)
    assert expected_north == pytest.approx(1.1114, abs=1e-4)
    assert enu[1] == pytest.approx(expected_north, abs=1e-5)
    assert enu[0] == pytest.approx(0.0, abs=1e-8)
    assert enu[2] == pytest.approx(0.0, abs=1e-6)


def test_earth_curvature_is_not_flattened() -> None:
    # 10 km east along the ellipsoid at the origin's height drops below the tangent plane by ~d^2 / (2 R)
    lat, lon, height = geodetic_from_enu(np.array([10_000.0, 0.0, 0.0]), ORIGIN)
    enu = enu_from_geodetic(lat, lon, ORIGIN.height_m, ORIGIN)[0]
    assert enu[2] == pytest.approx(-(10_000.0**2) / (2 * 6.38e6), rel=0.01)
    assert height[0] - ORIGIN.height_m == pytest.approx(7.8, abs=0.1)


def test_vectorized_matches_point_by_point() -> None:
    lat = ORIGIN.latitude_deg + np.array([0.001, -0.002, 0.0])
    lon = ORIGIN.longitude_deg + np.array([0.0, 0.003, -0.001])
    height = np.array([310.0, 250.0, 400.0])
    batch = enu_from_geodetic(lat, lon, height, ORIGIN)
    assert batch.shape == (3, 3)
    for i in range(3):
        np.testing.assert_allclose(batch[i], enu_from_geodetic(lat[i], lon[i], height[i], ORIGIN)[0])
    # a scalar height broadcasts against arrays of latitude and longitude
    assert enu_from_geodetic(lat, lon, 300.0, ORIGIN).shape == (3, 3)


def test_rejects_bad_shapes() -> None:
    with pytest.raises(ValueError, match="1-D"):
        enu_from_geodetic(np.zeros((2, 2)), 0.0, 0.0, ORIGIN)
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        geodetic_from_enu(np.zeros((4, 2)), ORIGIN)
    with pytest.raises(ValueError, match="non-finite"):
        enu_from_geodetic(float("nan"), 0.0, 0.0, ORIGIN)
    with pytest.raises(ValueError, match="non-finite"):
        geodetic_from_enu(np.array([0.0, np.inf, 0.0]), ORIGIN)


def test_reexpress_poses_between_origins_is_exact() -> None:
    from pivot_testbed.geometry.frames import look_at
    from pivot_testbed.geometry.geodesy import enu_rotation, reexpress_poses

    a = GeodeticOrigin(latitude_deg=46.5, longitude_deg=6.5, height_m=400.0)
    b = GeodeticOrigin(latitude_deg=46.5008, longitude_deg=6.5011, height_m=431.0)
    poses = np.array([look_at([10.0, 20.0, 30.0], [0.0, 0.0, 0.0]), look_at([-15.0, 5.0, 12.0], [3.0, 1.0, 0.0])])
    moved = reexpress_poses(poses, a, b)
    # the same physical points, whichever frame they are expressed in
    for pose, pose_b in zip(poses, moved, strict=True):
        lat, lon, h = geodetic_from_enu(pose[:3, 3], a)
        np.testing.assert_allclose(enu_from_geodetic(lat, lon, h, b)[0], pose_b[:3, 3], atol=1e-9)
    # a baseline between two cameras keeps its length and turns with the frames
    baseline_a = poses[1, :3, 3] - poses[0, :3, 3]
    baseline_b = moved[1, :3, 3] - moved[0, :3, 3]
    np.testing.assert_allclose(enu_rotation(a, b) @ baseline_a, baseline_b, atol=1e-7)
    np.testing.assert_allclose(reexpress_poses(moved, b, a), poses, atol=1e-8)
    rotation = enu_rotation(a, b)
    np.testing.assert_allclose(rotation.T @ rotation, np.eye(3), atol=1e-12)
