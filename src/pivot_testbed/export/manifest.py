"""`manifest.json`: everything needed to know what an export holds and to reproduce it.

The full condition, the roles and how they were chosen, the split settings (holdout, seed, max frames),
per-trajectory counts (train / seen / unseen / dropped / skipped / fallback), one record per frame of the
training and evaluation trajectories (split, pose sources actually used, fallback, image paths), the
normalization, the scene's name and the SHA-256 of its scene.json, the package version, and, where they
apply, the pose refit that gave the optimized poses (`pose_refit`) and the similarity that brought the
evaluation poses into the training poses' frame (`eval_alignment`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from pivot_testbed import __version__
from pivot_testbed.export.condition import ExportFormat, ExportOptions
from pivot_testbed.export.eval_cameras import COMPARISON
from pivot_testbed.export.layout import ExportedFrame
from pivot_testbed.export.nerfstudio import NERFSTUDIO_FLAGS, CameraModelPlan
from pivot_testbed.export.normalization import Normalization
from pivot_testbed.export.split import FrameSplit, SplitPlan

SCHEMA_VERSION = 1


@dataclass(frozen=True)
class SceneReference:
    name: str
    scene_json_sha256: str
    path: str
    """The scene folder as resolved when exporting."""


def frame_records(plan: SplitPlan, exported: Mapping[str, ExportedFrame]) -> list[dict[str, Any]]:
    """One record per frame of the training and evaluation trajectories, in scene order."""
    records = []
    for planned in plan.frames:
        written = exported.get(planned.frame.id)
        records.append(
            {
                "id": planned.frame.id,
                "trajectory": planned.frame.trajectory_name,
                "split": planned.split.value,
                "pose_condition": planned.condition.code,
                "pose_sources": None
                if planned.pose is None
                else {
                    "translation": planned.pose.translation_source.value,
                    "rotation": planned.pose.rotation_source.value,
                },
                "fell_back": planned.fell_back,
                "image": None if written is None else written.image,
                "captured_image": None if written is None else written.captured_image,
                "source_image": planned.frame.image,
                "camera_model": None if written is None else written.image_intrinsics.model.value,
                "undistorted": written is not None and written.undistorted,
            }
        )
    return records


def manifest_document(
    *,
    scene: SceneReference,
    options: ExportOptions,
    plan: SplitPlan,
    normalization: Normalization,
    normalization_origin: str,
    frames: Sequence[ExportedFrame],
    images: Mapping[str, int],
    points: Mapping[str, Any] | None,
    camera_models: CameraModelPlan | None,
    files: Mapping[str, str],
    pose_refit: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """Assemble the manifest; `images` counts how the image files were placed (linked, copied, written)."""
    counts = plan.counts()
    totals = {key: sum(getattr(c, key) for c in counts.values()) for key in ("frames", "fallback")}
    totals.update({split.value: sum(getattr(c, split.value) for c in counts.values()) for split in FrameSplit})
    roles = options.roles
    document: dict[str, Any] = {
        "schema_version": SCHEMA_VERSION,
        "kind": "pivot-export",
        "package": {"name": "pivot-testbed", "version": __version__},
        "scene": {"name": scene.name, "scene_json_sha256": scene.scene_json_sha256, "path": scene.path},
        "format": options.format.value,
        "condition": options.condition.as_dict(),
        "roles": plan.roles.as_dict(),
        "split": {
            "holdout": roles.holdout.as_dict(),
            "seed": roles.seed,
            "max_frames": roles.max_frames,
            "max_unseen_frames": roles.max_unseen_frames,
            "drawn_over": "the frames usable under the condition (after max_frames)",
        },
        "counts": {name: c.as_dict() for name, c in counts.items()},
        "totals": totals,
        "normalization": {**normalization.as_dict(), "origin": normalization_origin},
        "intrinsics": {
            name: {"model": i.model.value, "params": list(i.params), "width": i.width, "height": i.height}
            for name, i in plan.intrinsics.items()
        },
        "eval_intrinsics": {
            name: {"source": i.source.value, "model": i.model.value, "params": list(i.params)}
            for name, i in plan.eval_intrinsics.items()
        },
        "images": {"downscales": list(options.downscales), **images},
        "points": points,
        "comparison": COMPARISON,
        "files": dict(files),
        "frames": frame_records(plan, {f.id: f for f in frames}),
        "pose_refit": None if pose_refit is None else dict(pose_refit),
        "eval_alignment": None if plan.eval_alignment is None else plan.eval_alignment.as_dict(),
    }
    if options.format is ExportFormat.NERFSTUDIO:
        document["nerfstudio"] = {
            "dataparser_flags": list(NERFSTUDIO_FLAGS),
            "note": "poses are already normalized; switch the dataparser's own orientation, centring and scaling off",
            "camera_models": None if camera_models is None else camera_models.as_dict(),
        }
    return document
