"""Dense points from the training images by plane-sweep stereo at the FIXED training poses, then fusion.

Why: sparse SIFT points are a few thousand per scene, far too few to render an image from. Plane-sweep
stereo (Collins 1996; the idea behind MVSNet-style cost volumes) tests, for every pixel of a
reference image, a set of depths by warping neighbouring training images onto fronto-parallel planes and
scoring the photo-consistency (normalized cross-correlation over a small window). Because the warps use
the poses and intrinsics exactly as the condition gave them, wrong poses or intrinsics misalign the
warped images: consistency drops, fewer depths pass, and those that pass are misplaced. That is the
response the benchmark measures. A depth survives only if the depth maps of other training views agree
with it (multi-view geometric consistency); survivors are merged on a voxel grid.

Every image is first resampled to a PINHOLE camera of at most `max_width_px` pixels across with the same
focal lengths and principal point (scaled), through `geometry.camera.project`, so distorted and fisheye
cameras work like pinhole ones and a plane's warp is one homography. World units are the export's; the
depth range of each view comes from the sparse points it sees. Everything is vectorized numpy / OpenCV
(a Python loop runs over views and planes, never over pixels) and deterministic.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import cv2
import numpy as np
from numpy.typing import NDArray

from pivot_testbed.bench.methods.builtin.training_views import TrainingView
from pivot_testbed.geometry.camera import project
from pivot_testbed.geometry.frames import invert_pose

FloatArray = NDArray[np.float64]
Float32Array = NDArray[np.float32]
ImageArray = NDArray[np.uint8]

_OUTSIDE = -1.0
"""Grey value of pixels with no image (outside the capture, outside a warp): never a real value."""
_MATCH_BLUR_PX = 1.0
"""Gaussian blur (sigma, pixels) of the matching images: the synthetic and real textures have detail up to
the pixel size, which makes NCC peaks narrower than a plane step."""
_MIN_VARIANCE = 1e-4
"""Reference windows flatter than this (grey variance) carry no depth signal."""


@dataclass(frozen=True)
class DenseOptions:
    """Plane-sweep stereo and fusion settings."""

    max_width_px: int = 320
    """Depth maps are at most this wide (images are resampled to it); cost grows with its square."""
    plane_step_px: float = 1.0
    """Image motion of the widest-baseline source between two depth planes (pixels); sets the plane count."""
    min_planes: int = 32
    max_planes: int = 96
    """Bounds of the depth hypotheses per view (uniform in inverse depth over the view's range)."""
    sources: int = 3
    """Neighbouring training views warped onto each reference view."""
    window_px: int = 7
    """Side of the NCC window (pixels of the depth map)."""
    speckle_px: int = 100
    """Connected depth regions of at most this many pixels are dropped as noise (0 keeps them)."""
    min_ncc: float = 0.5
    """Smallest accepted photo-consistency (mean NCC of the best two sources)."""
    depth_tolerance: float = 0.02
    """Relative depth difference under which two views' depths agree."""
    min_consistent: int = 2
    """Other views whose depth maps must agree with a depth for it to be kept."""
    min_sparse_points: int = 10
    """A view that sees fewer sparse points has no depth range and gets no depth map."""

    def __post_init__(self) -> None:
        planes_ok = 3 <= self.min_planes <= self.max_planes
        if self.max_width_px < 16 or not planes_ok or self.sources < 1 or self.window_px < 3:
            raise ValueError(
                "dense options: max_width_px >= 16, 3 <= min_planes <= max_planes, sources >= 1, window_px >= 3"
            )
        if self.window_px % 2 == 0:
            raise ValueError(f"window_px must be odd, got {self.window_px}")
        if self.plane_step_px <= 0:
            raise ValueError(f"plane_step_px must be positive, got {self.plane_step_px}")
        if not 0.0 < self.depth_tolerance < 1.0 or self.min_consistent < 0 or not -1.0 <= self.min_ncc <= 1.0:
            raise ValueError("dense options: depth_tolerance in (0, 1), min_consistent >= 0, min_ncc in [-1, 1]")


@dataclass(frozen=True)
class DensePoints:
    """Fused points: position (world units), colour, and how many depth samples each voxel merged."""

    xyz: FloatArray = field(repr=False)
    rgb: ImageArray = field(repr=False)
    support: NDArray[np.int64] = field(repr=False)
    depth_maps: int
    """Views that got a depth map."""


@dataclass(frozen=True)
class _PinholeView:
    """A view resampled to its depth-map camera."""

    calibration: FloatArray
    """3x3 K in OpenCV's pixel convention (pixel centres at integers)."""
    cam_from_world: FloatArray
    rgb: Float32Array
    """(h, w, 3) in [0, 1]."""
    gray: Float32Array
    """(h, w) blurred grey for matching, `_OUTSIDE` where `valid` is False."""
    valid: NDArray[np.bool_]
    """Pixels that came from inside the captured image."""


def _pinhole_view(view: TrainingView, max_width_px: int) -> _PinholeView:
    """Resample `view` to a PINHOLE camera at most `max_width_px` wide (the same fx, fy, cx, cy, scaled)."""
    intr = view.intrinsics
    scale = min(1.0, max_width_px / intr.width)
    width, height = max(1, round(intr.width * scale)), max(1, round(intr.height * scale))
    fx, fy, cx, cy = intr.fx * scale, intr.fy * scale, intr.cx * scale, intr.cy * scale
    u, v = np.meshgrid(np.arange(width) + 0.5, np.arange(height) + 0.5)
    rays = np.stack([(u.ravel() - cx) / fx, (v.ravel() - cy) / fy, np.ones(u.size)], axis=1)
    pixels, inside = project(intr, rays)
    map_xy = np.where(inside[:, None], pixels - 0.5, -1.0).astype(np.float32).reshape(height, width, 2)
    image = view.image.astype(np.float32) / np.float32(255.0)
    if scale < 1.0:
        # Low-pass before resampling to the coarser grid, so the depth-map image does not alias.
        image = np.asarray(cv2.GaussianBlur(image, (0, 0), sigmaX=0.5 / scale), np.float32)
    remapped = cv2.remap(image, map_xy[..., 0], map_xy[..., 1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    rgb = np.asarray(remapped, np.float32)
    gray = np.asarray(
        cv2.GaussianBlur(cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY), (0, 0), sigmaX=_MATCH_BLUR_PX), np.float32
    )
    valid = inside.reshape(height, width)
    gray[~valid] = _OUTSIDE
    calibration = np.array([[fx, 0.0, cx - 0.5], [0.0, fy, cy - 0.5], [0.0, 0.0, 1.0]])
    return _PinholeView(calibration, invert_pose(view.world_from_cam), rgb, gray, valid)


def _depth_range(view: _PinholeView, sparse_xyz: FloatArray, min_points: int) -> tuple[float, float] | None:
    """The view's depth range from the sparse points it sees (1st-99th percentile, widened), or None."""
    cam = _to_camera(view, sparse_xyz)
    z = cam[_visible(view, cam), 2]
    if len(z) < min_points:
        return None
    near, far = np.percentile(z, [1.0, 99.0])
    return float(near) * 0.75, float(far) * 1.33


def _choose_sources(
    index: int,
    views: Sequence[_PinholeView],
    sparse_xyz: FloatArray,
    ranges: Sequence[tuple[float, float] | None],
    count: int,
) -> list[int]:
    """The `count` views that best see what view `index` sees, at a useful triangulation angle.

    Score: the share of the reference's sparse points inside the candidate's image, times a preference for
    a triangulation angle near 10 degrees at the reference's median depth (too small: no depth signal;
    too large: the views look too different for NCC).
    """
    ref = views[index]
    seen = sparse_xyz[_visible(ref, _to_camera(ref, sparse_xyz))]
    if len(seen) == 0:
        return []
    centre = invert_pose(ref.cam_from_world)[:3, 3]
    target = np.median(seen, axis=0)
    scores = []
    for j, other in enumerate(views):
        if j == index or ranges[j] is None:
            continue
        other_centre = invert_pose(other.cam_from_world)[:3, 3]
        a, b = target - centre, target - other_centre
        angle = np.degrees(np.arccos(np.clip(a @ b / (np.linalg.norm(a) * np.linalg.norm(b) + 1e-12), -1.0, 1.0)))
        if angle < 1.0 or angle > 45.0:
            continue
        share = len(_visible(other, _to_camera(other, seen))) / len(seen)
        scores.append((share * float(np.exp(-0.5 * ((angle - 10.0) / 8.0) ** 2)), j))
    scores.sort(key=lambda s: (-s[0], s[1]))
    return [j for score, j in scores[:count] if score > 0.05]


def _to_camera(view: _PinholeView, xyz: FloatArray) -> FloatArray:
    return xyz @ view.cam_from_world[:3, :3].T + view.cam_from_world[:3, 3]


def _visible(view: _PinholeView, cam: FloatArray) -> NDArray[np.int64]:
    """Indices of camera-frame points in front of the view and inside its depth-map image."""
    z = cam[:, 2]
    safe = np.where(z > 1e-9, z, 1.0)
    u = view.calibration[0, 0] * cam[:, 0] / safe + view.calibration[0, 2]
    v = view.calibration[1, 1] * cam[:, 1] / safe + view.calibration[1, 2]
    h, w = view.gray.shape
    return np.flatnonzero((z > 1e-9) & (u >= -0.5) & (u < w - 0.5) & (v >= -0.5) & (v < h - 0.5))


def _box(image: Float32Array, window: int) -> Float32Array:
    return np.asarray(cv2.boxFilter(image, -1, (window, window), borderType=cv2.BORDER_REFLECT), np.float32)


def _inverse_depths(
    ref: _PinholeView, sources: Sequence[_PinholeView], depth_range: tuple[float, float], options: DenseOptions
) -> FloatArray:
    """Plane inverse depths, spaced so the widest-baseline source moves about `plane_step_px` per plane.

    The image motion between planes is about f |t| Δ(1/z) (f the focal length in pixels, t the baseline):
    sampling coarser than the texture's detail would step over the true depth's NCC peak.
    """
    world_from_ref = invert_pose(ref.cam_from_world)
    baseline = max(float(np.linalg.norm((s.cam_from_world @ world_from_ref)[:3, 3])) for s in sources)
    near, far = 1.0 / depth_range[0], 1.0 / depth_range[1]
    motion_px = ref.calibration[0, 0] * baseline * (near - far)
    count = int(np.clip(np.ceil(motion_px / options.plane_step_px), options.min_planes, options.max_planes))
    return np.linspace(near, far, count)


def _plane_sweep(
    ref: _PinholeView, sources: Sequence[_PinholeView], depth_range: tuple[float, float], options: DenseOptions
) -> Float32Array:
    """Depth map (h, w) of `ref` (0 = no confident depth), by winner-take-all over the plane NCC costs.

    A plane's score at a pixel is the mean NCC of its best two sources (one source may be occluded there).
    """
    h, w = ref.gray.shape
    window = options.window_px
    mean_r = _box(ref.gray, window)
    var_r = np.maximum(_box(ref.gray * ref.gray, window) - mean_r * mean_r, 0.0)
    inverse_depths = _inverse_depths(ref, sources, depth_range, options)
    k_ref_inv = np.linalg.inv(ref.calibration)
    world_from_ref = invert_pose(ref.cam_from_world)
    relative = [source.cam_from_world @ world_from_ref for source in sources]
    volume = np.empty((len(inverse_depths), h, w), np.float32)
    for p, inverse_depth in enumerate(inverse_depths):
        first = np.full((h, w), -1.0, np.float32)
        second = np.full((h, w), -1.0, np.float32)
        for source, src_from_ref in zip(sources, relative, strict=True):
            # Plane z = d in the reference camera: x_src ~ K_s (R + t n^T / d) K_r^-1 x_ref, n = (0, 0, 1).
            plane = src_from_ref[:3, :3] + np.outer(src_from_ref[:3, 3], [0.0, 0.0, inverse_depth])
            homography = source.calibration @ plane @ k_ref_inv
            warped = np.asarray(
                cv2.warpPerspective(
                    source.gray, homography, (w, h), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP, borderValue=_OUTSIDE
                ),
                np.float32,
            )
            # Outside pixels are -1; bilinear mixing makes their neighbours negative too: both are invalid.
            inside = _box((warped >= 0.0).astype(np.float32), window) > 0.999
            mean_s = _box(warped, window)
            var_s = np.maximum(_box(warped * warped, window) - mean_s * mean_s, 0.0)
            cross = _box(ref.gray * warped, window) - mean_r * mean_s
            ncc = np.where(inside, cross / np.sqrt(var_r * var_s + 1e-8), -1.0).astype(np.float32)
            second = np.maximum(second, np.minimum(first, ncc))
            first = np.maximum(first, ncc)
        volume[p] = 0.5 * (first + second) if len(sources) > 1 else first
    best = np.argmax(volume, axis=0)
    score = np.take_along_axis(volume, best[None], axis=0)[0]
    # Sub-plane refinement: the vertex of the parabola through the best plane and its two neighbours.
    last = len(inverse_depths) - 1
    c_lo = np.take_along_axis(volume, np.clip(best - 1, 0, last)[None], axis=0)[0]
    c_hi = np.take_along_axis(volume, np.clip(best + 1, 0, last)[None], axis=0)[0]
    curvature = c_lo - 2.0 * score + c_hi
    interior = (best > 0) & (best < last) & (curvature < 0)
    shift = np.where(interior, 0.5 * (c_lo - c_hi) / np.where(interior, curvature, -1.0), 0.0)
    plane = best + np.clip(shift, -0.5, 0.5)
    confident = interior & (score >= options.min_ncc) & (var_r > _MIN_VARIANCE) & ref.valid
    confident &= _without_speckles(plane, confident, options.speckle_px)
    step = inverse_depths[1] - inverse_depths[0]
    inverse = inverse_depths[0] + plane * step
    return np.where(confident, 1.0 / inverse, 0.0).astype(np.float32)


def _without_speckles(plane: FloatArray, confident: NDArray[np.bool_], max_size_px: int) -> NDArray[np.bool_]:
    """False on small islands of depth: connected regions (neighbours within 1 plane) of at most `max_size_px`.

    Wrong winner-take-all depths come as small islands; surfaces as large connected regions (OpenCV's
    `filterSpeckles`, the usual clean-up of stereo disparity maps, on the plane index in 1/16 steps).
    """
    if max_size_px <= 0:
        return confident
    coded = np.where(confident, np.rint(16.0 * (plane + 1.0)), 0.0).astype(np.int16)
    cv2.filterSpeckles(coded, 0, max_size_px, 16)
    return coded > 0


def _backproject(view: _PinholeView, depth: Float32Array) -> tuple[FloatArray, NDArray[np.int64]]:
    """World points (M, 3) of the pixels with a depth, and their flat pixel indices."""
    w = depth.shape[1]
    flat = np.flatnonzero(depth.ravel() > 0)
    v, u = np.divmod(flat, w)
    z = depth.ravel()[flat].astype(np.float64)
    k = view.calibration
    cam = np.stack([(u - k[0, 2]) / k[0, 0] * z, (v - k[1, 2]) / k[1, 1] * z, z], axis=1)
    world_from_cam = invert_pose(view.cam_from_world)
    return cam @ world_from_cam[:3, :3].T + world_from_cam[:3, 3], flat


def _agreement(points: FloatArray, view: _PinholeView, depth: Float32Array, tolerance: float) -> NDArray[np.bool_]:
    """Whether `view`'s depth map holds the depth of each world point (within `tolerance`, relative)."""
    cam = _to_camera(view, points)
    z = cam[:, 2]
    safe = np.where(z > 1e-9, z, 1.0)
    u = np.rint(view.calibration[0, 0] * cam[:, 0] / safe + view.calibration[0, 2]).astype(np.int64)
    v = np.rint(view.calibration[1, 1] * cam[:, 1] / safe + view.calibration[1, 2]).astype(np.int64)
    h, w = depth.shape
    inside = (z > 1e-9) & (u >= 0) & (u < w) & (v >= 0) & (v < h)
    found = np.zeros(len(points), np.float64)
    found[inside] = depth[v[inside], u[inside]]
    return inside & (found > 0) & (np.abs(found - z) <= tolerance * z)


def _voxel_merge(xyz: FloatArray, rgb: Float32Array, voxel: float) -> tuple[FloatArray, ImageArray, NDArray[np.int64]]:
    """Average the points (and colours) that share a voxel of side `voxel`; count what each merged."""
    keys = np.floor(xyz / voxel).astype(np.int64)
    _, inverse, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.ravel()
    n = len(counts)
    sums_xyz = [np.bincount(inverse, weights=xyz[:, c], minlength=n) for c in range(3)]
    sums_rgb = [np.bincount(inverse, weights=rgb[:, c], minlength=n) for c in range(3)]
    mean_xyz = np.stack(sums_xyz, axis=1).astype(np.float64) / counts[:, None]
    mean_rgb = np.stack(sums_rgb, axis=1).astype(np.float64) / counts[:, None]
    return mean_xyz, np.clip(np.rint(mean_rgb * 255.0), 0, 255).astype(np.uint8), counts.astype(np.int64)


def dense_points(views: Sequence[TrainingView], sparse_xyz: FloatArray, options: DenseOptions) -> DensePoints:
    """Depth maps of every view that sees enough sparse points, filtered for agreement, fused on voxels.

    The voxel is the median pixel footprint (depth / focal length) of the kept depths, so the fused cloud
    is about as dense as one depth map at the surfaces' typical distance.
    """
    pinhole = [_pinhole_view(view, options.max_width_px) for view in views]
    ranges = [_depth_range(view, sparse_xyz, options.min_sparse_points) for view in pinhole]
    sources = [_choose_sources(i, pinhole, sparse_xyz, ranges, options.sources) for i in range(len(pinhole))]
    depths: list[Float32Array | None] = []
    for i, view in enumerate(pinhole):
        depth_range = ranges[i]
        if depth_range is None or not sources[i]:
            depths.append(None)
            continue
        depths.append(_plane_sweep(view, [pinhole[j] for j in sources[i]], depth_range, options))
    xyz_parts, rgb_parts, footprint_parts = [], [], []
    for i, view in enumerate(pinhole):
        depth = depths[i]
        if depth is None:
            continue
        points, flat = _backproject(view, depth)
        votes = np.zeros(len(points), np.int64)
        for j in sources[i]:
            other = depths[j]
            if other is not None:
                votes += _agreement(points, pinhole[j], other, options.depth_tolerance)
        keep = votes >= options.min_consistent
        xyz_parts.append(points[keep])
        rgb_parts.append(view.rgb.reshape(-1, 3)[flat[keep]])
        footprint_parts.append(depth.ravel()[flat[keep]] / view.calibration[0, 0])
    maps = sum(d is not None for d in depths)
    if not xyz_parts or sum(len(p) for p in xyz_parts) == 0:
        return DensePoints(np.zeros((0, 3)), np.zeros((0, 3), np.uint8), np.zeros(0, np.int64), maps)
    xyz, rgb = np.concatenate(xyz_parts), np.concatenate(rgb_parts)
    voxel = float(np.median(np.concatenate(footprint_parts)))
    merged_xyz, merged_rgb, support = _voxel_merge(xyz, rgb, voxel)
    return DensePoints(merged_xyz, merged_rgb, support, maps)
