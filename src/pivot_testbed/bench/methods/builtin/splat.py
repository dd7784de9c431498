"""A CPU point-splatting renderer: coloured points -> z-buffered discs -> push-pull hole filling.

Why this design: the built-in method must render any COLMAP camera (fisheye included) in well under a
second per frame on two cores, and its images must degrade the way a real method's do when the points are
few or misplaced. Each point is a disc of a world-space radius (from the local point spacing), so its size
on screen is `f * radius / z` pixels: near surfaces stay closed, far ones do not bloat. The nearest
surface at a pixel wins (a z-buffer); discs of that surface blend with Gaussian weights, and discs lying
more than a few radii behind it are hidden. What no disc covers (gaps, and the sky where no point
projects) is filled by push-pull interpolation over an image pyramid, so every pixel gets a colour; given
a background map (`environment`), whole empty cells take the learned background of their direction
where the map knows it.

Frames and units: points and poses are in one world (the export's normalized world; its length unit is
whatever the export uses), `world_from_cam` has OpenCV camera axes, pixels follow COLMAP (projection by
`pivot_testbed.geometry.camera.project`, distortion included). The radius in pixels uses the pinhole
focal length only, an approximation near the edge of strongly distorted lenses.
Projection and hole filling are vectorized numpy, the disc z-buffer is compiled (`splat_kernel`); the
result is deterministic.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from pivot_testbed.bench.methods.builtin.environment import EnvironmentMap, empty_mask, environment_layer
from pivot_testbed.geometry.camera import project
from pivot_testbed.geometry.frames import invert_pose
from pivot_testbed.scene.model import Intrinsics

FloatArray = NDArray[np.float64]
Float32Array = NDArray[np.float32]
ImageArray = NDArray[np.uint8]


@dataclass(frozen=True)
class SplatCloud:
    """Coloured points with a disc radius each, in one world (the export's)."""

    xyz: FloatArray = field(repr=False)
    """(N, 3) positions, world units."""
    rgb: ImageArray = field(repr=False)
    """(N, 3) 8-bit colours."""
    radius: FloatArray = field(repr=False)
    """(N,) disc radius, world units."""

    def __post_init__(self) -> None:
        n = len(self.xyz)
        if self.xyz.shape != (n, 3) or self.rgb.shape != (n, 3) or self.radius.shape != (n,):
            raise ValueError(
                f"splat cloud arrays disagree: xyz {self.xyz.shape}, rgb {self.rgb.shape}, radius {self.radius.shape}"
            )

    def __len__(self) -> int:
        return len(self.xyz)


@dataclass(frozen=True)
class SplatOptions:
    """How discs are drawn."""

    max_radius_px: int = 6
    """Largest disc radius on screen (pixels); nearer points are drawn this size and push-pull closes the rest.
    Bounds the work per point ((2r + 1)² candidate pixels)."""
    depth_band: float = 3.0
    """A disc is hidden at a pixel when it lies more than this many of its own radii behind the nearest
    disc there (the nearest surface wins; discs of that same surface blend)."""

    def __post_init__(self) -> None:
        if self.max_radius_px < 1:
            raise ValueError(f"max_radius_px must be at least 1, got {self.max_radius_px}")
        if self.depth_band < 0:
            raise ValueError(f"depth_band must be non-negative, got {self.depth_band}")


def local_spacing(xyz: FloatArray, neighbours: int = 8) -> FloatArray:
    """Median distance of each point to its `neighbours` nearest other points, (N,), world units.

    The median keeps one stray neighbour from shrinking or growing a disc. With fewer than two points
    there is no spacing: the result is zeros.
    """
    n = len(xyz)
    if n < 2:
        return np.zeros(n)
    k = min(neighbours, n - 1)
    distances, _ = cKDTree(xyz).query(xyz, k=k + 1)
    return np.asarray(np.median(np.asarray(distances)[:, 1:], axis=1), dtype=np.float64)


def splat(
    cloud: SplatCloud, intrinsics: Intrinsics, world_from_cam: FloatArray, options: SplatOptions | None = None
) -> tuple[Float32Array, Float32Array]:
    """Draw the discs: colour (H, W, 3) in [0, 1] and coverage weight (H, W), 0 where no disc lands.

    The colour is the weighted mean of the discs of the nearest surface at each pixel; the weight is their
    summed Gaussian weight (about 1 at a disc's centre, less towards its rim). Projection is numpy (the
    camera models of `geometry.camera`); the discs are drawn by the compiled `splat_kernel.splat_discs`.
    """
    # Imported here, not with the module: every `pivot` command imports the methods, few render.
    from pivot_testbed.bench.methods.builtin.splat_kernel import splat_discs

    options = options or SplatOptions()
    cam_from_world = invert_pose(np.asarray(world_from_cam, np.float64))
    # Every camera model sees only points in front of it (z > 0): project just those.
    ahead = np.flatnonzero(cloud.xyz @ cam_from_world[2, :3] + cam_from_world[2, 3] > 0.0)
    points_cam = cloud.xyz[ahead] @ cam_from_world[:3, :3].T + cam_from_world[:3, 3]
    pixels, valid = project(intrinsics, points_cam)
    in_view = np.flatnonzero(valid)
    visible = ahead[in_view]
    pixels = pixels[in_view]
    z = points_cam[in_view, 2]
    column, row = np.floor(pixels[:, 0]), np.floor(pixels[:, 1])
    # Cheap visibility first: a point lying well behind the nearest point in its own pixel is hidden there,
    # and (but for its rim) everywhere its disc would reach; skip it. Many of a frame's points are hidden
    # surfaces (the ground behind buildings), so this halves the work without changing what is seen.
    own_pixel = row.astype(np.int64) * intrinsics.width + column.astype(np.int64)
    nearest = np.full(intrinsics.width * intrinsics.height, np.inf)
    np.minimum.at(nearest, own_pixel, z)
    front = np.flatnonzero(z <= nearest[own_pixel] + options.depth_band * cloud.radius[visible])
    visible, pixels, z, column, row = visible[front], pixels[front], z[front], column[front], row[front]
    focal_px = 0.5 * (intrinsics.fx + intrinsics.fy)
    radius = cloud.radius[visible]
    sums, total = splat_discs(
        column.astype(np.int64),
        row.astype(np.int64),
        (pixels[:, 0] - column - 0.5).astype(np.float32),
        (pixels[:, 1] - row - 0.5).astype(np.float32),
        np.clip(focal_px * radius / z, 0.5, options.max_radius_px),
        z.astype(np.float32),
        (options.depth_band * radius).astype(np.float32),
        cloud.rgb[visible].astype(np.float32) / np.float32(255.0),
        intrinsics.width,
        intrinsics.height,
    )
    covered = total > 0
    sums[covered] /= total[covered, None]
    shape = (intrinsics.height, intrinsics.width)
    return sums.reshape(*shape, 3).astype(np.float32), total.reshape(shape).astype(np.float32)


def _reduce(premultiplied: Float32Array, alpha: Float32Array) -> tuple[Float32Array, Float32Array]:
    """One pull step: 2x2 sums (odd sizes padded with empty pixels), alpha capped at 1."""
    h, w = alpha.shape
    ph, pw = h + h % 2, w + w % 2
    p = np.zeros((ph, pw, 3), np.float32)
    a = np.zeros((ph, pw), np.float32)
    p[:h, :w], a[:h, :w] = premultiplied, alpha
    p_sum = p.reshape(ph // 2, 2, pw // 2, 2, 3).sum(axis=(1, 3))
    a_sum = a.reshape(ph // 2, 2, pw // 2, 2).sum(axis=(1, 3))
    a_new = np.minimum(a_sum, 1.0)
    scale = np.where(a_sum > 0, a_new / np.maximum(a_sum, 1e-12), 0.0).astype(np.float32)
    return p_sum * scale[..., None], a_new


def push_pull(colour: Float32Array, alpha: Float32Array, background: Float32Array) -> Float32Array:
    """Fill every pixel: `colour` where `alpha` is 1, blended towards coarser pyramid levels where it is less.

    Pull: average the premultiplied colour and alpha 2x2 down to one pixel. Push: from the coarsest level
    up, each level keeps its own colour with weight alpha and takes the bilinearly enlarged coarser level
    for the rest. `background` (RGB in [0, 1]) fills the image only if no pixel has any weight at all.
    """
    a = np.clip(alpha, 0.0, 1.0).astype(np.float32)
    levels = [(colour * a[..., None], a)]
    while max(levels[-1][1].shape) > 1:
        levels.append(_reduce(*levels[-1]))
    premultiplied, a = levels[-1]
    filled = premultiplied + (1.0 - a[..., None]) * background.astype(np.float32)
    for premultiplied, a in reversed(levels[:-1]):
        h, w = a.shape
        enlarged = cv2.resize(filled, (2 * filled.shape[1], 2 * filled.shape[0]), interpolation=cv2.INTER_LINEAR)
        filled = premultiplied + (1.0 - a[..., None]) * enlarged[:h, :w]
    return filled


def render_splats(
    cloud: SplatCloud,
    intrinsics: Intrinsics,
    world_from_cam: FloatArray,
    background: Float32Array,
    options: SplatOptions | None = None,
    environment: EnvironmentMap | None = None,
) -> ImageArray:
    """The image (H, W, 3) uint8 the camera sees: discs (`splat`) with every gap filled (`push_pull`).

    With an `environment`, image cells no disc reaches show the background map where it knows the
    direction (see `environment`), instead of the pyramid's extrapolation of nearby surfaces.
    """
    colour, weight = splat(cloud, intrinsics, world_from_cam, options)
    filled = push_pull(colour, weight, background)
    if environment is not None:
        empty = empty_mask(weight, environment.cell_px)
        where = empty > 0
        if where.any():
            backdrop, known = environment_layer(environment, intrinsics, world_from_cam, where)
            share = (empty[where] * np.clip(known, 0.0, 1.0))[:, None]
            filled[where] += share * (backdrop - filled[where])
    return np.clip(np.rint(filled * 255.0), 0, 255).astype(np.uint8)
