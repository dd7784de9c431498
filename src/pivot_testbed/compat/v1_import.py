"""Import a processed PIVOT v1 scene (read by `v1_scene`) as a scene folder of this package.

Conversions (v1 -> scene model):

- poses: rotation `R_cv = ENU_FROM_NED @ R_gl @ diag(1, -1, -1)`, centre `t = ENU_FROM_NED @ t_ned`:
  the NED world becomes the ENU world with the same origin (x_enu = y_ned, y_enu = x_ned,
  z_enu = -z_ned) and OpenGL camera axes become OpenCV ones (both exact in floating point);
  `measured_pose_c2w` -> `measured`, `colmap_pose_c2w` -> `optimized`. A frame without
  `colmap_pose_c2w` is unregistered (no optimized pose);
- `camera_intrinsic_calibration` -> `calibrated` intrinsics through `v1_calibration.intrinsics_from_v1`
  (principal point + 0.5 px, OpenCV -> COLMAP; an `OPENCV_FISHEYE` without `k4`, as v1 wrote it, gets
  k4 = 0); `camera_intrinsic_colmap` -> `optimized` (already COLMAP's convention; `OPENCV` takes
  `k1 k2 p1 p2`, `OPENCV_FISHEYE` takes `k1 k2 p1 p2` as COLMAP's `k1 k2 k3 k4`, where v1's reader
  put them, unless a `k4` key says the dict is laid out by name);
- `sparse_model.ply` -> `sfm/points3D.ply` with the points in ENU; the COLMAP model of
  `PYCOLMAP_soft_prior/sparse/` with the most registered images (v1's choice) -> `sfm/models/<n>`
  turned into ENU (a rotation of the whole model; cameras keep COLMAP's OpenCV axes); images ->
  `images/<trajectory>/<file>` (hard links where the file system allows, else copies).

Kept: the trajectory metadata (typed), v1's other trajectory fields and its scalar scene fields as
recorded (under `provenance.pivot_v1`), and every v1 file except the images (scene_data.json, the point
cloud, `PYCOLMAP_soft_prior/`), verbatim, under `pivot_v1/` (hard-linked where possible). Statistics,
pose errors and Chamfer matrices are recomputed by `scene.stats` and `distance.scene_matrix` (our
definitions, as `pivot process` computes them), with v1's sparse point count, mean reprojection error
and track length taken as recorded; v1's own Chamfer numbers are stored beside ours as
`DistanceMatrix(computed_by="pivot_v1")`.

The geodetic origin of v1's NED world is not in `scene_data.json`: without `origin` the scene gets
`PLACEHOLDER_ORIGIN` and `provenance.pivot_v1.origin_known = false` (local geometry is exact either way;
only conversions to latitude / longitude need the real origin).
"""

from __future__ import annotations

import math
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pycolmap
from numpy.typing import NDArray

from pivot_testbed import __version__
from pivot_testbed.compat.v1_calibration import intrinsics_from_v1
from pivot_testbed.compat.v1_scene import (
    CHAMFER_KEYS,
    COLMAP_DIR,
    SCENE_DATA_FILE,
    V1Camera,
    V1Scene,
    V1SceneError,
    V1Trajectory,
    read_v1_scene,
)
from pivot_testbed.distance.scene_matrix import scene_translation_scale_m, with_distances
from pivot_testbed.fsutil import check_target, file_sha256, link_or_copy, staged_folder
from pivot_testbed.geometry.frames import ENU_FROM_NED, enu_from_ned_pose, invert_pose, opencv_from_opengl_pose
from pivot_testbed.geometry.rotations import geodesic_angle_deg
from pivot_testbed.scene.enums import CameraModel, IntrinsicsSource, PoseSource
from pivot_testbed.scene.io import save_scene
from pivot_testbed.scene.model import DistanceMatrix, Frame, GeodeticOrigin, Intrinsics, Pose, Scene, Trajectory
from pivot_testbed.scene.points import PointCloud, read_points_ply, write_points_ply
from pivot_testbed.scene.stats import with_statistics

PLACEHOLDER_ORIGIN = GeodeticOrigin(latitude_deg=0.0, longitude_deg=0.0, height_m=0.0)
"""The origin stored when the real one is not given (flagged by `provenance.pivot_v1.origin_known`)."""

IMAGES_DIR = "images"
POINTS_FILE = "sfm/points3D.ply"
MODELS_DIR = "sfm/models"
V1_FILES_DIR = "pivot_v1"
"""Where the v1 files other than the images are kept verbatim (NED world, v1's conventions)."""

V1_CHAMFER_K = 1
V1_CHAMFER_SCALE_R_DEG = 180.0
V1_CHAMFER_WEIGHTS = (0.5, 0.5)
"""v1's defaults for its Chamfer numbers (`scene_data.json` does not record the parameters used)."""

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class ImportResult:
    folder: Path
    scene: Scene
    warnings: tuple[str, ...]
    """Inconsistencies of the v1 files that did not stop the import (also in the scene's provenance)."""


def world_from_cam_from_v1(ned_from_cam_gl: FloatArray) -> FloatArray:
    """A v1 pose (NED world, OpenGL camera) as `world_from_cam` (ENU world, same origin, OpenCV camera)."""
    return enu_from_ned_pose(opencv_from_opengl_pose(ned_from_cam_gl))


def calibrated_intrinsics(camera: V1Camera, where: str) -> Intrinsics:
    """`camera_intrinsic_calibration` as `calibrated` intrinsics (OpenCV principal point -> COLMAP's)."""
    distortion = dict(camera.distortion)
    if camera.camera_type == "OPENCV_FISHEYE":
        distortion.setdefault("k4", 0.0)
    elif camera.camera_type == "OPENCV":
        distortion.setdefault("k3", 0.0)
    try:
        return intrinsics_from_v1(
            camera.camera_type, camera.width, camera.height, (camera.fx, camera.fy, camera.cx, camera.cy), distortion
        )
    except ValueError as error:
        raise V1SceneError(f"{where}: {error}") from None


def optimized_intrinsics(camera: V1Camera, where: str) -> Intrinsics:
    """`camera_intrinsic_colmap` as `optimized` intrinsics (already in COLMAP's pixel convention)."""
    if camera.camera_type == "OPENCV":
        model, keys = CameraModel.OPENCV, ("k1", "k2", "p1", "p2")
    elif camera.camera_type == "OPENCV_FISHEYE":
        keys = ("k1", "k2", "k3", "k4") if "k4" in camera.distortion else ("k1", "k2", "p1", "p2")
        model = CameraModel.OPENCV_FISHEYE
    else:
        raise V1SceneError(
            f"{where}.camera_type: {camera.camera_type!r} is not a model v1 wrote (OPENCV or OPENCV_FISHEYE)"
        )
    missing = [key for key in keys if key not in camera.distortion]
    if missing:
        raise V1SceneError(f"{where}: missing field(s) {', '.join(missing)} of a {camera.camera_type} camera")
    params = [camera.fx, camera.fy, camera.cx, camera.cy, *(camera.distortion[k] for k in keys)]
    try:
        return Intrinsics(
            model=model, width=camera.width, height=camera.height, params=params, source=IntrinsicsSource.OPTIMIZED
        )
    except ValueError as error:
        raise V1SceneError(f"{where}: {error}") from None


def _trajectory(v1: V1Trajectory, file: Path) -> Trajectory:
    where = f"{file}: trajectory {v1.name!r}"
    intrinsics = {
        IntrinsicsSource.CALIBRATED: calibrated_intrinsics(v1.calibration, f"{where}, camera_intrinsic_calibration")
    }
    if v1.colmap is not None and any(f.colmap_c2w is not None for f in v1.frames):
        intrinsics[IntrinsicsSource.OPTIMIZED] = optimized_intrinsics(v1.colmap, f"{where}, camera_intrinsic_colmap")
    frames = []
    for frame in v1.frames:
        poses = {PoseSource.MEASURED: Pose.from_matrix(world_from_cam_from_v1(frame.measured_c2w))}
        if frame.colmap_c2w is not None:
            poses[PoseSource.OPTIMIZED] = Pose.from_matrix(world_from_cam_from_v1(frame.colmap_c2w))
        frames.append(
            Frame(
                id=f"{v1.name}/{frame.index:04d}",
                image=f"{IMAGES_DIR}/{v1.name}/{frame.image.name}",
                source_file=frame.file_name,
                source_index=frame.index,
                poses=poses,
                registered=frame.colmap_c2w is not None,
            )
        )
    return Trajectory(name=v1.name, metadata=v1.metadata, intrinsics=intrinsics, frames=frames)


def _recorded_distances(v1: V1Scene, scale_t_m: float) -> list[DistanceMatrix]:
    """v1's `trajectory_metrics` as matrices (rows and columns in v1's sorted order, incomplete ones skipped)."""
    named = {t.name: t.chamfer for t in v1.trajectories if t.chamfer}
    if not named:
        return []
    names = sorted(named)
    records = []
    for variant in CHAMFER_KEYS:
        skipped: dict[str, str] = {}
        for name in names:
            row = [named[name].get(ref, {}).get(variant) for ref in names]
            column = [named[ref].get(name, {}).get(variant) for ref in names]
            if any(value is None or not math.isfinite(value) for value in row + column):
                skipped[name] = "v1 recorded no finite distance for some pair with this trajectory"
        kept = [name for name in names if name not in skipped]
        if not kept:
            continue
        records.append(
            DistanceMatrix(
                variant=variant,
                pose_source=PoseSource.OPTIMIZED,
                k=V1_CHAMFER_K,
                scale_t_m=scale_t_m,
                scale_r_deg=V1_CHAMFER_SCALE_R_DEG,
                weight_t=V1_CHAMFER_WEIGHTS[0],
                weight_r=V1_CHAMFER_WEIGHTS[1],
                rows=kept,
                columns=kept,
                values=[[named[a][b][variant] for b in kept] for a in kept],
                skipped=skipped,
                computed_by="pivot_v1",
            )
        )
    return records


def _agreement(ours: list[DistanceMatrix], theirs: list[DistanceMatrix]) -> dict[str, float]:
    """Largest |v1 recorded - recomputed| per variant over the trajectories both matrices hold."""
    out: dict[str, float] = {}
    for recorded in theirs:
        match = next((m for m in ours if m.variant == recorded.variant and m.pose_source is PoseSource.OPTIMIZED), None)
        if match is None:
            continue
        index = {name: i for i, name in enumerate(match.rows)}
        differences = [
            abs(recorded.values[i][j] - match.values[index[a]][index[b]])
            for i, a in enumerate(recorded.rows)
            for j, b in enumerate(recorded.columns)
            if a in index and b in index
        ]
        if differences:
            out[recorded.variant] = max(differences)
    return out


def _v1_scale_t_m(v1: V1Scene, scene: Scene) -> float:
    """The s_t v1 used by default: its recorded `aabb_diagonal` (rounded to mm), else ours."""
    value = v1.recorded.get("aabb_diagonal")
    if isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value) and value > 0:
        return float(value)
    return scene_translation_scale_m(scene)


def _scalars(fields: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in fields.items() if v is None or isinstance(v, bool | int | float | str)}


def _consistency(v1: V1Scene) -> list[str]:
    """Counts v1 recorded that disagree with its frame lists."""
    warnings = []
    for t in v1.trajectories:
        unregistered = sum(f.colmap_c2w is None for f in t.frames)
        for key, actual in (("number_frames_in_traj", len(t.frames)), ("missing_colmap_frames", unregistered)):
            value = t.recorded.get(key)
            if isinstance(value, int | float) and value != actual:
                warnings.append(f"trajectory {t.name!r}: {key} is {value} but its frames say {actual}")
    frames = sum(len(t.frames) for t in v1.trajectories)
    registered = sum(f.colmap_c2w is not None for t in v1.trajectories for f in t.frames)
    for key, actual in (("total_frames_number", frames), ("colmap_reg_frames_number", registered)):
        value = v1.recorded.get(key)
        if isinstance(value, int | float) and value != actual:
            warnings.append(f"{key} is {value} but the frames say {actual}")
    return warnings


def convert_v1_scene(v1: V1Scene, name: str, origin: GeodeticOrigin | None = None) -> tuple[Scene, list[str]]:
    """The scene model of a v1 scene, with statistics and both Chamfer matrices; also the warnings."""
    warnings = _consistency(v1)
    provenance: dict[str, Any] = {
        "package": f"pivot-testbed {__version__}",
        "pivot_v1": {
            "source": str(v1.folder.resolve()),
            "scene_data_sha256": file_sha256(v1.file),
            "files": V1_FILES_DIR,
            "origin_known": origin is not None,
            "conventions": "v1: NED world, OpenGL camera axes, OpenCV principal point in the calibration; "
            "converted to ENU (same origin), OpenCV axes, COLMAP principal point",
            "scene": _scalars(v1.recorded),
            "trajectories": {t.name: t.recorded for t in v1.trajectories},
        },
        # What the stats stage reads for the scene table (as `pivot process` records it), as v1 recorded it.
        "sfm": {
            "sparse_points": v1.sparse_points,
            "mean_reprojection_error_px": v1.mean_reprojection_error_px,
            "mean_track_length": v1.mean_track_length,
        },
    }
    if origin is None:
        provenance["pivot_v1"]["origin_note"] = (
            "scene_data.json does not record the geodetic origin of v1's NED world; the origin stored is a "
            "placeholder (0, 0, 0): local geometry is exact, latitude / longitude are not"
        )
    scene = Scene(
        name=name,
        origin=origin or PLACEHOLDER_ORIGIN,
        trajectories=[_trajectory(t, v1.file) for t in v1.trajectories],
        provenance=provenance,
    )
    if not any(frame.registered for frame in scene.frames()):
        raise V1SceneError(f"{v1.file}: no frame has a colmap_pose_c2w (nothing was registered)")
    scene = with_distances(with_statistics(scene))
    recorded = _recorded_distances(v1, _v1_scale_t_m(v1, scene))
    agreement = _agreement(scene.distances, recorded)
    provenance = scene.provenance
    provenance["pivot_v1"]["chamfer"] = {
        "recorded_variants": [m.variant for m in recorded],
        "assumed_parameters": {
            "k": V1_CHAMFER_K,
            "scale_t_m": "recorded aabb_diagonal",
            "scale_r_deg": V1_CHAMFER_SCALE_R_DEG,
            "weights": list(V1_CHAMFER_WEIGHTS),
        },
        "max_abs_difference_from_recomputed": agreement,
    }
    if any(difference > 2e-3 for difference in agreement.values()):
        worst = max(agreement.values())
        warnings.append(
            f"v1's recorded Chamfer distances differ from the recomputed ones by up to {worst:.4f} (more than "
            "v1's rounding): v1 may have used other parameters (k, scene_diameter as s_t)"
        )
    provenance["pivot_v1"]["warnings"] = warnings
    out = scene.model_copy(update={"distances": [*scene.distances, *recorded], "provenance": provenance})
    return Scene.model_validate(out.model_dump()), warnings


def read_points_enu(path: Path) -> PointCloud:
    """A v1 point cloud (NED world) with its positions in the ENU world."""
    try:
        cloud = read_points_ply(path)
    except (FileNotFoundError, ValueError) as error:
        raise V1SceneError(f"{path}: {error}") from None
    return PointCloud(cloud.positions_m @ ENU_FROM_NED.T, cloud.colors_rgb)


def best_model(folder: Path) -> tuple[str, pycolmap.Reconstruction] | None:
    """The readable model of `PYCOLMAP_soft_prior/sparse/<n>` with the most registered images (lowest n on ties)."""
    sparse = folder / COLMAP_DIR / "sparse"
    if not sparse.is_dir():
        return None
    best: tuple[str, pycolmap.Reconstruction] | None = None
    for candidate in sorted((p for p in sparse.iterdir() if p.is_dir()), key=lambda p: (len(p.name), p.name)):
        try:
            model = pycolmap.Reconstruction(str(candidate))
        except Exception:  # pycolmap raises assorted types for a folder that holds no model
            continue
        if best is None or model.num_reg_images() > best[1].num_reg_images():
            best = (candidate.name, model)
    return best


def model_to_enu(model: pycolmap.Reconstruction) -> None:
    """Rotate a COLMAP model of v1's NED world into the ENU world (in place)."""
    model.transform(pycolmap.Sim3d(1.0, pycolmap.Rotation3d(ENU_FROM_NED), np.zeros(3)))


def model_agreement(model: pycolmap.Reconstruction, scene: Scene) -> dict[str, Any]:
    """How the (ENU) model's poses match the scene's optimized ones: largest centre and rotation differences."""
    poses = {}
    for image in model.images.values():
        if image.has_pose:
            cam_from_world = np.eye(4)
            cam_from_world[:3, :] = image.cam_from_world().matrix()
            poses[image.name] = invert_pose(cam_from_world)
    centre, angle, missing = 0.0, 0.0, []
    for frame in scene.frames():
        if not frame.registered:
            continue
        name = frame.image.removeprefix(f"{IMAGES_DIR}/")
        if name not in poses:
            missing.append(name)
            continue
        optimized = frame.poses[PoseSource.OPTIMIZED]
        centre = max(centre, float(np.linalg.norm(poses[name][:3, 3] - optimized.position_m)))
        angle = max(angle, float(geodesic_angle_deg(poses[name][:3, :3], optimized.rotation)))
    return {
        "registered_images": model.num_reg_images(),
        "max_centre_difference_m": centre,
        "max_rotation_difference_deg": angle,
        "registered_frames_not_in_model": len(missing),
    }


def _check_folders(source: Path, out: Path) -> None:
    source_abs, out_abs = source.resolve(), out.resolve()
    if source_abs == out_abs or out_abs in source_abs.parents:
        raise ValueError(f"{out}: the output would replace or contain the v1 scene {source}; choose another folder")


def import_v1_scene(
    v1_folder: str | Path,
    out: str | Path,
    *,
    name: str | None = None,
    origin: GeodeticOrigin | None = None,
    overwrite: bool = False,
) -> ImportResult:
    """Read, check and convert the v1 scene at `v1_folder` and write it as the scene folder `out`.

    Everything is read and checked before anything is written; `out` is built in a hidden sibling
    folder and renamed into place at the end, so a failed import leaves no `out`. An existing `out` is
    an error (`FileExistsError`) unless `overwrite`. `name` defaults to the v1 folder's name.
    """
    source, target = Path(v1_folder), Path(out)
    check_target(target, overwrite)
    _check_folders(source, target)
    v1 = read_v1_scene(source)
    cloud = None if v1.pointcloud is None else read_points_enu(v1.pointcloud)
    scene, warnings = convert_v1_scene(v1, name or source.resolve().name, origin)
    model = best_model(v1.folder)
    if (v1.folder / COLMAP_DIR).is_dir() and model is None:
        warnings.append(f"{v1.folder / COLMAP_DIR}: no readable COLMAP model under sparse/; none imported")
    update: dict[str, Any] = {"points": None if cloud is None else POINTS_FILE}
    provenance = scene.provenance
    if model is not None:
        index, reconstruction = model
        model_to_enu(reconstruction)
        update["sfm_model"] = f"{MODELS_DIR}/{index}"
        provenance["pivot_v1"]["sfm_model"] = {
            "source": f"{COLMAP_DIR}/sparse/{index}",
            **model_agreement(reconstruction, scene),
        }
    provenance["pivot_v1"]["warnings"] = warnings
    scene = Scene.model_validate(scene.model_copy(update={**update, "provenance": provenance}).model_dump())
    with staged_folder(target, overwrite) as staging:
        for trajectory, v1_trajectory in zip(scene.trajectories, v1.trajectories, strict=True):
            for frame, v1_frame in zip(trajectory.frames, v1_trajectory.frames, strict=True):
                link_or_copy(v1_frame.image, staging / frame.image)
        if cloud is not None:
            write_points_ply(staging / POINTS_FILE, cloud)
        if model is not None:
            model_dir = staging / MODELS_DIR / model[0]
            model_dir.mkdir(parents=True)
            model[1].write_binary(str(model_dir))
        kept = staging / V1_FILES_DIR
        kept.mkdir()
        shutil.copy2(v1.file, kept / SCENE_DATA_FILE)
        if v1.pointcloud is not None:
            link_or_copy(v1.pointcloud, kept / v1.pointcloud.relative_to(v1.folder))
        if (v1.folder / COLMAP_DIR).is_dir():
            shutil.copytree(v1.folder / COLMAP_DIR, kept / COLMAP_DIR, copy_function=link_or_copy)
        save_scene(scene, staging)
    return ImportResult(target, scene, tuple(warnings))
