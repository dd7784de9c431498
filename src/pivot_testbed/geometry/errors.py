"""Pose errors between two sets of camera poses (e.g. measured against optimized), vectorized over frames.

Both inputs are `world_from_cam` matrices in the same ENU world (metres) with OpenCV camera axes.
Translation errors are of the camera centres; the rotation error is the geodesic angle; yaw, pitch and
roll differences are in DJI angle terms (see `pivot_testbed.geometry.dji`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pivot_testbed.geometry.dji import dji_angles_from_rotation
from pivot_testbed.geometry.rotations import geodesic_angle_deg, wrap_deg

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class PoseErrorArrays:
    """Per-frame errors of compared poses against reference poses; each field is an (N,) array.

    Signed differences are compared minus reference.
    """

    translation_m: FloatArray
    """Distance between the camera centres, metres (>= 0)."""
    horizontal_m: FloatArray
    """Distance between the camera centres in the east-north plane, metres (>= 0)."""
    vertical_m: FloatArray
    """Signed up difference of the camera centres, compared minus reference, metres."""
    rotation_deg: FloatArray
    """Geodesic angle between the world-from-camera rotations, degrees in [0, 180]."""
    yaw_deg: FloatArray
    """DJI yaw difference, compared minus reference, degrees wrapped to [-180, 180)."""
    pitch_deg: FloatArray
    """DJI pitch difference, compared minus reference, degrees wrapped to [-180, 180)."""
    roll_deg: FloatArray
    """DJI roll difference, compared minus reference, degrees wrapped to [-180, 180)."""


def _pose_batch(name: str, poses: NDArray[np.floating[Any]]) -> FloatArray:
    array = np.asarray(poses, dtype=np.float64)
    if array.shape[-2:] != (4, 4) or array.ndim not in (2, 3):
        raise ValueError(f"{name} must have shape (N, 4, 4) or (4, 4), got {array.shape}")
    return array.reshape(-1, 4, 4)


def pose_errors(
    world_from_cam_compared: NDArray[np.floating[Any]], world_from_cam_reference: NDArray[np.floating[Any]]
) -> PoseErrorArrays:
    """Errors of `world_from_cam_compared` against `world_from_cam_reference`, frame by frame.

    Args:
        world_from_cam_compared: (N, 4, 4) or (4, 4) camera-to-world poses (ENU, metres; OpenCV axes).
        world_from_cam_reference: the reference poses, same shape and frames.

    Returns:
        `PoseErrorArrays` of (N,) arrays. Yaw and roll differences are ill-conditioned near nadir
        (see `dji_angles_from_rotation`); `rotation_deg` is not.
    """
    compared = _pose_batch("world_from_cam_compared", world_from_cam_compared)
    reference = _pose_batch("world_from_cam_reference", world_from_cam_reference)
    if compared.shape != reference.shape:
        raise ValueError(f"compared poses {compared.shape} and reference poses {reference.shape} differ in shape")
    offset = compared[:, :3, 3] - reference[:, :3, 3]
    yaw_c, pitch_c, roll_c = dji_angles_from_rotation(compared[:, :3, :3])
    yaw_r, pitch_r, roll_r = dji_angles_from_rotation(reference[:, :3, :3])
    return PoseErrorArrays(
        translation_m=np.linalg.norm(offset, axis=-1),
        horizontal_m=np.linalg.norm(offset[:, :2], axis=-1),
        vertical_m=offset[:, 2].copy(),
        rotation_deg=geodesic_angle_deg(compared[:, :3, :3], reference[:, :3, :3]),
        yaw_deg=wrap_deg(yaw_c - yaw_r),
        pitch_deg=wrap_deg(pitch_c - pitch_r),
        roll_deg=wrap_deg(roll_c - roll_r),
    )


class Summary(NamedTuple):
    """Mean, median and root-mean-square of a set of errors (in the errors' unit)."""

    mean: float
    median: float
    rmse: float


def summarize(values: ArrayLike) -> Summary:
    """Mean, median and RMSE of error values (any shape, flattened); ValueError if empty or non-finite.

    For signed errors the mean keeps the sign (a bias) while the RMSE does not.
    """
    array = np.asarray(values, dtype=np.float64).ravel()
    if array.size == 0:
        raise ValueError("cannot summarize an empty set of errors")
    if not np.all(np.isfinite(array)):
        raise ValueError("errors contain a non-finite value (NaN or infinity)")
    return Summary(
        mean=float(np.mean(array)),
        median=float(np.median(array)),
        rmse=float(np.sqrt(np.mean(np.square(array)))),
    )
