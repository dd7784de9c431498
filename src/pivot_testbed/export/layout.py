"""The exported frame record shared by the writers, and where its files go in the export folder.

Images go flat into `images/` as `<trajectory>__<index><suffix>` (nerfstudio finds the downscaled copies
in `images_<n>/` by file name alone, so names must be unique without their folder). An image undistorted
for the method is a separate file, `<trajectory>__<index>_undistorted<suffix>`, so it can never be taken
for the captured image.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import PurePosixPath

import numpy as np
from numpy.typing import NDArray

from pivot_testbed.export.split import FrameSplit
from pivot_testbed.scene.enums import PoseSource
from pivot_testbed.scene.model import Frame, Intrinsics

IMAGES = "images"
MANIFEST = "manifest.json"
EVAL_CAMERAS = "eval_cameras.json"
TRANSFORMS = "transforms.json"
SPARSE_PLY = "sparse_pc.ply"
COLMAP_MODEL = "sparse/0"


def image_name(frame: Frame, undistorted: bool = False) -> str:
    """`<trajectory>__<index>[_undistorted]<suffix>`: unique, since a frame index is digits only."""
    index = frame.id.rsplit("/", 1)[1]
    marker = "_undistorted" if undistorted else ""
    return f"{frame.trajectory_name}__{index}{marker}{PurePosixPath(frame.image).suffix.lower()}"


def downscaled_path(image: str, factor: int) -> str:
    """Where the copy of `image` (a path in the export) reduced by `factor` goes: `images_<factor>/<name>`."""
    return f"{IMAGES}_{factor}/{PurePosixPath(image).name}"


@dataclass(frozen=True)
class ExportedFrame:
    """A frame as written: its split, image path, pose in the export's world and intrinsics."""

    id: str
    trajectory: str
    split: FrameSplit
    image: str
    """The image the method reads, inside the export folder (POSIX), e.g. `images/orbit_inward_low__0003.jpg`."""
    captured_image: str | None
    """The captured image inside the export folder: `image` itself unless that is undistorted; None for an
    undistorted training frame (its capture is not needed)."""
    source_image: str
    """Path of the captured image inside the scene folder."""
    export_from_cam: NDArray[np.float64] = field(compare=False)
    """The chosen pose in the export's normalized world (camera-to-world, OpenCV camera axes); the
    normalization's `pose_from_export` gives it back in the scene's ENU world."""
    translation_source: PoseSource
    rotation_source: PoseSource
    fell_back: bool
    intrinsics: Intrinsics
    """The condition's intrinsics of the captured image."""
    image_intrinsics: Intrinsics
    """Intrinsics of the image at `image`: `intrinsics`, or the PINHOLE camera it was undistorted to."""
    undistorted: bool
    """Whether `image` is an undistorted copy (`--mixed-models undistort`)."""


@dataclass(frozen=True)
class ExportPoints:
    """The scene's sparse points in the export's normalized world, with 8-bit colours."""

    xyz: NDArray[np.float64] = field(compare=False)
    """(N, 3) export coordinates."""
    colors_rgb: NDArray[np.uint8] = field(compare=False)
    """(N, 3)."""

    def __len__(self) -> int:
        return len(self.xyz)
