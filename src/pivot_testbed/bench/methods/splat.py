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
Everything is vectorized numpy; the result is deterministic.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from pivot_testbed.bench.methods.environment import EnvironmentMap, empty_mask, environment_layer
from pivot_testbed.geometry.camera import project
from pivot_testbed.geometry.frames import invert_pose
from pivot_testbed.scene.model import Intrinsics

FloatArray = NDArray[np.float64]
Float32Array = NDArray[np.float32]
IntArray = NDArray[np.int64]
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


@lru_cache(maxsize=32)
def _disc_offsets(radius_px: int) -> tuple[NDArray[np.int32], NDArray[np.int32]]:
    """Pixel offsets (dx, dy) that a disc of radius up to `radius_px` around a point in pixel (0, 0) can reach."""
    d = np.arange(-radius_px, radius_px + 1)
    dy, dx = np.meshgrid(d, d, indexing="ij")
    # The point lies anywhere in its pixel (at most 0.71 px from the centre): keep offsets it may reach.
    reach = np.hypot(dx, dy) <= radius_px + 0.71
    return dx[reach].astype(np.int32), dy[reach].astype(np.int32)


@dataclass(frozen=True)
class _Fragments:
    """One row per (point, covered pixel)."""

    pixel: IntArray
    """Flat pixel index v * width + u."""
    depth: Float32Array
    weight: Float32Array
    point: IntArray
    """Index into the cloud."""


def _fragments(
    cloud: SplatCloud, intrinsics: Intrinsics, world_from_cam: FloatArray, options: SplatOptions
) -> _Fragments:
    """Every pixel each visible disc covers, with the point's depth and a Gaussian weight of the distance.

    Points are bucketed by their whole-pixel radius so each bucket is one array operation over
    (points, offsets); a bucket's candidate offsets are cut to the disc of each point afterwards.
    """
    cam_from_world = invert_pose(world_from_cam)
    points_cam = cloud.xyz @ cam_from_world[:3, :3].T + cam_from_world[:3, 3]
    pixels, valid = project(intrinsics, points_cam)
    visible = np.flatnonzero(valid)
    z = points_cam[visible, 2]
    column, row = np.floor(pixels[visible, 0]), np.floor(pixels[visible, 1])
    # Cheap visibility first: a point lying well behind the nearest point in its own pixel is hidden there,
    # and (but for its rim) everywhere its disc would reach; skip it. Many of a frame's points are hidden
    # surfaces (the ground behind buildings), so this halves the work without changing what is seen.
    own_pixel = row.astype(np.int64) * intrinsics.width + column.astype(np.int64)
    nearest = np.full(intrinsics.width * intrinsics.height, np.inf)
    np.minimum.at(nearest, own_pixel, z)
    front = np.flatnonzero(z <= nearest[own_pixel] + options.depth_band * cloud.radius[visible])
    visible, z, column, row, pixels = visible[front], z[front], column[front], row[front], pixels[visible[front]]
    focal_px = 0.5 * (intrinsics.fx + intrinsics.fy)
    radius_px = np.clip(focal_px * cloud.radius[visible] / z, 0.5, options.max_radius_px)
    # Offset of each point from its pixel's centre, in pixels.
    off_u = (pixels[:, 0] - column - 0.5).astype(np.float32)
    off_v = (pixels[:, 1] - row - 0.5).astype(np.float32)
    column_i, row_i = column.astype(np.int64), row.astype(np.int64)
    depth = z.astype(np.float32)
    width, height = intrinsics.width, intrinsics.height
    parts: list[tuple[IntArray, Float32Array, Float32Array, IntArray]] = []
    bucket = np.ceil(radius_px).astype(np.int64)
    for r in np.unique(bucket):
        members = np.flatnonzero(bucket == r)
        dx, dy = _disc_offsets(int(r))
        ex = dx[None, :] - off_u[members, None]
        ey = dy[None, :] - off_v[members, None]
        d2 = ex * ex + ey * ey
        r2 = (radius_px[members] ** 2).astype(np.float32)
        # The pixel holding the point is always covered (d² <= 0.5), however small the disc.
        covered = np.flatnonzero(d2 <= np.maximum(r2, 0.5)[:, None])
        which, offset = np.divmod(covered, len(dx))
        point = members[which]
        px = column_i[point] + dx[offset]
        py = row_i[point] + dy[offset]
        inside = np.flatnonzero((px >= 0) & (px < width) & (py >= 0) & (py < height))
        which, point, covered = which[inside], point[inside], covered[inside]
        sigma2 = np.maximum(0.25 * r2[which], 0.25)
        weight = np.exp(-0.5 * d2.ravel()[covered] / sigma2).astype(np.float32)
        parts.append((py[inside] * width + px[inside], depth[point], weight, visible[point]))
    if not parts:
        empty = np.zeros(0, np.int64)
        return _Fragments(empty, np.zeros(0, np.float32), np.zeros(0, np.float32), empty)
    pixel, frag_depth, frag_weight, point = (np.concatenate(p) for p in zip(*parts, strict=True))
    return _Fragments(pixel, frag_depth, frag_weight, point)


def splat(
    cloud: SplatCloud, intrinsics: Intrinsics, world_from_cam: FloatArray, options: SplatOptions | None = None
) -> tuple[Float32Array, Float32Array]:
    """Draw the discs: colour (H, W, 3) in [0, 1] and coverage weight (H, W), 0 where no disc lands.

    The colour is the weighted mean of the discs of the nearest surface at each pixel; the weight is their
    summed Gaussian weight (about 1 at a disc's centre, less towards its rim).
    """
    options = options or SplatOptions()
    n_pixels = intrinsics.width * intrinsics.height
    fragments = _fragments(cloud, intrinsics, np.asarray(world_from_cam, np.float64), options)
    nearest = np.full(n_pixels, np.inf, dtype=np.float32)
    np.minimum.at(nearest, fragments.pixel, fragments.depth)
    band = (options.depth_band * cloud.radius[fragments.point]).astype(np.float32)
    front = fragments.depth <= nearest[fragments.pixel] + band
    pixel, weight = fragments.pixel[front], fragments.weight[front]
    rgb = cloud.rgb[fragments.point[front]].astype(np.float32) / np.float32(255.0)
    total = np.bincount(pixel, weights=weight, minlength=n_pixels).astype(np.float64)
    sums = [np.bincount(pixel, weights=weight * rgb[:, c], minlength=n_pixels) for c in range(3)]
    colour = np.stack(sums, axis=1).astype(np.float64)
    covered = total > 0
    colour[covered] /= total[covered, None]
    shape = (intrinsics.height, intrinsics.width)
    return colour.reshape(*shape, 3).astype(np.float32), total.reshape(shape).astype(np.float32)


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
        backdrop, known = environment_layer(environment, intrinsics, world_from_cam)
        share = (empty_mask(weight, environment.cell_px) * np.clip(known, 0.0, 1.0))[..., None]
        filled = filled + share * (backdrop - filled)
    return np.clip(np.rint(filled * 255.0), 0, 255).astype(np.uint8)
