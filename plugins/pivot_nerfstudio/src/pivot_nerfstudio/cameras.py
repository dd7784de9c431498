"""Cameras of a `pivot export` in nerfstudio's terms, from `transforms.json` frames or `eval_cameras.json`.

Conventions (those of the export, which nerfstudio shares): `camera_to_world` is camera-to-world with
OpenGL camera axes (x right, y up, z back) in the export's normalized world; intrinsics are pixels with
the centre of the top-left pixel at (0.5, 0.5); distortion is nerfstudio's six parameters
`[k1, k2, k3, k4, p1, p2]`. A perspective camera's distortion is Brown's (radial k1..k4 on r^2..r^8,
tangential p1, p2), a fisheye camera's is OpenCV's fisheye model (Kannala-Brandt k1..k4), which is what
nerfstudio's ray generation computes for `CameraType.FISHEYE` (Brown radial terms on equidistant
coordinates) and what its full-image datamanager undistorts with `cv2.fisheye`.

This package runs in the nerfstudio environment, which does not have `pivot_testbed`; the COLMAP ->
nerfstudio mapping of `from_colmap` mirrors `pivot_testbed.export.nerfstudio.nerfstudio_camera`, and the
tests check that both give the same cameras.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import torch
from nerfstudio.cameras.cameras import Cameras, CameraType

NERFSTUDIO_MODELS = {
    "PINHOLE": CameraType.PERSPECTIVE,
    "OPENCV": CameraType.PERSPECTIVE,
    "OPENCV_FISHEYE": CameraType.FISHEYE,
}
"""The `camera_model` values a pivot export writes into transforms.json, and nerfstudio's camera type of each."""
DISTORTION_KEYS = ("k1", "k2", "k3", "k4", "p1", "p2")
"""transforms.json's distortion keys, in the order of nerfstudio's `distortion_params`."""


class ExportError(ValueError):
    """The export does not hold what is needed; the message names the file, the frame and the field."""


@dataclass(frozen=True)
class CameraRecord:
    """One camera: pose, camera type, intrinsics (pixels) and distortion, as nerfstudio takes them."""

    camera_to_world: tuple[tuple[float, ...], ...]
    """(3, 4) camera-to-world, OpenGL camera axes, the export's world."""
    camera_type: CameraType
    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int
    distortion: tuple[float, float, float, float, float, float]
    """`[k1, k2, k3, k4, p1, p2]`."""

    def downscaled(self, factor: int) -> CameraRecord:
        """The camera of the image reduced by `factor` as the export writes it (`images_<factor>/`):
        floor(w / factor) x floor(h / factor), focal lengths and principal point divided by `factor`."""
        return CameraRecord(
            self.camera_to_world,
            self.camera_type,
            self.fx / factor,
            self.fy / factor,
            self.cx / factor,
            self.cy / factor,
            self.width // factor,
            self.height // factor,
            self.distortion,
        )


def _pose(matrix: Any, where: str) -> tuple[tuple[float, ...], ...]:
    rows = torch.as_tensor(matrix, dtype=torch.float64)
    if rows.shape not in ((4, 4), (3, 4)):
        raise ExportError(f"{where}: expected a 4x4 camera-to-world matrix, got shape {tuple(rows.shape)}")
    return tuple(tuple(float(v) for v in row) for row in rows[:3].tolist())


def from_transforms_frame(frame: Mapping[str, Any], file_camera_model: str, where: str) -> CameraRecord:
    """The camera of one `transforms.json` frame; `file_camera_model` is the file's (`PER_FRAME`: the frame's)."""
    model = frame.get("camera_model", file_camera_model)
    if model not in NERFSTUDIO_MODELS:
        raise ExportError(
            f"{where}: camera_model {model!r} is not one a pivot export writes ({', '.join(NERFSTUDIO_MODELS)})"
        )
    missing = [key for key in ("transform_matrix", "fl_x", "fl_y", "cx", "cy", "w", "h") if key not in frame]
    if missing:
        raise ExportError(f"{where}: missing {', '.join(missing)} (a pivot export writes them for every frame)")
    k1, k2, k3, k4, p1, p2 = (float(frame.get(key, 0.0)) for key in DISTORTION_KEYS)
    camera_type = NERFSTUDIO_MODELS[model]
    if camera_type is CameraType.FISHEYE and (p1, p2) != (0.0, 0.0):
        raise ExportError(f"{where}: an OPENCV_FISHEYE camera has no tangential distortion, got p1={p1}, p2={p2}")
    return CameraRecord(
        _pose(frame["transform_matrix"], f"{where}.transform_matrix"),
        camera_type,
        float(frame["fl_x"]),
        float(frame["fl_y"]),
        float(frame["cx"]),
        float(frame["cy"]),
        int(frame["w"]),
        int(frame["h"]),
        (k1, k2, k3, k4, p1, p2),
    )


def _colmap_distortion(model: str, extra: Sequence[float], where: str) -> tuple[CameraType, list[float]]:
    """nerfstudio's camera type and `[k1, k2, k3, k4, p1, p2]` for the COLMAP parameters after fx fy cx cy."""
    if model in ("SIMPLE_PINHOLE", "PINHOLE"):
        return CameraType.PERSPECTIVE, [0.0] * 6
    if model in ("SIMPLE_RADIAL", "RADIAL"):
        return CameraType.PERSPECTIVE, [*extra, *[0.0] * (6 - len(extra))]
    if model == "OPENCV":
        k1, k2, p1, p2 = extra
        return CameraType.PERSPECTIVE, [k1, k2, 0.0, 0.0, p1, p2]
    if model == "FULL_OPENCV":
        k1, k2, p1, p2, k3, k4, k5, k6 = extra
        if (k4, k5, k6) != (0.0, 0.0, 0.0):
            raise ExportError(f"{where}: FULL_OPENCV with rational terms k4, k5, k6 has no nerfstudio equivalent")
        return CameraType.PERSPECTIVE, [k1, k2, k3, 0.0, p1, p2]
    if model == "OPENCV_FISHEYE":
        return CameraType.FISHEYE, [*extra, 0.0, 0.0]
    raise ExportError(f"{where}: COLMAP camera model {model!r} has no nerfstudio camera type")


_FOCAL_COUNT = {"SIMPLE_PINHOLE": 1, "SIMPLE_RADIAL": 1, "RADIAL": 1}
_PARAM_COUNT = {
    "SIMPLE_PINHOLE": 3,
    "PINHOLE": 4,
    "SIMPLE_RADIAL": 4,
    "RADIAL": 5,
    "OPENCV": 8,
    "FULL_OPENCV": 12,
    "OPENCV_FISHEYE": 8,
}


def from_colmap(intrinsics: Mapping[str, Any], camera_to_world: Any, where: str) -> CameraRecord:
    """The camera of an `eval_cameras.json` record: COLMAP `model`, `params`, `width`, `height`, OpenGL pose."""
    model, params = str(intrinsics.get("model")), [float(p) for p in intrinsics.get("params", [])]
    if model not in _PARAM_COUNT:
        raise ExportError(f"{where}: COLMAP camera model {model!r} has no nerfstudio camera type")
    if len(params) != _PARAM_COUNT[model]:
        raise ExportError(f"{where}: {model} takes {_PARAM_COUNT[model]} parameters, got {len(params)}")
    if _FOCAL_COUNT.get(model) == 1:
        fx = fy = params[0]
        cx, cy, extra = params[1], params[2], params[3:]
    else:
        fx, fy, cx, cy, extra = params[0], params[1], params[2], params[3], params[4:]
    camera_type, distortion = _colmap_distortion(model, extra, where)
    k1, k2, k3, k4, p1, p2 = distortion
    return CameraRecord(
        _pose(camera_to_world, f"{where}.transform_matrix"),
        camera_type,
        fx,
        fy,
        cx,
        cy,
        int(intrinsics["width"]),
        int(intrinsics["height"]),
        (k1, k2, k3, k4, p1, p2),
    )


def to_cameras(records: Sequence[CameraRecord]) -> Cameras:
    """One nerfstudio `Cameras` batch (float32, as nerfstudio's own dataparser makes them)."""
    if not records:
        raise ExportError("no cameras to build")

    def column(values: list[float]) -> torch.Tensor:
        return torch.tensor(values, dtype=torch.float32)[:, None]

    return Cameras(
        camera_to_worlds=torch.tensor([r.camera_to_world for r in records], dtype=torch.float32),
        fx=column([r.fx for r in records]),
        fy=column([r.fy for r in records]),
        cx=column([r.cx for r in records]),
        cy=column([r.cy for r in records]),
        width=torch.tensor([[r.width] for r in records], dtype=torch.int64),
        height=torch.tensor([[r.height] for r in records], dtype=torch.int64),
        distortion_params=torch.tensor([r.distortion for r in records], dtype=torch.float32),
        camera_type=torch.tensor([[r.camera_type.value] for r in records], dtype=torch.int64),
    )
