"""`export_scene`: a processed scene -> what a reconstruction method reads, under one condition.

Steps: with `PoseFit.MATCHED` and non-optimized intrinsics, swap the scene's optimized poses and points for
those refit with the intrinsics held fixed (`sfm.refit`, cached; recorded in the manifest as `pose_refit`),
split the frames under the condition (`split`), take or compute the benchmark's normalization
(`normalization`), bring the sparse points into the training cameras' frame where those are not the optimized
ones (`points_alignment`), decide how nerfstudio holds the camera models (`nerfstudio.plan_camera_models`), then
write into a staging folder (`staging`) the images, the format's files (`transforms.json` +
`sparse_pc.ply`, or `sparse/0/`), `eval_cameras.json` and `manifest.json`, and rename it into place.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pydantic import BaseModel

from pivot_testbed import jsonio
from pivot_testbed.documents import dump_document
from pivot_testbed.export.colmap import write_colmap_model
from pivot_testbed.export.condition import ExportCondition, ExportFormat, ExportOptions
from pivot_testbed.export.eval_cameras import eval_cameras_document
from pivot_testbed.export.images import Placement, image_size, link_or_copy, write_downscaled
from pivot_testbed.export.layout import (
    COLMAP_MODEL,
    EVAL_CAMERAS,
    IMAGES,
    MANIFEST,
    SPARSE_PLY,
    TRANSFORMS,
    ExportedFrame,
    ExportPoints,
    downscaled_path,
    image_name,
)
from pivot_testbed.export.manifest import SceneReference, manifest_document
from pivot_testbed.export.nerfstudio import CameraModelPlan, plan_camera_models, transforms_document
from pivot_testbed.export.normalization import Normalization, compute_normalization
from pivot_testbed.export.points_alignment import PointsAlignment, points_alignment
from pivot_testbed.export.split import FrameSplit, SplitPlan, plan_split
from pivot_testbed.export.undistort import Undistortion, undistort_image, undistortion_for
from pivot_testbed.fsutil import check_output_folder, check_target, file_sha256, staged_folder
from pivot_testbed.scene.enums import CameraModel
from pivot_testbed.scene.io import frame_image_paths, load_scene, scene_file, scene_file_path
from pivot_testbed.scene.model import Intrinsics, Scene
from pivot_testbed.scene.points import PointCloud, read_points_ply, write_points_ply
from pivot_testbed.sfm.refit import SceneRefit, refit_scene_poses, with_refit_poses


@dataclass(frozen=True)
class ExportResult:
    """What was written, for callers and the command line."""

    out: Path
    plan: SplitPlan
    normalization: Normalization
    normalization_origin: str
    """`computed` (from the scene and the training trajectories) or `given`."""
    camera_models: CameraModelPlan | None
    """nerfstudio only."""
    frames: tuple[ExportedFrame, ...]
    manifest: dict[str, Any]


def undistortion_key(trajectory: str, intrinsics: Intrinsics) -> str:
    """Undistortions are per trajectory and intrinsics source (evaluation cameras may use other intrinsics)."""
    return f"{trajectory}/{intrinsics.source.value}"


def _exported_frames(
    plan: SplitPlan, normalization: Normalization, undistort: bool, images: dict[str, Path]
) -> tuple[list[ExportedFrame], dict[str, Undistortion]]:
    """The exported frames (with poses in the export's world) and the undistortion of each affected trajectory.

    With `undistort`, every frame whose camera has a distortion model gets an undistorted PINHOLE copy for
    the method to read; evaluation frames keep their captured image as well.
    """
    undistortions: dict[str, Undistortion] = {}
    frames = []
    for planned in plan.exported:
        frame, pose = planned.frame, planned.pose
        assert pose is not None  # exported frames always have a pose
        name = frame.trajectory_name
        intrinsics = plan.intrinsics_of(planned)
        width, height = image_size(images[frame.id])
        if (width, height) != (intrinsics.width, intrinsics.height):
            raise ValueError(
                f"frame {frame.id}: image {frame.image} is {width}x{height} but its "
                f"{intrinsics.source.value} intrinsics are {intrinsics.width}x{intrinsics.height}"
            )
        undistorted = undistort and intrinsics.model not in (CameraModel.SIMPLE_PINHOLE, CameraModel.PINHOLE)
        key = undistortion_key(name, intrinsics)
        if undistorted and key not in undistortions:
            undistortions[key] = undistortion_for(intrinsics)
        captured = f"{IMAGES}/{image_name(frame)}"
        frames.append(
            ExportedFrame(
                id=frame.id,
                trajectory=name,
                split=planned.split,
                image=f"{IMAGES}/{image_name(frame, undistorted=True)}" if undistorted else captured,
                captured_image=None if undistorted and planned.split is FrameSplit.TRAIN else captured,
                source_image=frame.image,
                export_from_cam=normalization.pose_to_export(pose.world_from_cam),
                translation_source=pose.translation_source,
                rotation_source=pose.rotation_source,
                fell_back=planned.fell_back,
                intrinsics=intrinsics,
                image_intrinsics=undistortions[key].pinhole if undistorted else intrinsics,
                undistorted=undistorted,
            )
        )
    return frames, undistortions


def _write_images(
    staging: Path,
    frames: list[ExportedFrame],
    undistortions: dict[str, Undistortion],
    images: dict[str, Path],
    downscales: tuple[int, ...],
) -> dict[str, int]:
    """Link (else copy) the captured images, write the undistorted copies and every downscale.

    `images` holds each frame's captured image resolved inside the scene folder (`frame_image_paths`), so what is
    linked is the file itself, never a symlink.
    """
    placements: Counter[str] = Counter()
    for frame in frames:
        source = images[frame.id]
        written = []
        if frame.captured_image is not None:
            placements[link_or_copy(source, staging / frame.captured_image).value] += 1
            written.append(frame.captured_image)
        if frame.undistorted:
            undistortion = undistortions[undistortion_key(frame.trajectory, frame.intrinsics)]
            undistort_image(source, staging / frame.image, undistortion)
            placements[Placement.WRITTEN.value] += 1
            written.append(frame.image)
        for image in written:
            for factor in downscales:
                write_downscaled(staging / image, staging / downscaled_path(image, factor), factor, source)
    return {p.value: placements[p.value] for p in Placement}


def _points(
    scene: Scene,
    scene_dir: Path,
    plan: SplitPlan,
    condition: ExportCondition,
    normalization: Normalization,
    refit: SceneRefit | None,
) -> tuple[ExportPoints, PointsAlignment | None] | None:
    """The scene's (or the refit's) sparse points in the export's world, moved by `points_alignment` if it applies."""
    points_file = scene_file_path(scene, scene_dir, "points")
    if points_file is None:
        return None
    cloud = read_points_ply(points_file) if refit is None else refit.points
    alignment = points_alignment(scene.name, plan, condition)
    positions_m = cloud.positions_m
    if alignment is not None:
        positions_m = alignment.condition_from_optimized.apply_points(positions_m)
    return ExportPoints(normalization.points_to_export(positions_m), cloud.colors_rgb), alignment


def _dump(path: Path, document: dict[str, Any]) -> None:
    path.write_text(jsonio.dumps(document, f"{path.name} of the export", indent=1) + "\n", encoding="utf-8")


def _dump_model(path: Path, document: BaseModel) -> None:
    path.write_text(dump_document(document, f"{path.name} of the export", indent=1), encoding="utf-8")


def export_scene(
    scene_path: str | Path,
    out: str | Path,
    options: ExportOptions,
    normalization: Normalization | None = None,
    overwrite: bool = False,
) -> ExportResult:
    """Export the scene at `scene_path` (folder or scene.json) into the new folder `out` under `options`.

    `normalization` is reused as given (pass the same one to every condition of a benchmark); None computes
    it from the training trajectories with the default reference condition (`compute_normalization`),
    which gives the same result for every condition with the same training trajectories.
    Raises ValueError / FileExistsError / FileNotFoundError with a one-line message for bad input.
    """
    out = Path(out)
    file = scene_file(scene_path)
    scene = load_scene(file)
    scene_dir = file.parent
    check_target(out, overwrite)
    check_output_folder(out, [("scene folder", scene_dir)], (MANIFEST,), "pivot export")
    refit = None
    if options.condition.refits_poses:
        refit = refit_scene_poses(scene, scene_dir, options.condition.intrinsics)
        scene = with_refit_poses(scene, refit)
    plan = plan_split(scene, options.condition, options.roles)
    origin = "given" if normalization is not None else "computed"
    if normalization is None:
        normalization = compute_normalization(scene, plan.roles.train)
    nerfstudio = options.format is ExportFormat.NERFSTUDIO
    camera_models = plan_camera_models(plan, options.mixed_models) if nerfstudio else None
    undistort = camera_models is not None and camera_models.undistort
    images = frame_image_paths(scene, scene_dir, (p.frame for p in plan.exported))
    frames, undistortions = _exported_frames(plan, normalization, undistort, images)
    placed = _points(scene, scene_dir, plan, options.condition, normalization, refit)
    points, alignment = (None, None) if placed is None else placed
    with staged_folder(out, overwrite) as staging:
        placements = _write_images(staging, frames, undistortions, images, options.downscales)
        files = {"images": IMAGES, "eval_cameras": EVAL_CAMERAS, "manifest": MANIFEST}
        points_record: dict[str, Any] | None = None
        if nerfstudio:
            assert camera_models is not None
            ply_file = None
            if points is not None:
                # PointCloud's positions here are export coordinates, not metres (same PLY layout).
                write_points_ply(staging / SPARSE_PLY, PointCloud(points.xyz, points.colors_rgb))
                source = scene.points if refit is None else "pose refit (manifest pose_refit)"
                points_record = {"source": source, "count": len(points), "file": SPARSE_PLY}
                ply_file = SPARSE_PLY
            _dump(staging / TRANSFORMS, transforms_document(frames, normalization, camera_models, ply_file))
            files["transforms"] = TRANSFORMS
        else:
            write_colmap_model(staging / COLMAP_MODEL, frames, points)
            files["colmap_model"] = COLMAP_MODEL
            if points is not None:
                points_record = {
                    "source": scene.points if refit is None else "pose refit (manifest pose_refit)",
                    "count": len(points),
                    "file": f"{COLMAP_MODEL}/points3D.bin",
                }
        _dump_model(
            staging / EVAL_CAMERAS,
            eval_cameras_document(frames, options.downscales, scene.name, options.condition.as_dict()),
        )
        manifest = manifest_document(
            scene=SceneReference(scene.name, file_sha256(file), str(scene_dir.resolve())),
            options=options,
            plan=plan,
            normalization=normalization,
            normalization_origin=origin,
            frames=frames,
            images=placements,
            points=points_record,
            camera_models=camera_models,
            files=files,
            pose_refit=None if refit is None else refit.record(),
            points_alignment=None if alignment is None else alignment.as_dict(),
        )
        _dump_model(staging / MANIFEST, manifest)
    return ExportResult(
        out, plan, normalization, origin, camera_models, tuple(frames), manifest.model_dump(mode="json")
    )
