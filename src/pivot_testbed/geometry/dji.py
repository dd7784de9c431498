"""DJI attitude (yaw, pitch, roll) <-> camera orientation in the ENU world with OpenCV camera axes.

DJI convention (DESIGN.md): angles in degrees; yaw clockwise from north (90 = east), pitch positive
up (-90 = nadir), roll positive right side down. They compose as intrinsic z-y'-x'' rotations of the
gimbal's forward-right-down (FRD) axes in the north-east-down (NED) world:

    NED_from_FRD = Rz(yaw) Ry(pitch) Rx(roll)      (scipy: from_euler("ZYX", [yaw, pitch, roll]))

The OpenCV camera (x right, y down, z forward) sits in the gimbal as cam x = FRD right,
cam y = FRD down, cam z = FRD forward, so

    ENU_from_cam = ENU_FROM_NED @ NED_from_FRD @ FRD_FROM_CAM.

At yaw 0, pitch -90, roll 0 the camera looks straight down with the image top to the north. Which
yaw is passed (gimbal or flight) is the caller's recorded choice; these functions take either.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

from pivot_testbed.geometry.arrays import finite_1d
from pivot_testbed.geometry.frames import ENU_FROM_NED, make_pose
from pivot_testbed.geometry.rotations import wrap_deg

FloatArray = NDArray[np.float64]

FRD_FROM_CAM: FloatArray = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
"""Rotation taking OpenCV camera coordinates to gimbal FRD coordinates (columns: cam x, y, z in FRD)."""

_EULER_SEQUENCE = "ZYX"
"""Intrinsic yaw-pitch-roll sequence of DJI attitude (scipy's upper case = intrinsic)."""


def enu_from_cam_rotation(yaw_deg: ArrayLike, pitch_deg: ArrayLike, roll_deg: ArrayLike) -> FloatArray:
    """World-from-camera rotations (ENU world, OpenCV camera axes) of DJI attitudes.

    Args:
        yaw_deg: yaw clockwise from north, degrees, scalar or (N,).
        pitch_deg: pitch, degrees, positive up, -90 = nadir, scalar or (N,).
        roll_deg: roll, degrees, positive right side down, scalar or (N,).

    Returns:
        (N, 3, 3) rotations `ENU_from_cam` (a scalar input gives N = 1; the inputs broadcast).
    """
    yaw, pitch, roll = np.broadcast_arrays(
        finite_1d("yaw_deg", yaw_deg), finite_1d("pitch_deg", pitch_deg), finite_1d("roll_deg", roll_deg)
    )
    ned_from_frd = Rotation.from_euler(_EULER_SEQUENCE, np.stack([yaw, pitch, roll], axis=-1), degrees=True)
    return ENU_FROM_NED @ ned_from_frd.as_matrix() @ FRD_FROM_CAM


def dji_angles_from_rotation(
    enu_from_cam: NDArray[np.floating[Any]],
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """DJI yaw, pitch, roll (degrees) of world-from-camera rotations (ENU world, OpenCV camera axes).

    The inverse of `enu_from_cam_rotation`: yaw and roll wrapped to [-180, 180), pitch in [-90, 90].
    At gimbal lock (pitch = +-90 to within scipy's tolerance) yaw and roll are not separable; roll is
    then set to 0 and yaw carries the whole heading (at pitch -90, yaw + roll). Near nadir the split
    between yaw and roll is ill-conditioned, so compare such orientations by geodesic angle.

    Args:
        enu_from_cam: (N, 3, 3) or (3, 3) proper rotations.

    Returns:
        Three (N,) arrays: yaw_deg, pitch_deg, roll_deg.
    """
    matrices = np.asarray(enu_from_cam, dtype=np.float64)
    if matrices.shape[-2:] != (3, 3) or matrices.ndim not in (2, 3):
        raise ValueError(f"expected rotations of shape (N, 3, 3) or (3, 3), got {matrices.shape}")
    ned_from_frd = ENU_FROM_NED.T @ matrices.reshape(-1, 3, 3) @ FRD_FROM_CAM.T
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Gimbal lock detected", category=UserWarning)
        angles = Rotation.from_matrix(ned_from_frd).as_euler(_EULER_SEQUENCE, degrees=True)
    return wrap_deg(angles[:, 0]), angles[:, 1].astype(np.float64), wrap_deg(angles[:, 2])


def measured_world_from_cam(
    position_enu_m: NDArray[np.floating[Any]], yaw_deg: ArrayLike, pitch_deg: ArrayLike, roll_deg: ArrayLike
) -> FloatArray:
    """Camera-to-world poses (ENU world, metres; OpenCV camera axes) from positions and DJI attitudes.

    Args:
        position_enu_m: (N, 3) or (3,) camera centres in the ENU world, metres.
        yaw_deg, pitch_deg, roll_deg: DJI attitude in degrees, scalar or (N,) (see `enu_from_cam_rotation`).

    Returns:
        (N, 4, 4) `world_from_cam` matrices.
    """
    positions = np.atleast_2d(np.asarray(position_enu_m, dtype=np.float64))
    if positions.ndim != 2 or positions.shape[1] != 3:
        raise ValueError(f"position_enu_m must have shape (N, 3) or (3,), got {np.shape(position_enu_m)}")
    rotations = enu_from_cam_rotation(yaw_deg, pitch_deg, roll_deg)
    if len(rotations) != len(positions) and 1 not in (len(rotations), len(positions)):
        raise ValueError(f"{len(positions)} positions but {len(rotations)} attitudes")
    return make_pose(rotations, positions)
