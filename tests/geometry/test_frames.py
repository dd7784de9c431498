"""Frame conventions: OpenCV/OpenGL camera axes, ENU/NED worlds, pose inversion."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given

from pivot_testbed.geometry import (
    ENU_FROM_NED,
    OPENGL_FROM_OPENCV_CAM,
    enu_from_cam_rotation,
    enu_from_ned_pose,
    invert_pose,
    look_at,
    make_pose,
    ned_from_enu_pose,
    opencv_from_opengl_pose,
    opengl_from_opencv_pose,
)

from .strategies import SETTINGS, pose_batches, poses, vectors


@SETTINGS
@given(pose_batches)
def test_opencv_opengl_round_trip(world_from_cam: np.ndarray) -> None:
    np.testing.assert_allclose(opencv_from_opengl_pose(opengl_from_opencv_pose(world_from_cam)), world_from_cam)


@SETTINGS
@given(poses)
def test_opengl_pose_keeps_centre_and_flips_y_and_z(world_from_cam: np.ndarray) -> None:
    gl = opengl_from_opencv_pose(world_from_cam)
    np.testing.assert_array_equal(gl[:3, 3], world_from_cam[:3, 3])
    np.testing.assert_allclose(gl[:3, 0], world_from_cam[:3, 0])
    np.testing.assert_allclose(gl[:3, 1], -world_from_cam[:3, 1])
    np.testing.assert_allclose(gl[:3, 2], -world_from_cam[:3, 2])


def test_nerfstudio_convention_camera_looking_along_world_z() -> None:
    # An OpenCV camera looking along +z world (identity rotation) becomes an OpenGL camera whose -z axis
    # (its viewing direction in nerfstudio) points to +z world, with +y (image up) along -y world.
    gl = opengl_from_opencv_pose(np.eye(4))
    np.testing.assert_allclose(-gl[:3, 2], [0.0, 0.0, 1.0])
    np.testing.assert_allclose(gl[:3, 1], [0.0, -1.0, 0.0])
    np.testing.assert_allclose(gl[:3, 0], [1.0, 0.0, 0.0])


def test_axis_flips_are_their_own_inverse() -> None:
    np.testing.assert_array_equal(OPENGL_FROM_OPENCV_CAM @ OPENGL_FROM_OPENCV_CAM, np.eye(3))
    np.testing.assert_array_equal(ENU_FROM_NED @ ENU_FROM_NED, np.eye(3))
    assert np.linalg.det(ENU_FROM_NED) == pytest.approx(1.0)


def test_north_east_down_vectors_in_enu() -> None:
    np.testing.assert_array_equal(ENU_FROM_NED @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])  # north
    np.testing.assert_array_equal(ENU_FROM_NED @ [0.0, 1.0, 0.0], [1.0, 0.0, 0.0])  # east
    np.testing.assert_array_equal(ENU_FROM_NED @ [0.0, 0.0, 1.0], [0.0, 0.0, -1.0])  # down


def test_ned_pose_fixed_case() -> None:
    # A camera 10 m north and 5 m down (i.e. 5 m below the origin) in NED, looking along NED x (north).
    ned_from_cam = make_pose(np.eye(3), np.array([10.0, 0.0, 5.0]))
    enu = enu_from_ned_pose(ned_from_cam)
    np.testing.assert_array_equal(enu[:3, 3], [0.0, 10.0, -5.0])
    np.testing.assert_array_equal(enu[:3, 0], [0.0, 1.0, 0.0])


@SETTINGS
@given(pose_batches)
def test_enu_ned_round_trip(world_from_cam: np.ndarray) -> None:
    np.testing.assert_allclose(ned_from_enu_pose(enu_from_ned_pose(world_from_cam)), world_from_cam)


@SETTINGS
@given(pose_batches)
def test_invert_pose(world_from_cam: np.ndarray) -> None:
    inverse = invert_pose(world_from_cam)
    np.testing.assert_allclose(invert_pose(inverse), world_from_cam, atol=1e-9)
    identity = np.broadcast_to(np.eye(4), world_from_cam.shape)
    np.testing.assert_allclose(world_from_cam @ inverse, identity, atol=1e-9)
    np.testing.assert_allclose(inverse @ world_from_cam, identity, atol=1e-9)


def test_invert_pose_maps_world_centre_to_camera_origin() -> None:
    world_from_cam = make_pose(np.eye(3), np.array([1.0, 2.0, 3.0]))
    cam_from_world = invert_pose(world_from_cam)
    np.testing.assert_allclose(cam_from_world @ [1.0, 2.0, 3.0, 1.0], [0.0, 0.0, 0.0, 1.0])


def test_make_pose_broadcasts() -> None:
    out = make_pose(np.eye(3), np.arange(6.0).reshape(2, 3))
    assert out.shape == (2, 4, 4)
    np.testing.assert_array_equal(out[:, 3], [[0.0, 0.0, 0.0, 1.0]] * 2)


def test_rejects_non_pose_shapes() -> None:
    with pytest.raises(ValueError, match="4, 4"):
        invert_pose(np.eye(3))


def test_look_at_nadir_matches_dji_nadir() -> None:
    # straight down, image top to the north: the same as DJI yaw 0, pitch -90, roll 0
    pose = look_at([5.0, 6.0, 50.0], [5.0, 6.0, 0.0])
    np.testing.assert_allclose(pose[:3, :3], enu_from_cam_rotation(0.0, -90.0, 0.0)[0], atol=1e-12)
    np.testing.assert_array_equal(pose[:3, 3], [5.0, 6.0, 50.0])


def test_look_at_level_north_matches_dji_level_north() -> None:
    pose = look_at([0.0, 0.0, 10.0], [0.0, 100.0, 10.0])
    np.testing.assert_allclose(pose[:3, :3], enu_from_cam_rotation(0.0, 0.0, 0.0)[0], atol=1e-12)


@SETTINGS
@given(vectors, vectors)
def test_look_at_points_the_camera_at_the_target(eye: np.ndarray, target: np.ndarray) -> None:
    assume(np.linalg.norm(target - eye) > 1e-3)
    pose = look_at(eye, target)
    rotation = pose[:3, :3]
    np.testing.assert_allclose(rotation.T @ rotation, np.eye(3), atol=1e-9)
    assert np.linalg.det(rotation) == pytest.approx(1.0)
    direction = (target - eye) / np.linalg.norm(target - eye)
    np.testing.assert_allclose(rotation[:, 2], direction, atol=1e-9)
    assert rotation[2, 0] == pytest.approx(0.0, abs=1e-9)  # image right stays level (no roll)
    cam_target = invert_pose(pose) @ np.append(target, 1.0)
    assert cam_target[2] > 0.0


def test_look_at_rejects_coincident_eye_and_target() -> None:
    with pytest.raises(ValueError, match="coincide"):
        look_at([1.0, 2.0, 3.0], [1.0, 2.0, 3.0])
