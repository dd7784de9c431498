"""DJI attitude (yaw clockwise from north, pitch -90 = nadir, roll right side down) <-> ENU_from_cam."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from hypothesis import given

from pivot_testbed.geometry import (
    ENU_FROM_NED,
    FRD_FROM_CAM,
    dji_angles_from_rotation,
    enu_from_cam_rotation,
    measured_world_from_cam,
)

from .strategies import SETTINGS, pitches, rolls, yaws

EAST, NORTH, UP = np.eye(3)


def _axes(yaw: float, pitch: float, roll: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Camera x (image right), y (image down), z (viewing direction) in ENU."""
    rotation = enu_from_cam_rotation(yaw, pitch, roll)[0]
    return rotation[:, 0], rotation[:, 1], rotation[:, 2]


def _elementary(yaw: float, pitch: float, roll: float) -> np.ndarray:
    """Rz(yaw) Ry(pitch) Rx(roll) written out by hand (NED_from_FRD), independent of scipy."""
    y, p, r = (math.radians(a) for a in (yaw, pitch, roll))
    rz = np.array([[math.cos(y), -math.sin(y), 0], [math.sin(y), math.cos(y), 0], [0, 0, 1]])
    ry = np.array([[math.cos(p), 0, math.sin(p)], [0, 1, 0], [-math.sin(p), 0, math.cos(p)]])
    rx = np.array([[1, 0, 0], [0, math.cos(r), -math.sin(r)], [0, math.sin(r), math.cos(r)]])
    return rz @ ry @ rx


def test_nadir_looks_down_with_image_top_north() -> None:
    x, y, z = _axes(0.0, -90.0, 0.0)
    np.testing.assert_allclose(z, -UP, atol=1e-12)
    np.testing.assert_allclose(-y, NORTH, atol=1e-12)  # image top
    np.testing.assert_allclose(x, EAST, atol=1e-12)


def test_yaw_90_looks_east_with_image_right_south() -> None:
    x, y, z = _axes(90.0, 0.0, 0.0)
    np.testing.assert_allclose(z, EAST, atol=1e-12)
    np.testing.assert_allclose(x, -NORTH, atol=1e-12)
    np.testing.assert_allclose(y, -UP, atol=1e-12)


def test_level_yaw_0_looks_north_with_image_right_east() -> None:
    x, y, z = _axes(0.0, 0.0, 0.0)
    np.testing.assert_allclose(z, NORTH, atol=1e-12)
    np.testing.assert_allclose(x, EAST, atol=1e-12)
    np.testing.assert_allclose(y, -UP, atol=1e-12)


def test_yaw_is_clockwise_from_north() -> None:
    _, _, z = _axes(30.0, 0.0, 0.0)
    np.testing.assert_allclose(z, [math.sin(math.radians(30.0)), math.cos(math.radians(30.0)), 0.0], atol=1e-12)


def test_positive_pitch_looks_up() -> None:
    _, y, z = _axes(0.0, 20.0, 0.0)
    assert z[2] == pytest.approx(math.sin(math.radians(20.0)))
    assert z[1] > 0.0
    assert y[1] > 0.0  # looking up, the image-down axis leans forward (north)


def test_positive_roll_puts_image_right_down() -> None:
    x, _, z = _axes(0.0, 0.0, 15.0)
    assert x[2] == pytest.approx(-math.sin(math.radians(15.0)))
    np.testing.assert_allclose(z, NORTH, atol=1e-12)  # roll keeps the viewing direction


def test_frd_from_cam_axes() -> None:
    np.testing.assert_array_equal(FRD_FROM_CAM @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])  # cam x = right
    np.testing.assert_array_equal(FRD_FROM_CAM @ [0.0, 1.0, 0.0], [0.0, 0.0, 1.0])  # cam y = down
    np.testing.assert_array_equal(FRD_FROM_CAM @ [0.0, 0.0, 1.0], [1.0, 0.0, 0.0])  # cam z = forward
    assert np.linalg.det(FRD_FROM_CAM) == pytest.approx(1.0)


@SETTINGS
@given(yaws, pitches, rolls)
def test_matches_hand_written_z_y_x_composition(yaw: float, pitch: float, roll: float) -> None:
    expected = ENU_FROM_NED @ _elementary(yaw, pitch, roll) @ FRD_FROM_CAM
    np.testing.assert_allclose(enu_from_cam_rotation(yaw, pitch, roll)[0], expected, atol=1e-12)


@SETTINGS
@given(yaws, pitches, rolls)
def test_angles_round_trip_away_from_gimbal_lock(yaw: float, pitch: float, roll: float) -> None:
    yaw_back, pitch_back, roll_back = dji_angles_from_rotation(enu_from_cam_rotation(yaw, pitch, roll))
    assert pitch_back[0] == pytest.approx(pitch, abs=1e-7)
    for back, angle in ((yaw_back[0], yaw), (roll_back[0], roll)):
        assert -180.0 <= back < 180.0
        assert (back - angle + 180.0) % 360.0 - 180.0 == pytest.approx(0.0, abs=1e-6)


def test_gimbal_lock_sets_roll_to_zero_without_warning() -> None:
    rotation = enu_from_cam_rotation(30.0, -90.0, 10.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        yaw, pitch, roll = dji_angles_from_rotation(rotation)
    # at nadir a roll is indistinguishable from a yaw: the heading goes to yaw
    np.testing.assert_allclose([yaw[0], pitch[0], roll[0]], [40.0, -90.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(enu_from_cam_rotation(yaw, pitch, roll), rotation, atol=1e-9)


def test_vectorized_and_broadcast() -> None:
    yaw = np.array([0.0, 90.0, -45.0])
    rotations = enu_from_cam_rotation(yaw, -30.0, 0.0)
    assert rotations.shape == (3, 3, 3)
    for i in range(3):
        np.testing.assert_allclose(rotations[i], enu_from_cam_rotation(yaw[i], -30.0, 0.0)[0])
    yaw_back, pitch_back, roll_back = dji_angles_from_rotation(rotations)
    np.testing.assert_allclose(yaw_back, yaw, atol=1e-9)
    np.testing.assert_allclose(pitch_back, -30.0, atol=1e-9)
    np.testing.assert_allclose(roll_back, 0.0, atol=1e-9)


def test_yaw_180_wraps_to_minus_180() -> None:
    yaw, _, _ = dji_angles_from_rotation(enu_from_cam_rotation(180.0, -45.0, 0.0)[0])
    assert yaw[0] == pytest.approx(-180.0)


def test_measured_world_from_cam() -> None:
    positions = np.array([[1.0, 2.0, 30.0], [4.0, 5.0, 60.0]])
    poses = measured_world_from_cam(positions, [0.0, 90.0], -90.0, 0.0)
    assert poses.shape == (2, 4, 4)
    np.testing.assert_array_equal(poses[:, :3, 3], positions)
    np.testing.assert_array_equal(poses[:, 3], [[0.0, 0.0, 0.0, 1.0]] * 2)
    np.testing.assert_allclose(poses[:, :3, :3], enu_from_cam_rotation([0.0, 90.0], -90.0, 0.0))
    # a point 10 m in front of a nadir camera at 30 m is on the ground below it
    np.testing.assert_allclose(poses[0] @ [0.0, 0.0, 10.0, 1.0], [1.0, 2.0, 20.0, 1.0], atol=1e-12)


def test_rejects_bad_inputs() -> None:
    with pytest.raises(ValueError, match="3 attitudes"):
        measured_world_from_cam(np.zeros((2, 3)), [0.0, 1.0, 2.0], 0.0, 0.0)
    with pytest.raises(ValueError, match="non-finite"):
        enu_from_cam_rotation(float("nan"), 0.0, 0.0)
    with pytest.raises(ValueError, match="3, 3"):
        dji_angles_from_rotation(np.eye(4))
