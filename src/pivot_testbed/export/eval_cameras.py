"""`eval_cameras.json`: the cameras every method renders and is scored on, whatever format it read.

Each evaluation frame (seen = held out of a training trajectory, unseen = from an evaluation trajectory)
is listed with its intrinsics (COLMAP model, params, width, height), its pose in the export's normalized
world both as `world_from_cam` (OpenCV camera axes) and as nerfstudio's `transform_matrix` (OpenGL axes),
and the ground-truth image: the captured image, the same pixels in every condition.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    ValidationInfo,
    WithJsonSchema,
    field_validator,
    model_validator,
)

from pivot_testbed.export.images import downscaled_intrinsics
from pivot_testbed.export.layout import ExportedFrame, downscaled_path
from pivot_testbed.export.normalization import DEFINITION
from pivot_testbed.geometry.frames import opengl_from_opencv_pose
from pivot_testbed.scene.enums import CameraModel, IntrinsicsSource, PoseSource
from pivot_testbed.scene.model import Intrinsics, check_rotation

SCHEMA_VERSION: Literal[1] = 1
COMPARISON = (
    "Render every camera with its pose, at its intrinsics (the COLMAP model including its distortion) and its "
    "width x height, and compare the rendering pixel-to-pixel with the captured image at `image`. Ground-truth "
    "images are never undistorted or resampled per condition, so every condition is scored against the same "
    "pixels; a method that renders only pinhole images must apply the camera's distortion to its rendering "
    "before the comparison. `downscaled[n]` is the captured image reduced by n (n x n box average after "
    "cutting w mod n, h mod n pixels at the right and bottom) with fx, fy, cx, cy divided by n."
)
AXES = {
    "world": DEFINITION,
    "world_from_cam": "camera-to-world, OpenCV camera axes (x right, y down, z forward)",
    "transform_matrix": "camera-to-world, OpenGL camera axes (x right, y up, z back): nerfstudio's transform_matrix",
}


Role = Literal["seen", "unseen"]
"""Evaluation roles: held out of a training trajectory, or from a trajectory that does not train."""
CAMERA_ID_PATTERN = r"^(?!\.{1,2}/)[A-Za-z0-9_.-]+/[0-9]+$"
"""`<trajectory>/<index>`, the trajectory not `.` or `..`: safe as a relative render path. Python's `re` and
JSON Schema's ECMA-262 regular expressions read it alike (it is the schema's `pattern` of `id`)."""
OUTSIDE_PATTERN = r"(^/|(^|/)\.\.(/|$))"
"""An absolute path or one with a `..` part: what an image path may not match (also in the JSON Schema)."""


class _Record(BaseModel):
    model_config = ConfigDict(extra="forbid")


def _rigid(rows: list[list[float]]) -> list[list[float]]:
    """A rigid (4, 4) camera-to-world matrix, or a ValueError saying what is wrong with it."""
    matrix = np.asarray(rows, dtype=np.float64)
    if matrix.shape != (4, 4):
        raise ValueError(f"expected a 4x4 matrix, got shape {matrix.shape}")
    if not np.all(np.isfinite(matrix)):
        raise ValueError("matrix has a non-finite entry")
    if not np.allclose(matrix[3], [0.0, 0.0, 0.0, 1.0], atol=1e-9):
        raise ValueError(f"last row must be [0, 0, 0, 1], got {matrix[3].tolist()}")
    check_rotation(matrix[:3, :3])
    return rows


_ROW_SCHEMA = {"type": "array", "items": {"type": "number"}, "minItems": 4, "maxItems": 4}
RigidPose = Annotated[
    list[list[float]],
    AfterValidator(_rigid),
    WithJsonSchema({"type": "array", "items": _ROW_SCHEMA, "minItems": 4, "maxItems": 4}),
]
"""A 4x4 camera-to-world matrix (rows), rotation orthonormal, last row [0, 0, 0, 1] (the schema says 4x4)."""


def _inside_export(path: str) -> str:
    if re.search(OUTSIDE_PATTERN, path):
        raise ValueError("must be a path inside the export folder")
    return path


ExportPath = Annotated[
    str, Field(min_length=1, json_schema_extra={"not": {"pattern": OUTSIDE_PATTERN}}), AfterValidator(_inside_export)
]
"""A file of the export, relative to the export folder (POSIX); not absolute, no `..`."""


def _checked_intrinsics(record: CameraIntrinsics | DownscaledCamera) -> None:
    """The parameter count and focal lengths, as `scene.model.Intrinsics` checks them."""
    try:
        Intrinsics(
            model=record.model, params=record.params, width=record.width, height=record.height, source=record.source
        )
    except ValidationError as error:
        raise ValueError("; ".join(e["msg"].removeprefix("Value error, ") for e in error.errors())) from None


class CameraIntrinsics(_Record):
    """A camera's intrinsics: COLMAP model and parameters (distortion included), image size, source."""

    model: CameraModel
    params: list[float]
    width: int = Field(gt=0)
    height: int = Field(gt=0)
    source: IntrinsicsSource

    @model_validator(mode="after")
    def _consistent(self) -> CameraIntrinsics:
        _checked_intrinsics(self)
        return self

    @classmethod
    def of(cls, intrinsics: Intrinsics) -> CameraIntrinsics:
        return cls(
            model=intrinsics.model,
            params=list(intrinsics.params),
            width=intrinsics.width,
            height=intrinsics.height,
            source=intrinsics.source,
        )

    def as_intrinsics(self) -> Intrinsics:
        return Intrinsics(
            model=self.model, params=self.params, width=self.width, height=self.height, source=self.source
        )


class DownscaledCamera(_Record):
    """The captured image reduced by n (`downscaled[n]`) and the intrinsics that go with it."""

    image: ExportPath
    model: CameraModel
    params: list[float]
    width: int = Field(gt=0)
    height: int = Field(gt=0)
    source: IntrinsicsSource

    @model_validator(mode="after")
    def _consistent(self) -> DownscaledCamera:
        _checked_intrinsics(self)
        return self


class PoseSources(_Record):
    """Which pose source gave the camera's translation and which its rotation."""

    translation: PoseSource
    rotation: PoseSource


class EvalCameraRecord(_Record):
    """One evaluation camera: render it at `intrinsics` from its pose, compare with `image`."""

    id: str = Field(json_schema_extra={"pattern": CAMERA_ID_PATTERN})
    """Frame id `<trajectory>/<index>`; a method writes its render to `<id>.png`."""
    trajectory: str
    role: Role
    image: ExportPath
    """The captured image."""
    intrinsics: CameraIntrinsics
    world_from_cam: RigidPose
    """Camera-to-world in the export's normalized world, OpenCV camera axes."""
    transform_matrix: RigidPose
    """The same pose with OpenGL camera axes (nerfstudio's `transform_matrix`)."""
    pose_sources: PoseSources
    fell_back: bool
    downscaled: dict[str, DownscaledCamera]

    @field_validator("id")
    @classmethod
    def _relative_id(cls, value: str) -> str:
        if re.match(CAMERA_ID_PATTERN, value) is None:
            raise ValueError("expected '<trajectory>/<index>'")
        return value

    @field_validator("trajectory")
    @classmethod
    def _trajectory_of_id(cls, value: str, info: ValidationInfo) -> str:
        camera_id = info.data.get("id")  # absent when the id itself was refused
        if camera_id is not None and camera_id.rsplit("/", 1)[0] != value:
            raise ValueError(f"{value!r} does not match the id {camera_id!r}")
        return value


class EvalCamerasDocument(_Record):
    """`eval_cameras.json`: the cameras every method renders and is scored on (see the module docstring)."""

    schema_version: Literal[1]
    scene: str
    condition: dict[str, Any]
    """The export's condition (`ExportCondition.as_dict`), as in the manifest."""
    axes: dict[str, str]
    comparison: str
    cameras: list[EvalCameraRecord]

    @field_validator("cameras")
    @classmethod
    def _unique_ids(cls, cameras: list[EvalCameraRecord]) -> list[EvalCameraRecord]:
        first: dict[str, int] = {}
        for index, camera in enumerate(cameras):
            if camera.id in first:
                raise ValueError(f"id {camera.id!r} appears twice (cameras[{first[camera.id]}] and cameras[{index}])")
            first[camera.id] = index
        return cameras


def camera_named(document: Any, loc: tuple[int | str, ...]) -> str:
    """` (camera 'x/0003')` for a location inside a camera record, else '' (for `read_document`)."""
    try:
        if loc[:1] == ("cameras",) and isinstance(loc[1], int):
            camera_id = document["cameras"][loc[1]]["id"]
            if isinstance(camera_id, str):
                return f" (camera {camera_id!r})"
    except (IndexError, KeyError, TypeError):
        pass
    return ""


def eval_cameras_document(
    frames: Sequence[ExportedFrame], downscales: Sequence[int], scene: str, condition: dict[str, Any]
) -> EvalCamerasDocument:
    """The document for the evaluation frames among `frames`, of the export of `scene` under `condition`."""
    cameras = []
    for frame in frames:
        if not frame.split.is_eval:
            continue
        assert frame.captured_image is not None  # evaluation frames always keep their capture
        cameras.append(
            EvalCameraRecord(
                id=frame.id,
                trajectory=frame.trajectory,
                role=frame.split.value,
                image=frame.captured_image,
                intrinsics=CameraIntrinsics.of(frame.intrinsics),
                world_from_cam=frame.export_from_cam.tolist(),
                transform_matrix=opengl_from_opencv_pose(frame.export_from_cam).tolist(),
                pose_sources=PoseSources(translation=frame.translation_source, rotation=frame.rotation_source),
                fell_back=frame.fell_back,
                downscaled={
                    str(n): DownscaledCamera(
                        image=downscaled_path(frame.captured_image, n),
                        **CameraIntrinsics.of(downscaled_intrinsics(frame.intrinsics, n)).model_dump(),
                    )
                    for n in downscales
                },
            )
        )
    return EvalCamerasDocument(
        schema_version=SCHEMA_VERSION,
        scene=scene,
        condition=condition,
        axes=AXES,
        comparison=COMPARISON,
        cameras=cameras,
    )
