"""Cameras for the Gaussians: a pinhole image to rasterise, and the warp that gives it the camera's distortion.

gsplat (and the CPU rasteriser) project through a pinhole. A distorted camera (COLMAP `OPENCV`,
`OPENCV_FISHEYE`, ...) is handled the way the nerfstudio path handles it, the other way round from
undistorting the ground truth: the Gaussians are rendered through a *virtual pinhole* with the camera's
focal lengths whose image covers every ray of the real camera, and that image is resampled (bilinear,
`grid_sample`, differentiable) at the pinhole position of each real pixel's ray. The result is an image
in the camera's own model and size, compared with (and scored against) the captured pixels as they are.
Pixels outside the distortion's monotonic range (no ray, `geometry.camera.unproject` gives NaN) are
marked invalid: they get the background colour in a render and are left out of the training loss.

Pixel convention: COLMAP's and gsplat's (the centre of the top-left pixel at (0.5, 0.5)), so the
calibration matrix is COLMAP's fx, fy, cx, cy unchanged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch
from numpy.typing import NDArray

from pivot_testbed.geometry.camera import pixel_rays
from pivot_testbed.scene.enums import CameraModel
from pivot_testbed.scene.model import Intrinsics

MAX_PINHOLE_AREA = 4.0
"""The virtual pinhole image has at most this many times the camera's pixels (its focal lengths shrink to
fit): a wide fisheye maps to a large pinhole image; past this it is sampled more coarsely instead."""
PINHOLE_MARGIN_PX = 2
"""Pixels added on each side so the bilinear samples at the border stay inside the pinhole image."""
MIN_RAY_Z = 0.05
"""Rays within about 87 degrees of the optical axis: a pinhole cannot hold rays at or beyond 90 degrees."""


def calibration_matrix(fx: float, fy: float, cx: float, cy: float) -> NDArray[np.float64]:
    return np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class PinholeView:
    """How to render one camera model: the pinhole to rasterise and the warp back to the camera's pixels."""

    width: int
    """The camera's (output) size."""
    height: int
    pinhole_width: int
    pinhole_height: int
    pinhole_matrix: NDArray[np.float64]
    """(3, 3) of the virtual pinhole."""
    normalized: NDArray[np.float32] | None
    """(H, W, 2) undistorted normalized coordinates (x / z, y / z) of every pixel's ray; None for a pinhole
    camera (no warp: the pinhole image is the camera image)."""
    valid: NDArray[np.bool_]
    """(H, W): the pixel has a ray the pinhole holds."""

    @property
    def is_pinhole(self) -> bool:
        return self.normalized is None


def pinhole_view(intrinsics: Intrinsics) -> PinholeView:
    """The virtual pinhole and warp for `intrinsics` (see the module docstring)."""
    width, height = intrinsics.width, intrinsics.height
    if intrinsics.model in (CameraModel.PINHOLE, CameraModel.SIMPLE_PINHOLE):
        K = calibration_matrix(intrinsics.fx, intrinsics.fy, intrinsics.cx, intrinsics.cy)
        return PinholeView(width, height, width, height, K, None, np.ones((height, width), dtype=bool))
    rays = pixel_rays(intrinsics)
    valid = np.isfinite(rays).all(axis=2) & (np.nan_to_num(rays[..., 2]) > MIN_RAY_Z)
    if not valid.any():
        raise ValueError(f"camera {intrinsics.model.value} {width}x{height}: no pixel has a ray a pinhole can hold")
    safe_z = np.where(valid, rays[..., 2], 1.0)
    normalized = np.where(valid[..., None], rays[..., :2] / safe_z[..., None], 0.0)
    low, high = normalized[valid].min(axis=0), normalized[valid].max(axis=0)
    fx, fy = intrinsics.fx, intrinsics.fy
    area = (high[0] - low[0]) * fx * (high[1] - low[1]) * fy
    shrink = min(1.0, math.sqrt(MAX_PINHOLE_AREA * width * height / max(area, 1.0)))
    fx, fy = fx * shrink, fy * shrink
    cx, cy = -low[0] * fx + PINHOLE_MARGIN_PX, -low[1] * fy + PINHOLE_MARGIN_PX
    pinhole_width = math.ceil((high[0] - low[0]) * fx) + 2 * PINHOLE_MARGIN_PX
    pinhole_height = math.ceil((high[1] - low[1]) * fy) + 2 * PINHOLE_MARGIN_PX
    return PinholeView(
        width,
        height,
        pinhole_width,
        pinhole_height,
        calibration_matrix(fx, fy, cx, cy),
        normalized.astype(np.float32),
        valid,
    )


def warp_grid(view: PinholeView, focal_scale: torch.Tensor | None, device: torch.device) -> torch.Tensor | None:
    """`grid_sample` coordinates (1, H, W, 2) of each camera pixel in the pinhole image, or None (no warp).

    `focal_scale` (a scalar tensor, differentiable) multiplies the camera's focal lengths: a pixel's
    normalized coordinates divide by it. For a distorted camera that divides the undistorted coordinates,
    exact for a pinhole and, for the few-percent scales camera refinement makes, off only by the change of
    the distortion across that radius (second order).
    """
    if view.is_pinhole and focal_scale is None:
        return None
    K = torch.as_tensor(view.pinhole_matrix, dtype=torch.float32, device=device)
    if view.normalized is None:
        u, v = np.meshgrid(np.arange(view.width) + 0.5, np.arange(view.height) + 0.5)
        pixels = np.stack([u, v], axis=-1)
        normalized_np = (pixels - view.pinhole_matrix[:2, 2]) / np.diag(view.pinhole_matrix)[:2]
        normalized = torch.as_tensor(normalized_np, dtype=torch.float32, device=device)
    else:
        normalized = torch.as_tensor(view.normalized, device=device)
    if focal_scale is not None:
        normalized = normalized / focal_scale
    pixel = normalized * torch.stack([K[0, 0], K[1, 1]]) + K[:2, 2]
    size = torch.tensor([view.pinhole_width, view.pinhole_height], dtype=torch.float32, device=device)
    return (2.0 * pixel / size - 1.0).unsqueeze(0)


def warp(pinhole_image: torch.Tensor, grid: torch.Tensor | None) -> torch.Tensor:
    """The (H, W, C) camera image from the (h, w, C) pinhole image (itself when there is no warp)."""
    if grid is None:
        return pinhole_image
    sampled = torch.nn.functional.grid_sample(
        pinhole_image.permute(2, 0, 1).unsqueeze(0), grid, mode="bilinear", padding_mode="border", align_corners=False
    )
    return sampled[0].permute(1, 2, 0)
