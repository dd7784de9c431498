"""Frame conventions: OpenCV vs OpenGL camera axes, ENU vs NED worlds, pose inversion.

Inside the package every pose is `world_from_cam` (camera-to-world, 4x4) with OpenCV camera axes
(x right, y down, z forward) in an East-North-Up world. OpenGL / nerfstudio camera axes (x right,
y up, z backward) appear only in exporters; NED worlds only when importing PIVOT v1 or DJI data.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

OPENGL_FROM_OPENCV_CAM: FloatArray = np.diag([1.0, -1.0, -1.0])
"""Rotation taking OpenCV camera coordinates to OpenGL ones (flip y and z); it is its own inverse."""

ENU_FROM_NED: FloatArray = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
"""Rotation taking NED vectors to ENU vectors (swap north/east, negate down); its own inverse."""


def _as_poses(poses: NDArray[np.floating[Any]]) -> FloatArray:
    array = np.asarray(poses, dtype=np.float64)
    if array.shape[-2:] != (4, 4):
        raise ValueError(f"expected pose matrices of shape (..., 4, 4), got {array.shape}")
    return array


def make_pose(rotation: ArrayLike, translation: ArrayLike) -> FloatArray:
    """Assemble (..., 4, 4) rigid transforms from (..., 3, 3) rotations and (..., 3) translations."""
    rotation = np.asarray(rotation, dtype=np.float64)
    translation = np.asarray(translation, dtype=np.float64)
    shape = np.broadcast_shapes(rotation.shape[:-2], translation.shape[:-1])
    out = np.zeros((*shape, 4, 4))
    out[..., :3, :3] = rotation
    out[..., :3, 3] = translation
    out[..., 3, 3] = 1.0
    return out


def invert_pose(pose: NDArray[np.floating[Any]]) -> FloatArray:
    """Invert rigid (..., 4, 4) transforms exactly (R^T, -R^T t); `cam_from_world` <-> `world_from_cam`."""
    pose = _as_poses(pose)
    rotation_t = np.swapaxes(pose[..., :3, :3], -1, -2)
    return make_pose(rotation_t, -np.einsum("...ij,...j->...i", rotation_t, pose[..., :3, 3]))


def opengl_from_opencv_pose(world_from_cam_cv: NDArray[np.floating[Any]]) -> FloatArray:
    """Re-express camera-to-world poses with OpenGL camera axes (nerfstudio's `transform_matrix`)."""
    out = _as_poses(world_from_cam_cv).copy()
    out[..., :3, :3] = out[..., :3, :3] @ OPENGL_FROM_OPENCV_CAM
    return out


def opencv_from_opengl_pose(world_from_cam_gl: NDArray[np.floating[Any]]) -> FloatArray:
    """Inverse of `opengl_from_opencv_pose` (the axis flip is its own inverse)."""
    return opengl_from_opencv_pose(world_from_cam_gl)


def enu_from_ned_pose(ned_from_cam: NDArray[np.floating[Any]]) -> FloatArray:
    """Re-express camera-to-world poses of an NED world in the ENU world with the same origin."""
    pose = _as_poses(ned_from_cam)
    return make_pose(ENU_FROM_NED @ pose[..., :3, :3], np.einsum("ij,...j->...i", ENU_FROM_NED, pose[..., :3, 3]))


def ned_from_enu_pose(enu_from_cam: NDArray[np.floating[Any]]) -> FloatArray:
    """Inverse of `enu_from_ned_pose`."""
    return enu_from_ned_pose(enu_from_cam)


def look_at(eye_m: ArrayLike, target_m: ArrayLike, up: ArrayLike | None = None) -> FloatArray:
    """`world_from_cam` (4, 4) of an OpenCV camera at `eye_m` looking at `target_m` with image-up towards `up`.

    `up` defaults to world +z (ENU up); when the view is (anti)parallel to `up`, world +y (north) is used,
    so a nadir camera has the top of its image towards north.
    """
    eye = np.asarray(eye_m, dtype=np.float64)
    forward = np.asarray(target_m, dtype=np.float64) - eye
    norm = np.linalg.norm(forward)
    if norm == 0:
        raise ValueError("look_at: eye and target coincide")
    forward /= norm
    up_vector = np.array([0.0, 0.0, 1.0]) if up is None else np.asarray(up, dtype=np.float64)
    if np.linalg.norm(np.cross(forward, up_vector)) < 1e-9:
        up_vector = np.array([0.0, 1.0, 0.0])
    right = np.cross(forward, up_vector)
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    return make_pose(np.stack([right, down, forward], axis=1), eye)
