"""Pose errors between two sets of camera poses (e.g. measured against optimized), vectorized over frames.

Both inputs are `world_from_cam` matrices in the same ENU world (metres) with OpenCV camera axes.
Translation errors are of the camera centres; the rotation error is the geodesic angle; yaw, pitch and
roll differences are in DJI angle terms (see `pivot_testbed.geometry.dji`).

Yaw and roll are singular at nadir (pitch -90 deg, where most surveys fly): a camera 1 deg off can differ by
170 deg in yaw and -170 deg in roll. Two errors split the geodesic angle in a way that holds there:

- **tilt**: the angle between the two optical axes (camera +z), in [0, 180]; what the gimbal's pitch and
  roll errors do to where the camera looks.
- **heading**: the signed angle about the world's up axis between the two cameras' heading directions on
  the ground, compared minus reference, clockwise from above positive (as a yaw), wrapped to [-180, 180).
  A camera's heading direction is the ground projection of its forward-up bisector ``z - y`` (optical
  axis plus image-up, OpenCV axes): at nadir that is the image-up direction, at the horizon the viewing
  direction, and in between both agree for an unrolled camera, so the heading never jumps with pitch. It
  is undefined only for a camera whose bisector points straight up or down (looking 45 deg above the
  horizon with 180 deg of roll, and the like): NaN there.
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
    tilt_deg: FloatArray
    """Angle between the optical axes, degrees in [0, 180] (well defined at nadir)."""
    heading_deg: FloatArray
    """Heading difference about the vertical, compared minus reference, clockwise from above, degrees wrapped
    to [-180, 180); NaN where a heading is undefined (module docstring)."""


POSE_ERROR_FIELDS = (
    "translation_m",
    "horizontal_m",
    "vertical_m",
    "rotation_deg",
    "tilt_deg",
    "heading_deg",
    "yaw_deg",
    "pitch_deg",
    "roll_deg",
)
"""The fields of `PoseErrorArrays` in the order they are reported (`pivot info`, the viewer)."""


def _pose_batch(name: str, poses: NDArray[np.floating[Any]]) -> FloatArray:
    array = np.asarray(poses, dtype=np.float64)
    if array.shape[-2:] != (4, 4) or array.ndim not in (2, 3):
        raise ValueError(f"{name} must have shape (N, 4, 4) or (4, 4), got {array.shape}")
    return array.reshape(-1, 4, 4)


_HEADING_MIN_HORIZONTAL = 1e-6
"""Shortest ground projection of the forward-up bisector (of length sqrt(2)) that still defines a heading."""


def optical_axis_angle_deg(world_from_cam_compared: FloatArray, world_from_cam_reference: FloatArray) -> FloatArray:
    """Angle between the optical axes of (N, 3, 3) camera-to-world rotations (OpenCV axes), degrees."""
    axis_c, axis_r = world_from_cam_compared[:, :, 2], world_from_cam_reference[:, :, 2]
    cosine = np.clip(np.sum(axis_c * axis_r, axis=-1), -1.0, 1.0)
    return np.asarray(np.degrees(np.arccos(cosine)), dtype=np.float64)


def heading_azimuth_deg(world_from_cam: FloatArray) -> FloatArray:
    """Heading of (N, 3, 3) ENU camera-to-world rotations: azimuth of the ground projection of ``z - y``.

    Degrees clockwise from north (east = 90), as a DJI yaw; NaN where the projection vanishes.
    """
    bisector = world_from_cam[:, :, 2] - world_from_cam[:, :, 1]
    east, north = bisector[:, 0], bisector[:, 1]
    azimuth = np.degrees(np.arctan2(east, north))
    return np.where(np.hypot(east, north) > _HEADING_MIN_HORIZONTAL, azimuth, np.nan)


def pose_errors(
    world_from_cam_compared: NDArray[np.floating[Any]], world_from_cam_reference: NDArray[np.floating[Any]]
) -> PoseErrorArrays:
    """Errors of `world_from_cam_compared` against `world_from_cam_reference`, frame by frame.

    Args:
        world_from_cam_compared: (N, 4, 4) or (4, 4) camera-to-world poses (ENU, metres; OpenCV axes).
        world_from_cam_reference: the reference poses, same shape and frames.

    Returns:
        `PoseErrorArrays` of (N,) arrays. Yaw and roll differences are ill-conditioned near nadir
        (see `dji_angles_from_rotation`); `rotation_deg`, `tilt_deg` and `heading_deg` are not.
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
        tilt_deg=optical_axis_angle_deg(compared[:, :3, :3], reference[:, :3, :3]),
        heading_deg=wrap_deg(heading_azimuth_deg(compared[:, :3, :3]) - heading_azimuth_deg(reference[:, :3, :3])),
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
