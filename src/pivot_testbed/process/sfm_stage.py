"""Stage 3, SfM: COLMAP with one camera per trajectory and the measured positions as priors.

The model comes out in the scene's ENU frame (the priors' frame). Before anything is stored, the
optimized camera centres are checked against the measured ones: a median distance beyond
`frame_sanity_sigmas` GPS sigmas means the model is not in the scene frame, and the stage stops
rather than store meaningless pose errors.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pivot_testbed.process.config import ProcessConfig
from pivot_testbed.process.frames_stage import IMAGES_DIR
from pivot_testbed.scene.enums import IntrinsicsSource, PoseSource
from pivot_testbed.scene.model import Pose, Scene
from pivot_testbed.scene.points import write_points_ply
from pivot_testbed.sfm.database import SfmCamera, SfmImage, build_database
from pivot_testbed.sfm.mapping import map_incremental
from pivot_testbed.sfm.matching import match
from pivot_testbed.sfm.results import SfmResult, read_model

SFM_DIR = "sfm"
POINTS_FILE = "sfm/points3D.ply"


@dataclass(frozen=True)
class SfmTimings:
    features_s: float
    matching_s: float
    mapping_s: float


def _image_name(image: str) -> str:
    """Frame image path relative to the scene -> COLMAP image name (relative to `images/`)."""
    return image.removeprefix(f"{IMAGES_DIR}/")


def sfm_inputs(scene: Scene) -> tuple[list[SfmCamera], list[SfmImage]]:
    cameras = [SfmCamera(t.name, t.intrinsics[IntrinsicsSource.CALIBRATED]) for t in scene.trajectories]
    images = []
    for trajectory in scene.trajectories:
        for frame in trajectory.frames:
            measured = frame.poses.get(PoseSource.MEASURED)
            images.append(
                SfmImage(
                    name=_image_name(frame.image),
                    camera_key=trajectory.name,
                    prior_position_m=None if measured is None else measured.position_m,
                    prior_covariance_m2=None
                    if measured is None or measured.position_covariance_m2 is None
                    else np.asarray(measured.position_covariance_m2),
                )
            )
    return cameras, images


def check_frame(scene: Scene, result: SfmResult, sigmas: float) -> float:
    """Median measured-to-optimized centre distance (m); an error when it exceeds `sigmas` GPS sigmas."""
    distances, sigmas_m = [], []
    for frame in scene.frames():
        name = _image_name(frame.image)
        measured = frame.poses.get(PoseSource.MEASURED)
        if name not in result.world_from_cam or measured is None:
            continue
        distances.append(float(np.linalg.norm(result.world_from_cam[name][:3, 3] - measured.position_m)))
        covariance = np.asarray(measured.position_covariance_m2 if measured.position_covariance_m2 else np.eye(3))
        sigmas_m.append(float(np.sqrt(np.trace(covariance))))
    median = float(np.median(distances))
    bound = max(1.0, sigmas * float(np.median(sigmas_m)))
    if median > bound:
        raise ValueError(
            f"SfM model is not in the scene frame: optimized camera centres sit {median:.1f} m (median) from the "
            f"measured ones, beyond the {bound:.1f} m the GPS accuracy allows; the position priors did not hold"
        )
    return median


def run_sfm_stage(scene: Scene, scene_dir: Path, config: ProcessConfig) -> tuple[Scene, SfmTimings]:
    """Features, matching, mapping; returns the scene with optimized poses, intrinsics and points."""
    sfm_dir = scene_dir / SFM_DIR
    cameras, images = sfm_inputs(scene)
    start = time.perf_counter()
    camera_ids = build_database(sfm_dir / "database.db", scene_dir / IMAGES_DIR, cameras, images, config.max_image_size)
    features_s = time.perf_counter() - start
    matching_s = match(sfm_dir / "database.db", config.matching)
    start = time.perf_counter()
    mapping = map_incremental(sfm_dir / "database.db", scene_dir / IMAGES_DIR, sfm_dir / "models", seed=config.seed)
    mapping_s = time.perf_counter() - start
    result = read_model(mapping.best_dir)
    check_frame(scene, result, config.frame_sanity_sigmas)

    out = scene.model_copy(deep=True)
    for trajectory in out.trajectories:
        optimized = result.intrinsics.get(camera_ids[trajectory.name])
        for frame in trajectory.frames:
            world_from_cam = result.world_from_cam.get(_image_name(frame.image))
            frame.registered = world_from_cam is not None
            frame.poses.pop(PoseSource.OPTIMIZED, None)
            if world_from_cam is not None:
                frame.poses[PoseSource.OPTIMIZED] = Pose.from_matrix(world_from_cam)
        if optimized is not None and trajectory.registered_frames():
            optimized.rms_px = None
            trajectory.intrinsics[IntrinsicsSource.OPTIMIZED] = optimized
    write_points_ply(scene_dir / POINTS_FILE, result.points)
    out.sfm_model = mapping.best_dir.relative_to(scene_dir).as_posix()
    out.points = POINTS_FILE
    out.provenance["sfm"] = {
        "registered_per_model": mapping.registered_per_model,
        "model_used": mapping.best_index,
        "mean_reprojection_error_px": result.mean_reprojection_error_px,
        "mean_track_length": result.mean_track_length,
        "sparse_points": len(result.points),
        "matching": config.matching.value,
    }
    return Scene.model_validate(out.model_dump()), SfmTimings(features_s, matching_s, mapping_s)
