"""`manifest.json`: everything needed to know what an export holds and to reproduce it.

The full condition, the roles and how they were chosen, the split settings (holdout, seed, max frames),
per-trajectory counts (train / seen / unseen / dropped / skipped / fallback), one record per frame of the
training and evaluation trajectories (split, pose sources actually used, fallback, image paths), the
normalization, the scene's name and the SHA-256 of its scene.json, the package version, and, where they
apply, the pose refit that gave the optimized poses (`pose_refit`), the similarity that brought the
evaluation poses into the training poses' frame (`eval_alignment`) and the one that brought the sparse points
into it (`points_alignment`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, SerializationInfo, SerializerFunctionWrapHandler, model_serializer

from pivot_testbed import __version__
from pivot_testbed.documents import read_document
from pivot_testbed.export.condition import ExportFormat, ExportOptions
from pivot_testbed.export.eval_cameras import COMPARISON, PoseSources
from pivot_testbed.export.layout import MANIFEST, ExportedFrame
from pivot_testbed.export.nerfstudio import NERFSTUDIO_FLAGS, CameraModelPlan
from pivot_testbed.export.normalization import Normalization
from pivot_testbed.export.split import FrameSplit, SplitPlan

SCHEMA_VERSION: Literal[1] = 1
KIND: Literal["pivot-export"] = "pivot-export"


@dataclass(frozen=True)
class SceneReference:
    name: str
    scene_json_sha256: str
    path: str
    """The scene folder as resolved when exporting."""


class _Record(BaseModel):
    model_config = ConfigDict(extra="forbid")


class PackageRecord(_Record):
    name: str
    version: str


class SceneRecord(_Record):
    """The scene exported: its name, the SHA-256 of its `scene.json` and its folder as resolved when exporting."""

    name: str
    scene_json_sha256: str
    path: str


class SplitRecord(_Record):
    holdout: dict[str, Any]
    seed: int
    max_frames: int | None
    max_unseen_frames: int | None = None
    """Absent from exports written before the evaluation budget per unseen trajectory."""
    drawn_over: str


class TrainingIntrinsics(_Record):
    model: str
    params: list[float]
    width: int
    height: int


class EvalIntrinsics(_Record):
    source: str
    model: str
    params: list[float]


class PointsRecord(_Record):
    source: str
    count: int
    file: str


class FrameRecord(_Record):
    """One frame of a training or evaluation trajectory: its split, the poses it used, its image files."""

    id: str
    trajectory: str
    split: FrameSplit
    pose_condition: str
    pose_sources: PoseSources | None
    fell_back: bool
    image: str | None
    """The exported image (relative to the export folder); None for a frame not exported."""
    captured_image: str | None
    source_image: str
    """The frame's image in the scene folder."""
    camera_model: str | None
    undistorted: bool


class NerfstudioRecord(_Record):
    dataparser_flags: list[str]
    note: str
    camera_models: dict[str, Any] | None


class ExportManifest(_Record):
    """`manifest.json` of an export (see the module docstring); `nerfstudio` only in a nerfstudio export."""

    schema_version: Literal[1]
    kind: Literal["pivot-export"]
    package: PackageRecord
    scene: SceneRecord
    format: ExportFormat
    condition: dict[str, Any]
    """`ExportCondition.as_dict`."""
    roles: dict[str, Any]
    split: SplitRecord
    counts: dict[str, dict[str, Any]]
    totals: dict[str, Any]
    normalization: dict[str, Any]
    intrinsics: dict[str, TrainingIntrinsics]
    eval_intrinsics: dict[str, EvalIntrinsics] = {}
    """Absent from exports written before evaluation cameras had intrinsics of their own."""
    images: dict[str, Any]
    """`downscales` and how many image files were linked, copied and written."""
    points: PointsRecord | None
    comparison: str
    files: dict[str, str]
    frames: list[FrameRecord]
    pose_refit: dict[str, Any] | None = None
    eval_alignment: dict[str, Any] | None = None
    points_alignment: dict[str, Any] | None = None
    """The similarity that moved the points from the optimized poses' frame onto the training poses'
    (`export.points_alignment`); None where they were not moved (OO, OM) or there are no points, and in
    exports written before points were moved."""
    nerfstudio: NerfstudioRecord | None = None

    @model_serializer(mode="wrap")
    def _without_absent_nerfstudio(self, handler: SerializerFunctionWrapHandler, info: SerializationInfo) -> Any:
        """A COLMAP export's manifest has no `nerfstudio` key (not `null`)."""
        out = handler(self)
        if self.nerfstudio is None:
            out.pop("nerfstudio", None)
        return out


def frame_records(plan: SplitPlan, exported: Mapping[str, ExportedFrame]) -> list[FrameRecord]:
    """One record per frame of the training and evaluation trajectories, in scene order."""
    records = []
    for planned in plan.frames:
        written = exported.get(planned.frame.id)
        records.append(
            FrameRecord(
                id=planned.frame.id,
                trajectory=planned.frame.trajectory_name,
                split=planned.split,
                pose_condition=planned.condition.code,
                pose_sources=None
                if planned.pose is None
                else PoseSources(translation=planned.pose.translation_source, rotation=planned.pose.rotation_source),
                fell_back=planned.fell_back,
                image=None if written is None else written.image,
                captured_image=None if written is None else written.captured_image,
                source_image=planned.frame.image,
                camera_model=None if written is None else written.image_intrinsics.model.value,
                undistorted=written is not None and written.undistorted,
            )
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
    points_alignment: Mapping[str, Any] | None = None,
) -> ExportManifest:
    """Assemble the manifest; `images` counts how the image files were placed (linked, copied, written)."""
    counts = plan.counts()
    totals = {key: sum(getattr(c, key) for c in counts.values()) for key in ("frames", "fallback")}
    totals.update({split.value: sum(getattr(c, split.value) for c in counts.values()) for split in FrameSplit})
    roles = options.roles
    nerfstudio = None
    if options.format is ExportFormat.NERFSTUDIO:
        nerfstudio = NerfstudioRecord(
            dataparser_flags=list(NERFSTUDIO_FLAGS),
            note="poses are already normalized; switch the dataparser's own orientation, centring and scaling off",
            camera_models=None if camera_models is None else camera_models.as_dict(),
        )
    return ExportManifest(
        schema_version=SCHEMA_VERSION,
        kind=KIND,
        package=PackageRecord(name="pivot-testbed", version=__version__),
        scene=SceneRecord(name=scene.name, scene_json_sha256=scene.scene_json_sha256, path=scene.path),
        format=options.format,
        condition=options.condition.as_dict(),
        roles=plan.roles.as_dict(),
        split=SplitRecord(
            holdout=roles.holdout.as_dict(),
            seed=roles.seed,
            max_frames=roles.max_frames,
            max_unseen_frames=roles.max_unseen_frames,
            drawn_over="the frames usable under the condition (after max_frames)",
        ),
        counts={name: c.as_dict() for name, c in counts.items()},
        totals=totals,
        normalization={**normalization.as_dict(), "origin": normalization_origin},
        intrinsics={
            name: TrainingIntrinsics(model=i.model.value, params=list(i.params), width=i.width, height=i.height)
            for name, i in plan.intrinsics.items()
        },
        eval_intrinsics={
            name: EvalIntrinsics(source=i.source.value, model=i.model.value, params=list(i.params))
            for name, i in plan.eval_intrinsics.items()
        },
        images={"downscales": list(options.downscales), **images},
        points=None if points is None else PointsRecord.model_validate(dict(points)),
        comparison=COMPARISON,
        files=dict(files),
        frames=frame_records(plan, {f.id: f for f in frames}),
        pose_refit=None if pose_refit is None else dict(pose_refit),
        eval_alignment=None if plan.eval_alignment is None else plan.eval_alignment.as_dict(),
        points_alignment=None if points_alignment is None else dict(points_alignment),
        nerfstudio=nerfstudio,
    )


def read_manifest(export_dir: Path) -> ExportManifest:
    """The manifest of the export in `export_dir`; a `DocumentError` names the file and each problem's JSON path."""
    return read_document(export_dir / MANIFEST, ExportManifest)
