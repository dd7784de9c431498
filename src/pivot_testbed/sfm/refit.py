"""Camera poses refit with other intrinsics held fixed: matched (poses, intrinsics) pairs for BM3.

Why: COLMAP fits the optimized poses together with the optimized intrinsics, and the two absorb each other's
errors (with the principal point held at its calibrated value, for one, the rotations take up its error). The
optimized poses with any other intrinsics (`calibrated`, `true`) are then a mismatched pair, and a benchmark of
intrinsics that keeps them measures the pairing rather than the intrinsics. Here the scene's COLMAP model is
refit with the other intrinsics held constant: every 3D point re-triangulated from its track with the new
cameras, outlier observations filtered, then a bundle adjustment of the poses and points (intrinsics
constant), filtered again (and adjusted again if that dropped more than 1% of the observations). The refit
model's gauge is arbitrary; it is put back in the scene's ENU world by the similarity of its camera centres
onto the optimized ones (Umeyama with scale, all registered frames), which keeps the geo-registration of the
optimized model and changes no pose's shape.

Where it runs: lazily, when an export asks for optimized poses with other intrinsics (`refit_scene_poses`),
not as a stage of `pivot process`. The true intrinsics of a synthetic scene only arrive after processing
(`attach_ground_truth`), and a refit stored in scene.json would change the scene's hash that every run
fingerprint and the oracle check; the refit is instead a pure function of the COLMAP model and the
intrinsics, cached under `$PIVOT_CACHE_DIR/pose-refit/` by the SHA-256 of both (and `REFIT_VERSION`), so a
second export (another method, seed or benchmark) reuses it and a cut-off one simply computes it again.
"""

from __future__ import annotations

import hashlib
import json
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pycolmap
from numpy.typing import NDArray

from pivot_testbed import jsonio
from pivot_testbed.fsutil import atomic_write_text, cache_dir, file_sha256, resolve_inside
from pivot_testbed.geometry.alignment import umeyama
from pivot_testbed.geometry.frames import invert_pose
from pivot_testbed.jsonio import read_json
from pivot_testbed.scene.enums import IntrinsicsSource, PoseSource
from pivot_testbed.scene.io import SCENE_FILE, scene_file_path
from pivot_testbed.scene.model import Intrinsics, Pose, Scene
from pivot_testbed.scene.points import PointCloud, read_points_ply, write_points_ply

REFIT_VERSION = 2
"""Bump when a change alters refit poses (it keys every cache of them)."""
MAX_REPROJECTION_ERROR_PX = 4.0
"""Observations further than this from their point's projection after the first adjustment are dropped
(COLMAP's mapper default)."""
MIN_TRIANGULATION_ANGLE_DEG = 1.5
"""Points seen under a smaller angle are dropped with them (COLMAP's mapper default)."""
FUNCTION_TOLERANCE = 1e-6
"""Relative cost decrease at which an adjustment stops: the demo scene's refit in 18 s instead of 30 s, its mean
reprojection error the same to 1e-5 px (Ceres' default, 0, runs to the gradient tolerance)."""
REFILTERED_SHARE = 0.01
"""The adjustment is run again when the filter after it drops more than this share of the observations."""


@dataclass(frozen=True)
class RefitStats:
    """What the refit did: reprojection errors (pixels) before and after, what was kept, how it was placed."""

    reprojection_before_px: float
    """Mean reprojection error of the optimized poses with the new intrinsics, points re-triangulated (and
    filtered)."""
    reprojection_after_px: float
    points: int
    observations: int
    filtered_observations: int
    """Observations dropped by the filters, before and after the adjustment."""
    placement_rmse_m: float
    """RMS distance of the refit camera centres, once placed, from the optimized ones (metres)."""
    seconds: float

    def as_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


@dataclass(frozen=True)
class RefitResult:
    world_from_cam: dict[str, NDArray[np.float64]]
    """Image name (below the image root) -> (4, 4) camera-to-world, OpenCV axes, in the model's world (placed on
    the optimized camera centres)."""
    points: PointCloud
    """The adjusted points, in the same world."""
    stats: RefitStats


def _world_from_cam(image: Any) -> NDArray[np.float64]:
    cam_from_world = np.eye(4)
    cam_from_world[:3, :] = image.cam_from_world().matrix()
    return invert_pose(cam_from_world)


def _set_intrinsics(reconstruction: pycolmap.Reconstruction, intrinsics: Mapping[int, Intrinsics]) -> None:
    missing = sorted(set(reconstruction.cameras) - set(intrinsics))
    if missing:
        raise ValueError(f"pose refit: no intrinsics given for COLMAP camera ids {missing}")
    for camera_id, camera in reconstruction.cameras.items():
        wanted = intrinsics[camera_id]
        if camera.model.name != wanted.model.value or (camera.width, camera.height) != (wanted.width, wanted.height):
            raise ValueError(
                f"pose refit: COLMAP camera {camera_id} is {camera.model.name} {camera.width}x{camera.height}, the "
                f"{wanted.source.value} intrinsics {wanted.model.value} {wanted.width}x{wanted.height}"
            )
        camera.params = np.asarray(wanted.params, dtype=np.float64)


def _retriangulate(reconstruction: pycolmap.Reconstruction) -> None:
    """Every point placed again from its track's rays (the new cameras, the current poses): the point nearest to
    all of them in the least-squares sense, solved for all points at once. Points whose rays give no solution
    (parallel) are deleted; the filter after this drops the ill-conditioned ones by their triangulation angle."""
    owners, images, keypoints = [], [], []
    point_ids = list(reconstruction.points3D)
    for index, point_id in enumerate(point_ids):
        for element in reconstruction.points3D[point_id].track.elements:
            owners.append(index)
            images.append(element.image_id)
            keypoints.append(reconstruction.images[element.image_id].points2D[element.point2D_idx].xy)
    owner, image_of, pixels = np.asarray(owners), np.asarray(images), np.asarray(keypoints, dtype=np.float64)
    directions = np.full((len(owner), 3), np.nan)
    centres = np.zeros((len(owner), 3))
    for image_id in np.unique(image_of):
        image = reconstruction.images[int(image_id)]
        mine = image_of == image_id
        world_from_cam = _world_from_cam(image)
        rays = reconstruction.cameras[image.camera_id].cam_ray_from_img(pixels[mine])
        directions[mine] = rays @ world_from_cam[:3, :3].T
        centres[mine] = world_from_cam[:3, 3]
    usable = np.all(np.isfinite(directions), axis=1)
    unit = directions[usable] / np.linalg.norm(directions[usable], axis=1, keepdims=True)
    projector = np.eye(3) - unit[:, :, None] * unit[:, None, :]  # onto the plane normal to each ray
    normal = np.zeros((len(point_ids), 3, 3))
    right = np.zeros((len(point_ids), 3))
    np.add.at(normal, owner[usable], projector)
    np.add.at(right, owner[usable], np.einsum("nij,nj->ni", projector, centres[usable]))
    rays_per_point = np.bincount(owner[usable], minlength=len(point_ids))
    solvable = (rays_per_point >= 2) & (np.linalg.cond(normal) < 1e12)
    xyz = np.zeros((len(point_ids), 3))
    xyz[solvable] = np.linalg.solve(normal[solvable], right[solvable][:, :, None])[:, :, 0]
    for index, point_id in enumerate(point_ids):
        if solvable[index]:
            reconstruction.points3D[point_id].xyz = xyz[index]
        else:
            reconstruction.delete_point3D(point_id)


def _filter(reconstruction: pycolmap.Reconstruction) -> int:
    """Drop observations off their point by over `MAX_REPROJECTION_ERROR_PX`, behind their camera, or of points
    seen under less than `MIN_TRIANGULATION_ANGLE_DEG`; returns how many."""
    return int(
        pycolmap.ObservationManager(reconstruction).filter_all_points3D(
            MAX_REPROJECTION_ERROR_PX, MIN_TRIANGULATION_ANGLE_DEG
        )
    )


def _adjust(reconstruction: pycolmap.Reconstruction) -> None:
    """Poses and points refined, every camera's intrinsics constant."""
    options = pycolmap.BundleAdjustmentOptions()
    options.refine_focal_length = False
    options.refine_principal_point = False
    options.refine_extra_params = False
    options.print_summary = False
    options.ceres.solver_options.function_tolerance = FUNCTION_TOLERANCE
    config = pycolmap.BundleAdjustmentConfig()
    for image_id in reconstruction.reg_image_ids():
        config.add_image(image_id)
    for camera_id in reconstruction.cameras:
        config.set_constant_cam_intrinsics(camera_id)
    config.fix_gauge(pycolmap.BundleAdjustmentGauge.TWO_CAMS_FROM_WORLD)
    summary = pycolmap.create_default_bundle_adjuster(options, config, reconstruction).solve()
    if not summary.is_solution_usable():
        raise ValueError(f"pose refit: the bundle adjustment failed ({summary.termination_type})")


def refit_poses(model_dir: Path, intrinsics: Mapping[int, Intrinsics]) -> RefitResult:
    """The poses of the COLMAP model at `model_dir` refit with `intrinsics` (COLMAP camera id -> intrinsics)
    held constant, in the model's world (see the module docstring). The model on disk is not changed."""
    start = time.perf_counter()
    reconstruction = pycolmap.Reconstruction(str(model_dir))
    images = [reconstruction.images[i] for i in reconstruction.reg_image_ids()]
    if len(images) < 3:
        raise ValueError(f"{model_dir}: pose refit needs at least 3 registered images, the model has {len(images)}")
    optimized = {image.name: _world_from_cam(image) for image in images}
    _set_intrinsics(reconstruction, intrinsics)
    _retriangulate(reconstruction)
    observations = int(reconstruction.compute_num_observations())
    filtered = _filter(reconstruction)
    reconstruction.update_point_3d_errors()
    before = float(reconstruction.compute_mean_reprojection_error())
    _adjust(reconstruction)
    after_adjustment = _filter(reconstruction)
    if after_adjustment > REFILTERED_SHARE * observations:  # outliers the first adjustment was pulled by
        _adjust(reconstruction)
    filtered += after_adjustment
    reconstruction.update_point_3d_errors()
    refit = {reconstruction.images[i].name: _world_from_cam(reconstruction.images[i]) for i in reconstruction.images}
    points = list(reconstruction.points3D.values())
    names = sorted(optimized)
    source = np.array([refit[n][:3, 3] for n in names])
    target = np.array([optimized[n][:3, 3] for n in names])
    placement = umeyama(source, target, with_scale=True)
    placed = placement.apply_poses(np.array([refit[n] for n in names]))
    residual_m = np.linalg.norm(placed[:, :3, 3] - target, axis=1)
    stats = RefitStats(
        reprojection_before_px=before,
        reprojection_after_px=float(reconstruction.compute_mean_reprojection_error()),
        points=int(reconstruction.num_points3D()),
        observations=int(reconstruction.compute_num_observations()),
        filtered_observations=filtered,
        placement_rmse_m=float(np.sqrt(np.mean(residual_m**2))),
        seconds=time.perf_counter() - start,
    )
    cloud = PointCloud(
        placement.apply_points(np.array([p.xyz for p in points], dtype=np.float64).reshape(-1, 3)),
        np.array([p.color for p in points], dtype=np.uint8).reshape(-1, 3),
    )
    return RefitResult(dict(zip(names, placed, strict=True)), cloud, stats)


@dataclass(frozen=True)
class SceneRefit:
    """A scene's optimized poses refit with one intrinsics source held fixed (see `refit_scene_poses`)."""

    intrinsics: IntrinsicsSource
    world_from_cam: dict[str, NDArray[np.float64]]
    """Frame id -> (4, 4) `world_from_cam` in the scene's ENU world, every frame the model registered."""
    points: PointCloud
    """The refit points in the scene's ENU world (metres)."""
    stats: RefitStats
    cache_key: str
    cached: bool
    """Whether it was read from the cache rather than computed now."""

    def record(self) -> dict[str, Any]:
        """What an export manifest says about the poses it used."""
        return {
            "pose_source": f"optimized, refit with the {self.intrinsics.value} intrinsics held fixed",
            "intrinsics": self.intrinsics.value,
            "method": "points re-triangulated; observations over "
            f"{MAX_REPROJECTION_ERROR_PX} px or under {MIN_TRIANGULATION_ANGLE_DEG} deg filtered; bundle adjustment "
            "of poses and points with the intrinsics constant; filtered (and adjusted) again; placed by the "
            "similarity of the camera centres onto the optimized ones",
            "refit_version": REFIT_VERSION,
            "cache_key": self.cache_key,
            "cached": self.cached,
            "frames": len(self.world_from_cam),
            **self.stats.as_dict(),
        }


def _image_name(image: str) -> str:
    """A frame's image path (relative to the scene) -> its COLMAP image name (relative to `images/`)."""
    return image.removeprefix("images/")


def _cache_key(model_dir: Path, intrinsics: Mapping[int, Intrinsics]) -> str:
    digest = hashlib.sha256(f"pose-refit {REFIT_VERSION}\n".encode())
    for path in sorted(p for p in model_dir.iterdir() if p.is_file()):
        digest.update(path.name.encode() + b"\0" + bytes.fromhex(file_sha256(path)))
    cameras = {str(i): c.model_dump(mode="json") for i, c in sorted(intrinsics.items())}
    digest.update(json.dumps(cameras, sort_keys=True).encode())
    return digest.hexdigest()


def _camera_intrinsics(scene: Scene, model_dir: Path, source: IntrinsicsSource) -> dict[int, Intrinsics]:
    """COLMAP camera id -> the `source` intrinsics of the trajectory whose images it holds."""
    trajectory_of = {_image_name(f.image): f.trajectory_name for f in scene.frames()}
    reconstruction = pycolmap.Reconstruction(str(model_dir))
    out: dict[int, Intrinsics] = {}
    for image in reconstruction.images.values():
        name = trajectory_of.get(image.name)
        if name is None:
            raise ValueError(f"{model_dir}: image {image.name} is no frame of scene {scene.name!r}")
        intrinsics = scene.trajectory(name).intrinsics.get(source)
        if intrinsics is None:
            raise ValueError(f"pose refit: trajectory {name} has no {source.value} intrinsics")
        out[image.camera_id] = intrinsics
    return out


def _refit_model(scene: Scene, model_dir: Path, source: IntrinsicsSource, cache: Path | None) -> SceneRefit:
    """One COLMAP model's refit (frame id -> pose, its points), from the cache when there."""
    intrinsics = _camera_intrinsics(scene, model_dir, source)
    key = _cache_key(model_dir, intrinsics)
    folder = (cache or cache_dir() / "pose-refit") / key
    id_of = {_image_name(f.image): f.id for f in scene.frames()}
    poses_file, points_file = folder / "poses.json", folder / "points3D.ply"
    if poses_file.is_file() and points_file.is_file():
        document = read_json(poses_file)
        poses = {frame_id: np.asarray(m, dtype=np.float64) for frame_id, m in document["world_from_cam"].items()}
        stats = RefitStats(**document["stats"])
        return SceneRefit(source, poses, read_points_ply(points_file), stats, key, cached=True)
    result = refit_poses(model_dir, intrinsics)
    poses = {id_of[name]: pose for name, pose in result.world_from_cam.items()}
    write_points_ply(points_file, result.points)  # first: the poses file is what marks the entry complete
    document = {
        "refit_version": REFIT_VERSION,
        "intrinsics": source.value,
        "world_from_cam": {frame_id: pose.tolist() for frame_id, pose in poses.items()},
        "stats": result.stats.as_dict(),
    }
    atomic_write_text(poses_file, jsonio.dumps(document, str(poses_file)) + "\n")
    return SceneRefit(source, poses, result.points, result.stats, key, cached=False)


def _combined(scene: Scene, refits: dict[int, SceneRefit], source: IntrinsicsSource) -> SceneRefit:
    """The refits of several models as one: each frame's pose from the model that registered it (`Frame.sfm_model`),
    all points, the statistics pooled (means weighted by observations, placement RMS by frames)."""
    poses = {
        f.id: refits[f.sfm_model].world_from_cam[f.id]
        for f in scene.frames()
        if f.sfm_model in refits and f.id in refits[f.sfm_model].world_from_cam
    }
    all_stats = [r.stats for r in refits.values()]
    observations = sum(s.observations for s in all_stats) or 1
    frames = [sum(1 for f in scene.frames() if f.sfm_model == index) or 1 for index in refits]
    stats = RefitStats(
        reprojection_before_px=sum(s.reprojection_before_px * s.observations for s in all_stats) / observations,
        reprojection_after_px=sum(s.reprojection_after_px * s.observations for s in all_stats) / observations,
        points=sum(s.points for s in all_stats),
        observations=sum(s.observations for s in all_stats),
        filtered_observations=sum(s.filtered_observations for s in all_stats),
        placement_rmse_m=float(
            np.sqrt(sum(n * s.placement_rmse_m**2 for n, s in zip(frames, all_stats, strict=True)) / sum(frames))
        ),
        seconds=sum(s.seconds for s in all_stats),
    )
    points = PointCloud(
        np.concatenate([r.points.positions_m for r in refits.values()]),
        np.concatenate([r.points.colors_rgb for r in refits.values()]),
    )
    key = hashlib.sha256(" ".join(r.cache_key for r in refits.values()).encode()).hexdigest()
    return SceneRefit(source, poses, points, stats, key, cached=all(r.cached for r in refits.values()))


def refit_scene_poses(scene: Scene, scene_dir: Path, source: IntrinsicsSource, cache: Path | None = None) -> SceneRefit:
    """The scene's optimized poses refit with its `source` intrinsics fixed, from its COLMAP model (cached in
    `cache`, default `$PIVOT_CACHE_DIR/pose-refit`). A scene with several models (`Scene.sfm_models`) has each
    refit and placed on its own optimized poses, and the results joined."""
    if source is IntrinsicsSource.OPTIMIZED:
        raise ValueError("pose refit: the optimized poses already belong with the optimized intrinsics")
    model_dir = scene_file_path(scene, scene_dir, "sfm_model")
    if model_dir is None or not model_dir.is_dir():
        where = "none recorded" if model_dir is None else f"{scene_dir / str(scene.sfm_model)} is missing"
        raise ValueError(
            f"scene {scene.name!r}: optimized poses matched to the {source.value} intrinsics need its COLMAP model "
            f'({where}); use the reused optimized poses instead (pose_fit = "reused")'
        )
    if len(scene.sfm_models) <= 1:
        return _refit_model(scene, model_dir, source, cache)
    model_dirs = {
        index: resolve_inside(scene_dir, path, f"{scene_dir / SCENE_FILE}: $.sfm_models.{index}")
        for index, path in scene.sfm_models.items()
    }
    missing = [str(path) for path in model_dirs.values() if not path.is_dir()]
    if missing:
        raise ValueError(f"scene {scene.name!r}: pose refit: COLMAP model folder(s) {missing} missing")
    refits = {index: _refit_model(scene, path, source, cache) for index, path in model_dirs.items()}
    return _combined(scene, refits, source)


def with_refit_poses(scene: Scene, refit: SceneRefit) -> Scene:
    """A copy of `scene` whose optimized poses are the refit ones (every registered frame must have one)."""
    out = scene.model_copy(deep=True)
    for frame in out.frames():
        if PoseSource.OPTIMIZED not in frame.poses:
            continue
        pose = refit.world_from_cam.get(frame.id)
        if pose is None:
            raise ValueError(f"pose refit: registered frame {frame.id} is not in the refit model")
        frame.poses[PoseSource.OPTIMIZED] = Pose.from_matrix(pose)
    return out
