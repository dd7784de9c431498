"""The COLMAP database toolkit: SIFT features, Cartesian position priors, and a database made from scene cameras
(`build_database`, for `pivot process`) or from a COLMAP model (`database_from_model`, for the built-in method's
triangulation at fixed poses). Both callers extract with `FeatureOptions` and write priors with
`write_position_priors`, so an option has one name and one meaning.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pycolmap
from numpy.typing import NDArray

from pivot_testbed.scene.model import Intrinsics
from pivot_testbed.sfm.colmap_log import quiet_colmap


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


@dataclass(frozen=True)
class FeatureOptions:
    """COLMAP's SIFT extraction settings; None leaves pycolmap's default, so each caller states only what it
    changes (`pivot process`: `max_image_size`; the built-in method: `peak_threshold`)."""

    max_num_features: int = 8192
    """SIFT features per image at most."""
    max_image_size: int | None = None
    """Longest image side (px) features are extracted at; larger images are downscaled first."""
    peak_threshold: float | None = None
    """SIFT detection threshold; lower finds more features on low-contrast texture."""
    num_threads: int = -1
    """COLMAP's extraction threads (-1: every core)."""

    def __post_init__(self) -> None:
        if self.max_num_features < 1 or (self.max_image_size is not None and self.max_image_size < 1):
            raise ValueError("feature options: max_num_features and max_image_size must be at least 1")
        if self.peak_threshold is not None and self.peak_threshold <= 0:
            raise ValueError(f"feature options: peak_threshold must be positive, got {self.peak_threshold}")

    def pycolmap_options(self) -> pycolmap.FeatureExtractionOptions:
        extraction = pycolmap.FeatureExtractionOptions()
        extraction.num_threads = self.num_threads
        if self.max_image_size is not None:
            extraction.max_image_size = self.max_image_size
        extraction.sift.max_num_features = self.max_num_features
        if self.peak_threshold is not None:
            extraction.sift.peak_threshold = self.peak_threshold
        return extraction


@dataclass(frozen=True)
class PositionPrior:
    """A measured camera centre for one image of a database (COLMAP's Cartesian `PosePrior`)."""

    data_id: pycolmap.data_t
    """The image's `data_id` in the database."""
    position_m: NDArray[np.float64]
    covariance_m2: NDArray[np.float64] | None = None


def write_position_priors(database_path: Path, priors: Sequence[PositionPrior]) -> None:
    """Replace the database's pose priors by `priors`, in their order (COLMAP refuses a second prior per image)."""
    database = pycolmap.Database.open(str(database_path))
    try:
        database.clear_pose_priors()
        for entry in priors:
            prior = pycolmap.PosePrior(
                corr_data_id=entry.data_id,
                position=np.asarray(entry.position_m, dtype=np.float64),
                coordinate_system=pycolmap.PosePriorCoordinateSystem.CARTESIAN,
            )
            if entry.covariance_m2 is not None:
                prior.position_covariance = np.asarray(entry.covariance_m2, dtype=np.float64)
            database.write_pose_prior(prior)
    finally:
        database.close()


def database_from_model(database_path: Path, model: pycolmap.Reconstruction) -> None:
    """A new database with the model's rigs, cameras, frames and images under their own ids (no features)."""
    database_path.unlink(missing_ok=True)
    database = pycolmap.Database.open(str(database_path))
    try:
        for rig in model.rigs.values():
            database.write_rig(rig, use_rig_id=True)
        for camera in model.cameras.values():
            database.write_camera(camera, use_camera_id=True)
        for frame in model.frames.values():
            database.write_frame(frame, use_frame_id=True)
        for image in model.images.values():
            database.write_image(image, use_image_id=True)
    finally:
        database.close()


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
    num_threads: int = -1,
) -> dict[str, int]:
    """Create the database: cameras, SIFT features per camera, and Cartesian position priors.

    Returns the COLMAP camera id of each camera key. An existing database file is replaced.

    The rigs, frames and images are written before extraction (`_register_images`): COLMAP's extractor
    numbers the images it creates in the order its threads finish them, which changed the image ids, and
    with them the mapper's choices, from run to run. Images it finds in the database keep their ids, so
    extraction runs on every core and the same capture still processes to the same database (the demo:
    features, ids and frames equal to a one-thread extraction; 40 s against 73 s on two cores:
    `benchmarks/process_extraction.py`). `num_threads` is COLMAP's (-1: every core).
    """
    quiet_colmap()
    database_path.parent.mkdir(parents=True, exist_ok=True)
    database_path.unlink(missing_ok=True)
    keys = {c.key for c in cameras}
    for image in images:
        if image.camera_key not in keys:
            raise ValueError(f"image {image.name}: unknown camera {image.camera_key!r}")
    camera_ids = _register_images(database_path, cameras, images)
    features = FeatureOptions(max_num_features=max_num_features, max_image_size=max_image_size, num_threads=num_threads)
    extraction = features.pycolmap_options()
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


def _register_images(database_path: Path, cameras: Sequence[SfmCamera], images: Sequence[SfmImage]) -> dict[str, int]:
    """Write each camera with its rig, then its images in the given order, each in a frame of its own (what
    COLMAP's extractor writes for single-camera rigs); returns the camera id of each camera key."""
    database = pycolmap.Database.open(str(database_path))
    try:
        camera_ids: dict[str, int] = {}
        for camera in cameras:
            camera_id = database.write_camera(colmap_camera(camera.intrinsics))
            camera_ids[camera.key] = camera_id
            rig = pycolmap.Rig()
            rig.add_ref_sensor(pycolmap.sensor_t(type=pycolmap.SensorType.CAMERA, id=camera_id))
            rig_id = database.write_rig(rig)
            for entry in images:
                if entry.camera_key != camera.key:
                    continue
                image = pycolmap.Image(name=entry.name, camera_id=camera_id)
                image.image_id = database.write_image(image)
                frame = pycolmap.Frame()
                frame.rig_id = rig_id
                frame.add_data_id(image.data_id)
                image.frame_id = database.write_frame(frame)
                database.update_image(image)
    finally:
        database.close()
    return camera_ids


def _write_priors(database_path: Path, images: Sequence[SfmImage]) -> None:
    database = pycolmap.Database.open(str(database_path))
    try:
        by_name = {image.name: image for image in database.read_all_images()}
        missing = [image.name for image in images if not database.exists_keypoints(by_name[image.name].image_id)]
    finally:
        database.close()
    if missing:
        raise ValueError(f"COLMAP could not read {len(missing)} image(s), e.g. {missing[0]}")
    priors = [
        PositionPrior(by_name[image.name].data_id, image.prior_position_m, image.prior_covariance_m2)
        for image in images
        if image.prior_position_m is not None
    ]
    write_position_priors(database_path, priors)
