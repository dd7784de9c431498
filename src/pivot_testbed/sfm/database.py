"""The COLMAP database: one camera per trajectory, features, and measured positions as priors."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pycolmap
from numpy.typing import NDArray

from pivot_testbed.scene.model import Intrinsics
from pivot_testbed.sfm.colmap_log import quiet_colmap

EXTRACTOR_THREADS = 1
"""COLMAP's extractor numbers the images as its threads finish them, so with several threads the image ids,
and with them the mapper's choices, change from run to run (the features are the same). With one thread,
`sfm.matching.MATCHER_THREADS` and the mapper's `num_threads=1`, the same capture processes to the same
scene.json, byte for byte (the demo: extraction about 70 s against 38 s on two threads)."""


@dataclass(frozen=True)
class SfmCamera:
    """A camera to create: its key (the trajectory name) and the intrinsics that initialise it."""

    key: str
    intrinsics: Intrinsics


@dataclass(frozen=True)
class SfmImage:
    """An image to register: its path below the image root, its camera key and its position prior."""

    name: str
    camera_key: str
    prior_position_m: NDArray[np.float64] | None
    """Measured camera centre in the scene's ENU world (metres), or None for no prior."""
    prior_covariance_m2: NDArray[np.float64] | None = None


def colmap_camera(intrinsics: Intrinsics) -> pycolmap.Camera:
    """A COLMAP camera initialised from known intrinsics.

    `has_prior_focal_length` tells COLMAP the focal length is known, so geometric verification estimates
    calibrated (essential-matrix) geometry on undistorted keypoints; without it COLMAP fits uncalibrated
    fundamental matrices to the distorted keypoints, which fails on fisheye images.
    """
    camera = pycolmap.Camera(
        model=intrinsics.model.value,
        width=intrinsics.width,
        height=intrinsics.height,
        params=list(intrinsics.params),
    )
    camera.has_prior_focal_length = True
    return camera


def build_database(
    database_path: Path,
    image_root: Path,
    cameras: Sequence[SfmCamera],
    images: Sequence[SfmImage],
    max_image_size: int = 1600,
    max_num_features: int = 8192,
) -> dict[str, int]:
    """Create the database: cameras, SIFT features per camera, and Cartesian position priors.

    Returns the COLMAP camera id of each camera key. An existing database file is replaced.
    """
    quiet_colmap()
    database_path.parent.mkdir(parents=True, exist_ok=True)
    database_path.unlink(missing_ok=True)
    keys = {c.key for c in cameras}
    for image in images:
        if image.camera_key not in keys:
            raise ValueError(f"image {image.name}: unknown camera {image.camera_key!r}")
    database = pycolmap.Database.open(str(database_path))
    try:
        camera_ids = {camera.key: database.write_camera(colmap_camera(camera.intrinsics)) for camera in cameras}
    finally:
        database.close()

    extraction = pycolmap.FeatureExtractionOptions()
    extraction.num_threads = EXTRACTOR_THREADS
    extraction.max_image_size = max_image_size
    extraction.sift.max_num_features = max_num_features
    for camera in cameras:
        names = [image.name for image in images if image.camera_key == camera.key]
        if not names:
            continue
        reader = pycolmap.ImageReaderOptions()
        reader.existing_camera_id = camera_ids[camera.key]
        pycolmap.extract_features(
            str(database_path),
            str(image_root),
            image_names=names,
            camera_mode=pycolmap.CameraMode.SINGLE,
            reader_options=reader,
            extraction_options=extraction,
            device=pycolmap.Device.cpu,
        )
    _write_priors(database_path, images)
    return camera_ids


def _write_priors(database_path: Path, images: Sequence[SfmImage]) -> None:
    database = pycolmap.Database.open(str(database_path))
    try:
        by_name = {image.name: image for image in database.read_all_images()}
        missing = [image.name for image in images if image.name not in by_name]
        if missing:
            raise ValueError(f"COLMAP could not read {len(missing)} image(s), e.g. {missing[0]}")
        database.clear_pose_priors()
        for image in images:
            if image.prior_position_m is None:
                continue
            prior = pycolmap.PosePrior(
                corr_data_id=by_name[image.name].data_id,
                position=np.asarray(image.prior_position_m, dtype=np.float64),
                coordinate_system=pycolmap.PosePriorCoordinateSystem.CARTESIAN,
            )
            if image.prior_covariance_m2 is not None:
                prior.position_covariance = np.asarray(image.prior_covariance_m2, dtype=np.float64)
            database.write_pose_prior(prior)
    finally:
        database.close()
