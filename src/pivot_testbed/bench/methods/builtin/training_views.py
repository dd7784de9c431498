"""The training frames of a COLMAP-format export, as the built-in method sees them.

`sparse/0/` holds one camera per trajectory and one image per training frame, with the pose
(`cam_from_world`, export world, OpenCV axes) and the intrinsics exactly as the condition chose them. The
COLMAP model does not say where its intrinsics came from; `manifest.json` does (`condition.intrinsics`),
and that label is carried along so the records stay truthful.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pycolmap
from numpy.typing import NDArray
from PIL import Image

from pivot_testbed.export.layout import COLMAP_MODEL, IMAGES, MANIFEST
from pivot_testbed.geometry.frames import invert_pose
from pivot_testbed.jsonio import read_json
from pivot_testbed.scene.enums import IntrinsicsSource
from pivot_testbed.scene.model import Intrinsics


@dataclass(frozen=True)
class TrainingView:
    """A training image with the pose and intrinsics the condition gave it."""

    image_id: int
    """COLMAP image id in the export's model."""
    name: str
    """File name under the export's `images/`."""
    intrinsics: Intrinsics
    world_from_cam: NDArray[np.float64] = field(repr=False)
    """(4, 4), OpenCV camera axes, the export's world."""
    image: NDArray[np.uint8] = field(repr=False)
    """(H, W, 3) RGB, the captured pixels."""


def intrinsics_source(export_dir: Path) -> IntrinsicsSource:
    """The intrinsics source of every exported camera, from `manifest.json` (`condition.intrinsics`)."""
    path = export_dir / MANIFEST
    try:
        value = read_json(path)["condition"]["intrinsics"]
        return IntrinsicsSource(value)
    except FileNotFoundError:
        raise FileNotFoundError(f"{path}: export manifest not found") from None
    except (json.JSONDecodeError, KeyError, TypeError, ValueError) as error:
        raise ValueError(f"{path}: no valid condition.intrinsics ({error!r})") from None


def camera_intrinsics(camera: pycolmap.Camera, source: IntrinsicsSource) -> Intrinsics:
    """A COLMAP camera as an `Intrinsics` record (same model name, parameter order and size)."""
    return Intrinsics(
        model=camera.model.name,
        width=camera.width,
        height=camera.height,
        params=[float(p) for p in camera.params],
        source=source,
    )


def read_model(export_dir: Path) -> pycolmap.Reconstruction:
    folder = export_dir / COLMAP_MODEL
    if not folder.is_dir():
        raise FileNotFoundError(f"{folder}: COLMAP model not found (the built-in method reads a COLMAP export)")
    return pycolmap.Reconstruction(str(folder))


def read_training_views(export_dir: Path, model: pycolmap.Reconstruction) -> list[TrainingView]:
    """Every image of `model` (read from `export_dir`) with its pixels, in image-id order.

    Raises ValueError when an image file is missing or its size is not its camera's.
    """
    source = intrinsics_source(export_dir)
    intrinsics = {camera_id: camera_intrinsics(camera, source) for camera_id, camera in model.cameras.items()}
    views = []
    for image_id in sorted(model.images):
        image = model.images[image_id]
        path = export_dir / IMAGES / image.name
        if not path.is_file():
            raise ValueError(f"{path}: training image of the COLMAP model not found")
        with Image.open(path) as opened:
            pixels = np.asarray(opened.convert("RGB"))
        camera = intrinsics[image.camera_id]
        if pixels.shape[:2] != (camera.height, camera.width):
            raise ValueError(
                f"{path}: image is {pixels.shape[1]}x{pixels.shape[0]}, its camera {camera.width}x{camera.height}"
            )
        cam_from_world = np.eye(4)
        cam_from_world[:3, :4] = image.cam_from_world().matrix()
        views.append(TrainingView(image_id, image.name, camera, invert_pose(cam_from_world), pixels))
    return views
