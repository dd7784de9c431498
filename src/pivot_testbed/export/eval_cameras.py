"""`eval_cameras.json`: the cameras every method renders and is scored on, whatever format it read.

Each evaluation frame (seen = held out of a training trajectory, unseen = from an evaluation trajectory)
is listed with its intrinsics (COLMAP model, params, width, height), its pose in the export's normalized
world both as `world_from_cam` (OpenCV camera axes) and as nerfstudio's `transform_matrix` (OpenGL axes),
and the ground-truth image: the captured image, the same pixels in every condition.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from pivot_testbed.export.images import downscaled_intrinsics
from pivot_testbed.export.layout import ExportedFrame, downscaled_path
from pivot_testbed.export.normalization import DEFINITION
from pivot_testbed.geometry.frames import opengl_from_opencv_pose
from pivot_testbed.scene.model import Intrinsics

SCHEMA_VERSION = 1
COMPARISON = (
    "Render every camera with its pose, at its intrinsics (the COLMAP model including its distortion) and its "
    "width x height, and compare the rendering pixel-to-pixel with the captured image at `image`. Ground-truth "
    "images are never undistorted or resampled per condition, so every condition is scored against the same "
    "pixels; a method that renders only pinhole images must apply the camera's distortion to its rendering "
    "before the comparison. `downscaled[n]` is the captured image reduced by n (n x n box average after "
    "cutting w mod n, h mod n pixels at the right and bottom) with fx, fy, cx, cy divided by n."
)
AXES = {
    "world": DEFINITION,
    "world_from_cam": "camera-to-world, OpenCV camera axes (x right, y down, z forward)",
    "transform_matrix": "camera-to-world, OpenGL camera axes (x right, y up, z back): nerfstudio's transform_matrix",
}


def intrinsics_record(intrinsics: Intrinsics) -> dict[str, Any]:
    return {
        "model": intrinsics.model.value,
        "params": list(intrinsics.params),
        "width": intrinsics.width,
        "height": intrinsics.height,
        "source": intrinsics.source.value,
    }


def eval_cameras_document(
    frames: Sequence[ExportedFrame], downscales: Sequence[int], header: dict[str, Any]
) -> dict[str, Any]:
    """The document for the evaluation frames among `frames`; `header` adds the scene and condition."""
    cameras = []
    for frame in frames:
        if not frame.split.is_eval:
            continue
        assert frame.captured_image is not None  # evaluation frames always keep their capture
        cameras.append(
            {
                "id": frame.id,
                "trajectory": frame.trajectory,
                "role": frame.split.value,
                "image": frame.captured_image,
                "intrinsics": intrinsics_record(frame.intrinsics),
                "world_from_cam": frame.export_from_cam.tolist(),
                "transform_matrix": opengl_from_opencv_pose(frame.export_from_cam).tolist(),
                "pose_sources": {
                    "translation": frame.translation_source.value,
                    "rotation": frame.rotation_source.value,
                },
                "fell_back": frame.fell_back,
                "downscaled": {
                    str(n): {
                        "image": downscaled_path(frame.captured_image, n),
                        **intrinsics_record(downscaled_intrinsics(frame.intrinsics, n)),
                    }
                    for n in downscales
                },
            }
        )
    return {"schema_version": SCHEMA_VERSION, **header, "axes": AXES, "comparison": COMPARISON, "cameras": cameras}
