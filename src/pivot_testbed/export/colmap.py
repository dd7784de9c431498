"""The COLMAP writer: a binary model in `sparse/0/` for gsplat, the original 3DGS code and other readers.

The model holds the training frames only (evaluation cameras are in `eval_cameras.json`): one camera per
trajectory (its intrinsics under the condition, COLMAP model and parameters unchanged), one image per
training frame with `cam_from_world` = inverse of the exported `world_from_cam` (OpenCV axes, normalized
world), and the scene's sparse points as `points3D` without tracks (pycolmap writes and reads points with
an empty track; their error is -1). pycolmap 4 also writes `rigs.bin` and `frames.bin` (one trivial rig
per camera, one frame per image); `cameras.bin`, `images.bin` and `points3D.bin` keep the classic layout
that older readers parse. Readers that need undistorted PINHOLE cameras (the original 3DGS code) must
undistort first (e.g. `colmap image_undistorter`).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path, PurePosixPath

import numpy as np
import pycolmap

from pivot_testbed.export.layout import ExportedFrame, ExportPoints
from pivot_testbed.export.split import FrameSplit
from pivot_testbed.geometry.frames import invert_pose


def write_colmap_model(folder: Path, frames: Sequence[ExportedFrame], points: ExportPoints | None) -> dict[str, int]:
    """Write the training frames of `frames` (and `points`) as a binary model in `folder`.

    Image names are the file names under the export's `images/`. Returns the counts written.
    """
    reconstruction = pycolmap.Reconstruction()
    camera_ids: dict[str, int] = {}
    image_id = 0
    for frame in frames:
        if frame.split is not FrameSplit.TRAIN:
            continue
        if frame.trajectory not in camera_ids:
            intrinsics = frame.image_intrinsics
            camera_ids[frame.trajectory] = len(camera_ids) + 1
            camera = pycolmap.Camera(
                camera_id=camera_ids[frame.trajectory],
                model=intrinsics.model.value,
                width=intrinsics.width,
                height=intrinsics.height,
                params=list(intrinsics.params),
            )
            reconstruction.add_camera_with_trivial_rig(camera)
        image_id += 1
        cam_from_world = invert_pose(frame.export_from_cam)[:3, :4]
        name = PurePosixPath(frame.image).name
        image = pycolmap.Image(name=name, camera_id=camera_ids[frame.trajectory], image_id=image_id)
        reconstruction.add_image_with_trivial_frame(image, pycolmap.Rigid3d(cam_from_world))
    if points is not None:
        for xyz, color in zip(points.xyz, points.colors_rgb, strict=True):
            reconstruction.add_point3D(np.asarray(xyz, np.float64), pycolmap.Track(), np.asarray(color, np.uint8))
    folder.mkdir(parents=True, exist_ok=True)
    reconstruction.write_binary(str(folder))
    return {"cameras": len(camera_ids), "images": image_id, "points3D": 0 if points is None else len(points)}
