"""The background (sky, far terrain) as a map over world directions, learned from the training images.

Why: points exist only where stereo found a surface, so the sky and the far terrain beyond every depth
range have none. Filling them from the image pyramid smears the nearest surfaces' colours over them, and
for low or horizontal views that is most of the error. NeRF-style methods model such a background as a
function of the ray direction alone (a background MLP, a sky sphere); this is the same idea at its
simplest: an equirectangular grid over world directions (azimuth about the world z axis, elevation from
its plane; the export keeps ENU, so that is the horizon) holding the mean colour the training images show
in directions where no reconstructed point lies.

A training image contributes the pixels of every cell of `cell_px` x `cell_px` pixels that no point of
the cloud projects into: there the image shows what lies beyond the reconstruction. A render uses the map where
its own splats leave a cell empty and the map knows the direction; elsewhere push-pull fills as before.
Directions no training image saw stay unknown, so an unseen viewpoint looking somewhere new still gets
only the pyramid's guess, as a real method's untrained background would be.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import cv2
import numpy as np
from numpy.typing import NDArray

from pivot_testbed.bench.methods.builtin.training_views import TrainingView
from pivot_testbed.geometry.camera import pixel_rays, project
from pivot_testbed.geometry.frames import invert_pose
from pivot_testbed.scene.model import Intrinsics

FloatArray = NDArray[np.float64]
Float32Array = NDArray[np.float32]


@dataclass(frozen=True)
class EnvironmentOptions:
    """Resolution of the background map and of the emptiness test."""

    azimuth_bins: int = 96
    elevation_bins: int = 48
    """Equirectangular grid: 3.75 degrees per bin by default, about a cell of a 640-pixel-wide image."""
    cell_px: int = 16
    """Side of the image cells tested for emptiness (pixels): larger cells keep the map off surfaces whose
    stereo merely had a gap, smaller ones reach closer to silhouettes."""
    max_test_points: int = 100_000
    """Points projected to test emptiness (an even subsample beyond this): an occupied cell holds many."""

    def __post_init__(self) -> None:
        if self.azimuth_bins < 4 or self.elevation_bins < 2 or self.cell_px < 2 or self.max_test_points < 1:
            raise ValueError(
                "environment options: azimuth_bins >= 4, elevation_bins >= 2, cell_px >= 2, max_test_points >= 1"
            )


@dataclass(frozen=True)
class EnvironmentMap:
    """Mean background colour per direction bin, and how many training pixels it averages (0 = unknown)."""

    rgb: Float32Array = field(repr=False)
    """(elevation_bins, azimuth_bins, 3) in [0, 1]; elevation from -90 (row 0) to +90 degrees."""
    weight: Float32Array = field(repr=False)
    """(elevation_bins, azimuth_bins) training pixels averaged into each bin."""
    cell_px: int


def _bins(directions: FloatArray, shape: tuple[int, int]) -> tuple[FloatArray, FloatArray]:
    """Continuous (row, column) grid coordinates of unit world directions (N, 3)."""
    elevation = np.arcsin(np.clip(directions[:, 2], -1.0, 1.0))
    azimuth = np.arctan2(directions[:, 1], directions[:, 0])
    rows = (elevation / np.pi + 0.5) * shape[0]
    columns = (azimuth / (2.0 * np.pi) + 0.5) * shape[1]
    return rows, columns


def _empty_cells(view_shape: tuple[int, int], pixels: FloatArray, cell_px: int) -> NDArray[np.bool_]:
    """(rows, columns) cells of `cell_px` pixels that no projected point falls into."""
    height, width = view_shape
    rows, columns = -(-height // cell_px), -(-width // cell_px)
    cell = (pixels[:, 1] // cell_px).astype(np.int64) * columns + (pixels[:, 0] // cell_px).astype(np.int64)
    return np.bincount(cell, minlength=rows * columns).reshape(rows, columns) == 0


def learn_environment(
    views: Sequence[TrainingView], xyz: FloatArray, options: EnvironmentOptions | None = None
) -> EnvironmentMap:
    """The background map from the training images, given the reconstructed points `xyz` (export world)."""
    options = options or EnvironmentOptions()
    xyz = xyz[:: max(1, -(-len(xyz) // options.max_test_points))]
    shape = (options.elevation_bins, options.azimuth_bins)
    sums = np.zeros((shape[0] * shape[1], 3))
    counts = np.zeros(shape[0] * shape[1])
    for view in views:
        cam_from_world = invert_pose(view.world_from_cam)
        pixels, valid = project(view.intrinsics, xyz @ cam_from_world[:3, :3].T + cam_from_world[:3, 3])
        height, width = view.image.shape[:2]
        cells = _empty_cells((height, width), pixels[valid], options.cell_px)
        empty = np.repeat(np.repeat(cells, options.cell_px, axis=0), options.cell_px, axis=1)[:height, :width]
        directions = pixel_rays(view.intrinsics)[empty] @ view.world_from_cam[:3, :3].T
        colours = view.image[empty].astype(np.float64) / 255.0
        has_ray = np.isfinite(directions[:, 0])
        rows, columns = _bins(directions[has_ray], shape)
        index = np.clip(rows.astype(np.int64), 0, shape[0] - 1) * shape[1] + np.mod(columns.astype(np.int64), shape[1])
        for channel in range(3):
            sums[:, channel] += np.bincount(index, weights=colours[has_ray, channel], minlength=len(counts))
        counts += np.bincount(index, minlength=len(counts))
    known = counts > 0
    sums[known] /= counts[known, None]
    return EnvironmentMap(
        rgb=sums.reshape(*shape, 3).astype(np.float32),
        weight=counts.reshape(shape).astype(np.float32),
        cell_px=options.cell_px,
    )


def environment_layer(
    environment: EnvironmentMap,
    intrinsics: Intrinsics,
    world_from_cam: FloatArray,
    where: NDArray[np.bool_] | None = None,
) -> tuple[FloatArray, FloatArray]:
    """The map seen by a camera at the pixels `where` (H, W) marks (all if None): colour (n, 3) and how
    well known it is there (n,) in [0, 1], in row-major pixel order.

    Bilinear in the grid (wrapping in azimuth), weighting each of the four bins by whether it is known.
    A render needs the map only where no disc landed, so it asks for those pixels alone.
    """
    shape = environment.weight.shape
    rays_cam = pixel_rays(intrinsics)
    rays = (rays_cam.reshape(-1, 3) if where is None else rays_cam[where]) @ np.asarray(world_from_cam)[:3, :3].T
    has_ray = np.isfinite(rays[:, 0])
    rows, columns = _bins(np.where(has_ray[:, None], rays, [0.0, 0.0, 1.0]), shape)
    rows, columns = np.clip(rows - 0.5, 0.0, shape[0] - 1.0), columns - 0.5
    r0, c0 = np.floor(rows).astype(np.int64), np.floor(columns).astype(np.int64)
    fr, fc = rows - r0, columns - c0
    colour = np.zeros((len(rays), 3))
    known = np.zeros(len(rays))
    for dr, wr in ((0, 1.0 - fr), (1, fr)):
        for dc, wc in ((0, 1.0 - fc), (1, fc)):
            r, c = np.minimum(r0 + dr, shape[0] - 1), np.mod(c0 + dc, shape[1])
            weight = wr * wc * (environment.weight[r, c] > 0) * has_ray
            colour += weight[:, None] * environment.rgb[r, c]
            known += weight
    colour[known > 0] /= known[known > 0, None]
    return colour, known


def empty_mask(weight: Float32Array, cell_px: int) -> Float32Array:
    """Where a render's splat weight (H, W) leaves whole cells empty: 1 there, 0 near splats, soft between.

    The cells are those of `learn_environment`; the mask is enlarged bilinearly so the background fades in
    over a cell instead of ending in blocks.
    """
    height, width = weight.shape
    rows, columns = -(-height // cell_px), -(-width // cell_px)
    padded = np.zeros((rows * cell_px, columns * cell_px), np.float32)
    padded[:height, :width] = weight
    empty = (padded.reshape(rows, cell_px, columns, cell_px).sum(axis=(1, 3)) == 0).astype(np.float32)
    enlarged = cv2.resize(empty, (columns * cell_px, rows * cell_px), interpolation=cv2.INTER_LINEAR)
    return np.asarray(enlarged[:height, :width], np.float32) * (weight == 0)
