"""Pure geometry, below the scene model: frames, rotations, geodesy, DJI attitude, pose errors, alignment,
COLMAP camera models (`project`, `unproject`, `pixel_rays` take any `CameraIntrinsics`).

Conventions (README): poses are `world_from_cam` 4x4 matrices in a local East-North-Up world
(metres) with OpenCV camera axes (x right, y down, z forward); radians inside, degrees where a name
says `_deg`.
"""

from pivot_testbed.geometry.alignment import DEGENERATE_RTOL, Similarity, umeyama
from pivot_testbed.geometry.arrays import aabb_diagonal_m, finite_1d
from pivot_testbed.geometry.camera import (
    UNDISTORT_TOLERANCE,
    distort_normalized,
    pixel_rays,
    project,
    scaled_intrinsics,
    undistort_normalized,
    unproject,
)
from pivot_testbed.geometry.camera_alignment import align_centres, residual_rms_m
from pivot_testbed.geometry.camera_models import (
    PIXEL_CENTRE_OFFSET,
    CameraIntrinsics,
    CameraModel,
    PixelCamera,
    focal_and_centre,
)
from pivot_testbed.geometry.dji import (
    FRD_FROM_CAM,
    dji_angles_from_rotation,
    enu_from_cam_rotation,
    measured_world_from_cam,
)
from pivot_testbed.geometry.errors import (
    POSE_ERROR_FIELDS,
    PoseErrorArrays,
    Summary,
    heading_azimuth_deg,
    optical_axis_angle_deg,
    pose_errors,
    summarize,
)
from pivot_testbed.geometry.frames import (
    ENU_FROM_NED,
    OPENGL_FROM_OPENCV_CAM,
    enu_from_ned_pose,
    invert_pose,
    look_at,
    make_pose,
    ned_from_enu_pose,
    opencv_from_opengl_pose,
    opengl_from_opencv_pose,
)
from pivot_testbed.geometry.geodesy import (
    EnuOrigin,
    enu_from_geodetic,
    enu_rotation,
    geodetic_from_enu,
    reexpress_poses,
)
from pivot_testbed.geometry.rotations import geodesic_angle_deg, geodesic_angle_rad, wrap_deg

__all__ = [
    "DEGENERATE_RTOL",
    "ENU_FROM_NED",
    "FRD_FROM_CAM",
    "OPENGL_FROM_OPENCV_CAM",
    "PIXEL_CENTRE_OFFSET",
    "POSE_ERROR_FIELDS",
    "UNDISTORT_TOLERANCE",
    "CameraIntrinsics",
    "CameraModel",
    "EnuOrigin",
    "PixelCamera",
    "PoseErrorArrays",
    "Similarity",
    "Summary",
    "aabb_diagonal_m",
    "align_centres",
    "distort_normalized",
    "dji_angles_from_rotation",
    "enu_from_cam_rotation",
    "enu_from_geodetic",
    "enu_from_ned_pose",
    "enu_rotation",
    "finite_1d",
    "focal_and_centre",
    "geodesic_angle_deg",
    "geodesic_angle_rad",
    "geodetic_from_enu",
    "heading_azimuth_deg",
    "invert_pose",
    "look_at",
    "make_pose",
    "measured_world_from_cam",
    "ned_from_enu_pose",
    "opencv_from_opengl_pose",
    "opengl_from_opencv_pose",
    "optical_axis_angle_deg",
    "pixel_rays",
    "pose_errors",
    "project",
    "reexpress_poses",
    "residual_rms_m",
    "scaled_intrinsics",
    "summarize",
    "umeyama",
    "undistort_normalized",
    "unproject",
    "wrap_deg",
]
