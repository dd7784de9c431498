"""Stage 3, SfM: COLMAP with one camera per trajectory and the measured positions as priors.

The model comes out in the scene's ENU frame (the priors' frame). It is then geo-registered
(`sfm.georegister`, unless `config.georegistration` is None): one similarity, estimated from all
measured positions (their drift correlated along each flight) and attitudes (a bias per flight), moves
the whole model, poses and points, the COLMAP model on disk included; its shape is untouched. Before
anything is stored, the optimized camera centres are checked against the measured ones: a median
distance beyond `frame_sanity_sigmas` GPS sigmas means the model is not in the scene frame, and the
stage stops rather than store meaningless pose errors.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pivot_testbed.process.config import ProcessConfig
from pivot_testbed.process.frames_stage import IMAGES_DIR
from pivot_testbed.scene.enums import IntrinsicsSource, PoseSource
from pivot_testbed.scene.model import Pose, Scene
from pivot_testbed.scene.points import write_points_ply
from pivot_testbed.sfm.database import SfmCamera, SfmImage, build_database
from pivot_testbed.sfm.georegister import GeoRegistration, GeoRegistrationOptions, georegister
from pivot_testbed.sfm.mapping import constant_cameras, map_incremental
from pivot_testbed.sfm.matching import match
from pivot_testbed.sfm.results import SfmResult, read_model, transform_model

SFM_DIR = "sfm"
log = logging.getLogger("pivot_testbed.process")
POINTS_FILE = "sfm/points3D.ply"


@dataclass
class SfmTimings:
    """Seconds per step of the stage (`features`, `matching`, `mapping`, `georegistration`): wall-clock,
    and CPU time of this process (all its threads; steadier than wall time on a shared machine)."""

    wall_s: dict[str, float] = field(default_factory=dict)
    cpu_s: dict[str, float] = field(default_factory=dict)
    on_step: Callable[[str], None] | None = None
    """Told each step's name as it starts (progress: the stage's longest minutes are inside COLMAP)."""

    @contextmanager
    def step(self, name: str) -> Iterator[None]:
        if self.on_step:
            self.on_step(name)
        wall, cpu = time.perf_counter(), time.process_time()
        try:
            yield
        finally:
            self.wall_s[name] = time.perf_counter() - wall
            self.cpu_s[name] = time.process_time() - cpu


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


def georegister_poses(
    scene: Scene, model_poses: dict[str, np.ndarray], options: GeoRegistrationOptions
) -> GeoRegistration:
    """`world_from_model` of model poses (frame id -> (4, 4) world_from_cam in the model frame).

    Only frames with a measured pose take part; a measured position without a stated covariance gets
    the identity (1 m). Capture times (for the GPS drift's correlation) are the frames' timestamps,
    unknown where a frame has none. Attitudes are the measured orientations, except on position-only frames
    (`Pose.rotation_unknown`), which enter by their position only; an attitude accuracy the frame's readings
    state (`RawReadings.yaw_accuracy_deg` / `tilt_accuracy_deg`, the generic CSV's) replaces the options'
    white attitude noise for that frame.
    Benchmarks pass the true poses here to see how well these measurements could place a perfect model.
    """
    frames = [f for f in scene.frames() if f.id in model_poses and PoseSource.MEASURED in f.poses]
    if len(frames) < 3:
        raise ValueError(f"geo-registration needs at least 3 registered frames with measured poses, got {len(frames)}")
    model = np.array([model_poses[f.id] for f in frames])
    measured = np.array([f.poses[PoseSource.MEASURED].matrix for f in frames])
    covariances = np.array(
        [
            np.eye(3)
            if f.poses[PoseSource.MEASURED].position_covariance_m2 is None
            else np.asarray(f.poses[PoseSource.MEASURED].position_covariance_m2)
            for f in frames
        ]
    )
    stamps = [f.timestamp for f in frames]
    known = [t for t in stamps if t is not None]
    start = min(known) if known else None
    times = np.array([np.nan if t is None or start is None else (t - start).total_seconds() for t in stamps])
    attitude_known = np.array([not f.poses[PoseSource.MEASURED].rotation_unknown for f in frames])
    stated = [
        (np.nan, np.nan)
        if f.raw is None
        else (
            np.nan if f.raw.tilt_accuracy_deg is None else f.raw.tilt_accuracy_deg,
            np.nan if f.raw.yaw_accuracy_deg is None else f.raw.yaw_accuracy_deg,
        )
        for f in frames
    ]
    return georegister(
        model[:, :3, 3],
        measured[:, :3, 3],
        covariances,
        [f.id.rsplit("/", 1)[0] for f in frames],
        times,
        model_rotations=model[:, :3, :3],
        measured_rotations=measured[:, :3, :3],
        options=options,
        attitude_known=attitude_known,
        attitude_sigmas_deg=np.array(stated, dtype=np.float64).reshape(len(frames), 2),
    )


def georegister_model(scene: Scene, result: SfmResult, options: GeoRegistrationOptions) -> GeoRegistration:
    """`world_from_model` of a COLMAP model from the measured poses of its registered frames."""
    by_name = {_image_name(f.image): f.id for f in scene.frames()}
    poses = {by_name[name]: pose for name, pose in result.world_from_cam.items() if name in by_name}
    return georegister_poses(scene, poses, options)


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


def run_sfm_stage(
    scene: Scene, scene_dir: Path, config: ProcessConfig, on_step: Callable[[str], None] | None = None
) -> tuple[Scene, SfmTimings]:
    """Features, matching, mapping; returns the scene with optimized poses, intrinsics and points."""
    sfm_dir = scene_dir / SFM_DIR
    cameras, images = sfm_inputs(scene)
    timings = SfmTimings(on_step=on_step)
    with timings.step("features"):
        camera_ids = build_database(
            sfm_dir / "database.db",
            scene_dir / IMAGES_DIR,
            cameras,
            images,
            config.max_image_size,
            config.max_num_features,
        )
    with timings.step("matching"):
        match(sfm_dir / "database.db", config.matching, config.matching_options, seed=config.seed)
    with timings.step("mapping"):
        held = constant_cameras(
            config.mapping.refine_intrinsics, {camera_ids[camera.key]: camera.intrinsics for camera in cameras}
        )
        mapping = map_incremental(
            sfm_dir / "database.db",
            scene_dir / IMAGES_DIR,
            sfm_dir / "models",
            seed=config.seed,
            options=config.mapping,
            constant_camera_ids=held,
        )
    with timings.step("georegistration"):
        result = read_model(mapping.best_dir)
        registration, georegistration_record = None, None
        if config.georegistration is not None:
            try:
                registration = georegister_model(scene, result, config.georegistration)
            except ValueError as error:  # too few or collinear frames: COLMAP's placement is all there is
                log.warning("geo-registration skipped, COLMAP's pose-prior placement kept: %s", error)
                georegistration_record = {"skipped": str(error)}
            else:
                transform_model(mapping.best_dir, registration.transform)
                result = read_model(mapping.best_dir)
                georegistration_record = registration.summary()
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
        "georegistration": georegistration_record,
    }
    return Scene.model_validate(out.model_dump()), timings
