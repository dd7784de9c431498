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
import shutil
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from pivot_testbed.process.config import ProcessConfig
from pivot_testbed.process.frames_stage import IMAGES_DIR
from pivot_testbed.scene.enums import IntrinsicsSource, PoseSource
from pivot_testbed.scene.model import Pose, Scene
from pivot_testbed.scene.points import PointCloud, write_points_ply
from pivot_testbed.sfm.database import SfmCamera, SfmImage, build_database
from pivot_testbed.sfm.georegister import GeoRegistration, GeoRegistrationOptions, georegister
from pivot_testbed.sfm.mapping import (
    LARGE_SCENE_SCHEDULE,
    MIN_MODEL_FRAMES,
    Mapper,
    MappingOptions,
    MappingResult,
    constant_cameras,
    run_mapper,
)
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


ATTITUDE_CHECK_SIGMAS = 5.0
"""A placed model whose rotation differs from the measured attitudes (their mean offset) by more than this many
per-trajectory bias sigmas of the attitude error model (`GeoRegistrationOptions`: yaw 2 deg, tilt 0.5 deg by
default, so 10 deg and 2.5 deg) is a warning."""


def attitude_disagreement(
    scene: Scene, result: SfmResult, options: GeoRegistrationOptions | None
) -> dict[str, Any] | None:
    """How far a placed model's rotation is from the measured attitudes: the mean world-frame rotation from the
    placed to the measured camera orientations, split into yaw (about up) and tilt (about a horizontal axis),
    degrees, with the bounds the attitudes' error model allows and a warning when beyond them; None without
    measured attitudes."""
    by_name = {_image_name(f.image): f for f in scene.frames()}
    pairs = [
        (by_name[name].poses[PoseSource.MEASURED].rotation, pose[:3, :3])
        for name, pose in result.world_from_cam.items()
        if name in by_name and PoseSource.MEASURED in by_name[name].poses
    ]
    if not pairs:
        return None
    deltas = Rotation.from_matrix(np.array([measured @ placed.T for measured, placed in pairs]))
    rotvec_deg = np.degrees(deltas.mean().as_rotvec())
    yaw_deg, tilt_deg = float(rotvec_deg[2]), float(np.hypot(rotvec_deg[0], rotvec_deg[1]))
    model = options or GeoRegistrationOptions()
    yaw_bound, tilt_bound = (ATTITUDE_CHECK_SIGMAS * s for s in (model.yaw_bias_sigma_deg, model.tilt_bias_sigma_deg))
    record: dict[str, Any] = {
        "frames": len(pairs),
        "yaw_deg": yaw_deg,
        "tilt_deg": tilt_deg,
        "yaw_bound_deg": yaw_bound,
        "tilt_bound_deg": tilt_bound,
    }
    if abs(yaw_deg) > yaw_bound or tilt_deg > tilt_bound:
        record["warning"] = (
            f"the placed model's rotation disagrees with the measured attitudes of its {len(pairs)} frames by "
            f"{tilt_deg:.1f} deg of tilt and {yaw_deg:+.1f} deg of yaw, beyond the {tilt_bound:.1f} / {yaw_bound:.1f} "
            "deg they allow"
            + (
                " (--no-georegister: COLMAP's placement by positions alone; geo-registration would use the attitudes)"
                if options is None
                else ""
            )
        )
    return record


@dataclass(frozen=True)
class PlacedModel:
    """A kept COLMAP model, moved into the ENU world by its own geo-registration."""

    index: int
    result: SfmResult
    georegistration: dict[str, Any] | None
    """The placement's summary (`GeoRegistration.summary`), `{"skipped": why}`, or None when not asked for."""
    attitude_check: dict[str, Any] | None = None
    """`attitude_disagreement` of the placed model."""


def place_model(
    scene: Scene, model_dir: Path, index: int, config: ProcessConfig, result: SfmResult | None = None
) -> tuple[PlacedModel, float]:
    """Geo-register one model on disk (in place; `result`: the model as already read) and check it is in the
    scene frame; also returns the median measured-to-optimized centre distance (`check_frame`, which raises
    when the model is not in the frame)."""
    result = result or read_model(model_dir)
    record: dict[str, Any] | None = None
    if config.georegistration is not None:
        try:
            registration = georegister_model(scene, result, config.georegistration)
        except ValueError as error:  # too few or collinear frames: COLMAP's placement is all there is
            log.warning("model %d: geo-registration skipped, COLMAP's pose-prior placement kept: %s", index, error)
            record = {"skipped": str(error)}
        else:
            transform_model(model_dir, registration.transform)
            result = read_model(model_dir)
            record = registration.summary()
    check = attitude_disagreement(scene, result, config.georegistration)
    if check is not None and "warning" in check:
        log.warning("model %d: %s", index, check["warning"])
    return PlacedModel(index, result, record, check), check_frame(scene, result, config.frame_sanity_sigmas)


def place_models(
    scene: Scene, mapping: MappingResult, config: ProcessConfig
) -> tuple[list[PlacedModel], dict[int, str]]:
    """The largest model and every other of at least `MIN_MODEL_FRAMES` images, each placed by its own priors,
    largest first; and the models left out, with why. The largest model must be in the scene frame (else the
    stage stops, as with one model); a smaller one that is not is left out with a warning, and so is one all of
    whose frames a larger model holds (COLMAP lets models share images): it would add only duplicate points."""
    placed: list[PlacedModel] = []
    dropped: dict[int, str] = {}
    covered: set[str] = set()
    for index in mapping.by_size():
        size = mapping.registered_per_model[index]
        if placed and size < MIN_MODEL_FRAMES:  # the largest is kept whatever its size, as it always was
            dropped[index] = f"{size} registered images, fewer than {MIN_MODEL_FRAMES}"
            continue
        result = read_model(mapping.model_dir(index))
        if placed and not set(result.world_from_cam) - covered:
            dropped[index] = "every frame of it is in a larger model"
            continue
        try:
            model, _ = place_model(scene, mapping.model_dir(index), index, config, result)
        except ValueError as error:
            if not placed:
                raise
            log.warning("model %d (%d images) left out: %s", index, size, error)
            dropped[index] = str(error)
            continue
        placed.append(model)
        covered |= set(model.result.world_from_cam)
    return placed, dropped


def _combined_points(models: list[PlacedModel]) -> tuple[PointCloud, float, float]:
    """All kept models' points (all in the ENU world), their mean reprojection error and track length
    (COLMAP's own numbers for a single model)."""
    if len(models) == 1:
        only = models[0].result
        return only.points, only.mean_reprojection_error_px, only.mean_track_length
    positions = np.concatenate([m.result.points.positions_m for m in models])
    colors = np.concatenate([m.result.points.colors_rgb for m in models])
    errors = np.concatenate([m.result.point_errors_px for m in models])
    tracks = np.concatenate([m.result.track_lengths for m in models])
    return (
        PointCloud(positions, colors),
        float(errors.mean()) if errors.size else 0.0,
        float(tracks.mean()) if tracks.size else 0.0,
    )


@dataclass(frozen=True)
class Attempt:
    """One run of features, matching, mapping and placement, in its own folder of `sfm/`."""

    camera_ids: dict[str, int]
    """COLMAP camera id per trajectory."""
    mapping: MappingResult
    mapping_options: MappingOptions
    """The mapper's settings for this database (`MappingOptions.for_images`)."""
    models: list[PlacedModel]
    """The kept models, placed, largest first (`place_models`)."""
    dropped: dict[int, str]

    def registered(self) -> set[str]:
        """Image names (as COLMAP knows them) in any kept model."""
        return {name for model in self.models for name in model.result.world_from_cam}


def reconstruct(
    scene: Scene, scene_dir: Path, work_dir: Path, config: ProcessConfig, timings: SfmTimings, prefix: str = ""
) -> Attempt:
    """Features, matching, mapping and placement with `config`, in `work_dir` (database and models); the
    steps are timed as `prefix + name`."""
    cameras, images = sfm_inputs(scene)
    with timings.step(prefix + "features"):
        camera_ids = build_database(
            work_dir / "database.db",
            scene_dir / IMAGES_DIR,
            cameras,
            images,
            config.max_image_size,
            config.max_num_features,
        )
    with timings.step(prefix + "matching"):
        match(work_dir / "database.db", config.matching, config.matching_options, seed=config.seed)
    with timings.step(prefix + "mapping"):
        held = constant_cameras(
            config.mapping.refine_intrinsics, {camera_ids[camera.key]: camera.intrinsics for camera in cameras}
        )
        # the global mapper has no incremental schedule (hierarchical maps its clusters with one)
        options = config.mapping if config.mapper is Mapper.GLOBAL else config.mapping.for_images(len(images))
        mapping = run_mapper(
            config.mapper,
            work_dir / "database.db",
            scene_dir / IMAGES_DIR,
            work_dir / "models",
            seed=config.seed,
            options=options,
            constant_camera_ids=held,
        )
    with timings.step(prefix + "georegistration"):
        models, dropped = place_models(scene, mapping, config)
    return Attempt(camera_ids, mapping, options, models, dropped)


def weak_trajectories(scene: Scene, registered: set[str], min_share: float) -> list[str]:
    """The trajectories with a smaller share than `min_share` of their frames among `registered`."""
    return [
        trajectory.name
        for trajectory in scene.trajectories
        if trajectory.frames
        and sum(_image_name(f.image) in registered for f in trajectory.frames) / len(trajectory.frames) < min_share
    ]


RETRY_DIR = "retry"
"""The retry's database and models, inside `sfm/`."""


def retry_weak(
    scene: Scene, scene_dir: Path, config: ProcessConfig, first: Attempt, timings: SfmTimings
) -> tuple[Attempt, dict[str, Any] | None]:
    """The retry policy: when a trajectory registered under `config.min_trajectory_registration`, SfM runs once
    more from the features on with `config.retry_config()` (denser matching within and across trajectories, a
    larger feature budget), and the attempt that registered more frames is kept. Returns the kept attempt and
    the retry's record (None when no retry ran)."""
    weak = weak_trajectories(scene, first.registered(), config.min_trajectory_registration)
    if not weak or not config.retry_registration:
        return first, None
    denser = config.retry_config()
    record: dict[str, Any] = {
        "trajectories": weak,
        "max_num_features": denser.max_num_features,
        "matching_options": asdict(denser.matching_options),
        "registered_before": len(first.registered()),
    }
    work_dir = scene_dir / SFM_DIR / RETRY_DIR
    shutil.rmtree(work_dir, ignore_errors=True)
    log.warning(
        "trajectories under %.0f%% registered (%s): SfM again with %d features and %s",
        100 * config.min_trajectory_registration,
        ", ".join(weak),
        denser.max_num_features,
        denser.matching_options,
    )
    try:
        second = reconstruct(scene, scene_dir, work_dir, denser, timings, prefix="retry.")
    except ValueError as error:  # its largest model out of the frame: the first attempt stands
        record.update(registered_after=0, kept=False, error=str(error))
        return first, record
    record.update(registered_after=len(second.registered()), kept=len(second.registered()) > len(first.registered()))
    log.warning(
        "retry: %d -> %d frames registered, %s",
        record["registered_before"],
        record["registered_after"],
        "kept" if record["kept"] else "first attempt kept",
    )
    return (second if record["kept"] else first), record


def run_sfm_stage(
    scene: Scene, scene_dir: Path, config: ProcessConfig, on_step: Callable[[str], None] | None = None
) -> tuple[Scene, SfmTimings]:
    """Features, matching, mapping; returns the scene with optimized poses, intrinsics and points.

    Every model COLMAP made of at least `MIN_MODEL_FRAMES` images is kept and placed in the world by its own
    measured poses, so a trajectory that COLMAP could not connect to the rest still gets optimized poses. A
    frame in several models (COLMAP lets them overlap a little) takes its pose from the largest; a
    trajectory's optimized intrinsics come from the model holding most of its frames. Each frame records
    its model (`Frame.sfm_model`). A trajectory still under its registration share gets one retry
    (`retry_weak`).
    """
    timings = SfmTimings(on_step=on_step)
    first = reconstruct(scene, scene_dir, scene_dir / SFM_DIR, config, timings)
    attempt, retry = retry_weak(scene, scene_dir, config, first, timings)
    camera_ids, mapping, models, dropped = attempt.camera_ids, attempt.mapping, attempt.models, attempt.dropped

    out = scene.model_copy(deep=True)
    for trajectory in out.trajectories:
        frames_in: dict[int, int] = {}
        for frame in trajectory.frames:
            name = _image_name(frame.image)
            model = next((m for m in models if name in m.result.world_from_cam), None)
            frame.poses.pop(PoseSource.OPTIMIZED, None)
            frame.registered = model is not None
            frame.sfm_model = None if model is None else model.index
            if model is not None:
                frame.poses[PoseSource.OPTIMIZED] = Pose.from_matrix(model.result.world_from_cam[name])
                frames_in[model.index] = frames_in.get(model.index, 0) + 1
        trajectory.intrinsics.pop(IntrinsicsSource.OPTIMIZED, None)
        if frames_in:
            most = max(frames_in, key=lambda index: (frames_in[index], -index))
            optimized = next(m for m in models if m.index == most).result.intrinsics.get(camera_ids[trajectory.name])
            if optimized is not None:
                optimized.rms_px = None
                trajectory.intrinsics[IntrinsicsSource.OPTIMIZED] = optimized
    points, reprojection_error_px, track_length = _combined_points(models)
    write_points_ply(scene_dir / POINTS_FILE, points)
    out.sfm_model = mapping.best_dir.relative_to(scene_dir).as_posix()
    out.sfm_models = {m.index: mapping.model_dir(m.index).relative_to(scene_dir).as_posix() for m in models}
    out.points = POINTS_FILE
    out.provenance["sfm"] = {
        "registered_per_model": mapping.registered_per_model,
        "model_used": mapping.best_index,
        "models_kept": [m.index for m in models],
        "models_left_out": dropped,
        "min_model_frames": MIN_MODEL_FRAMES,
        "mean_reprojection_error_px": reprojection_error_px,
        "mean_track_length": track_length,
        "sparse_points": len(points),
        "matching": config.matching.value,
        "mapper": config.mapper.value,
        "georegistration": models[0].georegistration,
        "georegistration_per_model": {m.index: m.georegistration for m in models},
        "attitude_check_per_model": {m.index: m.attitude_check for m in models},
        "warnings": [
            f"SfM model {m.index}: {m.attitude_check['warning']}"
            for m in models
            if m.attitude_check is not None and "warning" in m.attitude_check
        ],
    }
    if attempt.mapping_options != config.mapping:
        out.provenance["sfm"]["large_scene_schedule"] = {
            name: getattr(attempt.mapping_options, name) for name in LARGE_SCENE_SCHEDULE
        }
    if retry is not None:
        out.provenance["sfm"]["retry"] = retry
    return Scene.model_validate(out.model_dump()), timings
