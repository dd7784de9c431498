"""COLMAP camera model names, their parameter order and COLMAP's pixel-centre convention.

This is the camera vocabulary below the scene model: `geometry.camera` computes with a model name and
its parameters (`CameraIntrinsics`), and `scene.model.Intrinsics` stores them (it is one).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from enum import StrEnum
from typing import Final, Protocol

PIXEL_CENTRE_OFFSET: Final = 0.5
"""COLMAP puts the centre of the top-left pixel at (0.5, 0.5), OpenCV at (0, 0): COLMAP u = OpenCV u + 0.5."""


class CameraModel(StrEnum):
    """COLMAP camera model names; `params` follow COLMAP's order for each."""

    SIMPLE_PINHOLE = "SIMPLE_PINHOLE"
    PINHOLE = "PINHOLE"
    SIMPLE_RADIAL = "SIMPLE_RADIAL"
    RADIAL = "RADIAL"
    OPENCV = "OPENCV"
    FULL_OPENCV = "FULL_OPENCV"
    OPENCV_FISHEYE = "OPENCV_FISHEYE"

    @property
    def param_names(self) -> tuple[str, ...]:
        return _PARAM_NAMES[self]

    @property
    def is_fisheye(self) -> bool:
        return self is CameraModel.OPENCV_FISHEYE


_PARAM_NAMES: dict[CameraModel, tuple[str, ...]] = {
    CameraModel.SIMPLE_PINHOLE: ("f", "cx", "cy"),
    CameraModel.PINHOLE: ("fx", "fy", "cx", "cy"),
    CameraModel.SIMPLE_RADIAL: ("f", "cx", "cy", "k"),
    CameraModel.RADIAL: ("f", "cx", "cy", "k1", "k2"),
    CameraModel.OPENCV: ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2"),
    CameraModel.FULL_OPENCV: ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6"),
    CameraModel.OPENCV_FISHEYE: ("fx", "fy", "cx", "cy", "k1", "k2", "k3", "k4"),
}


class CameraIntrinsics(Protocol):
    """What the camera functions read: a COLMAP model, the image size (pixels) and the parameters in order."""

    @property
    def model(self) -> CameraModel: ...

    @property
    def width(self) -> int: ...

    @property
    def height(self) -> int: ...

    @property
    def params(self) -> Sequence[float]: ...


@dataclass(frozen=True)
class PixelCamera:
    """A camera as the geometry functions compute with it (e.g. a supersampled copy of a scene's intrinsics)."""

    model: CameraModel
    width: int
    height: int
    params: tuple[float, ...]


def focal_and_centre(camera: CameraIntrinsics) -> tuple[float, float, float, float]:
    """(fx, fy, cx, cy) in pixels; a single-focal model (`f`) gives fx = fy = f."""
    names = camera.model.param_names
    params = camera.params
    fx = params[names.index("f" if "f" in names else "fx")]
    fy = params[names.index("f" if "f" in names else "fy")]
    return fx, fy, params[names.index("cx")], params[names.index("cy")]
