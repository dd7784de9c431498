"""COLMAP camera models: projection, distortion and per-pixel rays, vectorized over points.

Frames and units: points are in the camera frame with OpenCV axes (x right, y down, z forward), in any
length unit; "normalized" coordinates are (x / z, y / z); pixels follow COLMAP: the centre of the
top-left pixel is (0.5, 0.5) and the image covers [0, width) x [0, height). (OpenCV puts that centre at
(0, 0): COLMAP u = OpenCV u + `PIXEL_CENTRE_OFFSET`.)

A camera is anything with a COLMAP `model`, `width`, `height` and `params` (`camera_models.CameraIntrinsics`:
the scene's `Intrinsics` is one). Models and their distortion (parameters in COLMAP order):

- `SIMPLE_PINHOLE` (f cx cy), `PINHOLE` (fx fy cx cy): none.
- `SIMPLE_RADIAL` (f cx cy k), `RADIAL` (f cx cy k1 k2), `OPENCV` (fx fy cx cy k1 k2 p1 p2),
  `FULL_OPENCV` (fx fy cx cy k1 k2 p1 p2 k3 k4 k5 k6): OpenCV's rational Brown model on normalized
  coordinates, radial factor (1 + k1 r² + k2 r⁴ + k3 r⁶) / (1 + k4 r² + k5 r⁴ + k6 r⁶) plus the
  tangential terms p1, p2 (the simpler models are this with the missing coefficients zero).
- `OPENCV_FISHEYE` (fx fy cx cy k1 k2 k3 k4): equidistant, the angle θ from the optical axis maps to the
  distorted radius θ_d = θ (1 + k1 θ² + k2 θ⁴ + k3 θ⁶ + k4 θ⁸).

A distortion is only used within its monotonic range: the radius (or angle) up to the first point where
the distorted radius stops growing, so strong distortion never folds points from outside the field of
view back into the image. Projection marks points beyond it invalid; undistortion returns NaN for
distorted coordinates no point maps to.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pivot_testbed.geometry.camera_models import (
    PIXEL_CENTRE_OFFSET,
    CameraIntrinsics,
    CameraModel,
    PixelCamera,
    focal_and_centre,
)

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

UNDISTORT_TOLERANCE = 1e-12
"""Largest residual |distort(x) - x_d| (normalized units) an undistorted point may leave."""
_MAX_ITERATIONS = 100
_STEP_TOLERANCE = 1e-14
_MONOTONIC_SAMPLES = 8192
_MAX_ANGLE_RAD = np.pi / 2.0


@dataclass(frozen=True)
class _Distortion:
    """The distortion of one camera in a common form: Brown coefficients or fisheye coefficients."""

    fisheye: bool
    coefficients: tuple[float, ...]
    """Brown: (k1, k2, p1, p2, k3, k4, k5, k6); fisheye: (k1, k2, k3, k4)."""
    limit: float
    """Brown: largest undistorted normalized radius of the monotonic range (inf if unbounded);
    fisheye: largest angle θ from the optical axis (radians, at most π/2)."""

    @property
    def is_identity(self) -> bool:
        return not any(self.coefficients)


def _brown_coefficients(model: CameraModel, params: tuple[float, ...]) -> tuple[float, ...]:
    extra = params[model.param_names.index("cy") + 1 :]
    if model in (CameraModel.SIMPLE_PINHOLE, CameraModel.PINHOLE):
        return (0.0,) * 8
    if model is CameraModel.SIMPLE_RADIAL:
        return (extra[0],) + (0.0,) * 7
    if model is CameraModel.RADIAL:
        return (extra[0], extra[1]) + (0.0,) * 6
    if model is CameraModel.OPENCV:
        return (*extra, 0.0, 0.0, 0.0, 0.0)
    if model is CameraModel.FULL_OPENCV:
        return tuple(extra)
    raise ValueError(f"{model.value} is not a Brown-type model")


def _brown_radial(coefficients: tuple[float, ...], r2: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Radial factor R(r²), its derivative dR/d(r²), and its denominator (for the pole check)."""
    k1, k2, _, _, k3, k4, k5, k6 = coefficients
    numerator = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
    denominator = 1.0 + r2 * (k4 + r2 * (k5 + r2 * k6))
    d_numerator = k1 + r2 * (2.0 * k2 + 3.0 * k3 * r2)
    d_denominator = k4 + r2 * (2.0 * k5 + 3.0 * k6 * r2)
    radial = numerator / denominator
    d_radial = (d_numerator * denominator - numerator * d_denominator) / denominator**2
    return radial, d_radial, denominator


def _fisheye_theta_d(coefficients: tuple[float, ...], theta: FloatArray) -> tuple[FloatArray, FloatArray]:
    """θ_d(θ) and its derivative dθ_d/dθ."""
    k1, k2, k3, k4 = coefficients
    t2 = theta * theta
    theta_d = theta * (1.0 + t2 * (k1 + t2 * (k2 + t2 * (k3 + t2 * k4))))
    slope = 1.0 + t2 * (3.0 * k1 + t2 * (5.0 * k2 + t2 * (7.0 * k3 + t2 * 9.0 * k4)))
    return theta_d, slope


def _first_non_increasing(slope_at: Callable[[FloatArray], FloatArray], upper: float) -> float:
    """Smallest x in (0, upper] where `slope_at(x) <= 0`, by sampling and bisection; `upper` if none."""
    # Sample densely near zero and sparsely far out (geometric spacing), then bisect the first sign change.
    xs = upper * np.expm1(np.linspace(0.0, np.log(1e4), _MONOTONIC_SAMPLES + 1)[1:]) / (1e4 - 1.0)
    bad = ~(slope_at(xs) > 0.0)
    if not bad.any():
        return upper
    first = int(np.argmax(bad))
    lo, hi = (0.0 if first == 0 else float(xs[first - 1])), float(xs[first])
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if slope_at(np.array([mid]))[0] > 0.0:
            lo = mid
        else:
            hi = mid
    return lo


@lru_cache(maxsize=64)
def _distortion(model: CameraModel, params: tuple[float, ...]) -> _Distortion:
    if model.is_fisheye:
        coefficients = tuple(params[4:8])

        def fisheye_slope(theta: FloatArray) -> FloatArray:
            return _fisheye_theta_d(coefficients, theta)[1]

        limit = _first_non_increasing(fisheye_slope, _MAX_ANGLE_RAD)
        return _Distortion(fisheye=True, coefficients=coefficients, limit=limit)
    coefficients = _brown_coefficients(model, params)
    if not any(coefficients[:2] + coefficients[4:]):
        return _Distortion(fisheye=False, coefficients=coefficients, limit=np.inf)

    def radial_slope(r: FloatArray) -> FloatArray:
        r2 = r * r
        radial, d_radial, denominator = _brown_radial(coefficients, r2)
        # d/dr (r R(r²)) = R + 2 r² R'; a pole of the rational factor ends the range as well.
        return np.where(denominator > 0.0, radial + 2.0 * r2 * d_radial, -1.0)

    # Search out to 89.9 degrees off-axis; beyond that a pinhole camera sees nothing useful.
    limit = _first_non_increasing(radial_slope, float(np.tan(np.radians(89.9))))
    if limit >= float(np.tan(np.radians(89.9))):
        limit = np.inf
    return _Distortion(fisheye=False, coefficients=coefficients, limit=limit)


def _distortion_of(intrinsics: CameraIntrinsics) -> _Distortion:
    return _distortion(intrinsics.model, tuple(intrinsics.params))


def _as_points(points: NDArray[np.floating[Any]], dim: int) -> FloatArray:
    array = np.asarray(points, dtype=np.float64)
    if array.ndim != 2 or array.shape[1] != dim:
        raise ValueError(f"expected an (N, {dim}) array, got shape {array.shape}")
    return array


def _brown_distort(
    coefficients: tuple[float, ...], x: FloatArray, y: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """Distorted (x_d, y_d) and the Jacobian d(x_d, y_d)/d(x, y), which is symmetric: (j_xx, j_xy, j_yy)."""
    p1, p2 = coefficients[2], coefficients[3]
    xx, yy, xy = x * x, y * y, x * y
    r2 = xx + yy
    radial, d_radial, _ = _brown_radial(coefficients, r2)
    xd = x * radial + 2.0 * p1 * xy + p2 * (r2 + 2.0 * xx)
    yd = y * radial + p1 * (r2 + 2.0 * yy) + 2.0 * p2 * xy
    j_xx = radial + 2.0 * xx * d_radial + 2.0 * p1 * y + 6.0 * p2 * x
    j_xy = 2.0 * xy * d_radial + 2.0 * p1 * x + 2.0 * p2 * y
    j_yy = radial + 2.0 * yy * d_radial + 6.0 * p1 * y + 2.0 * p2 * x
    return xd, yd, j_xx, j_xy, j_yy


def _fisheye_scale(coefficients: tuple[float, ...], rho: FloatArray, z: FloatArray) -> FloatArray:
    """θ_d / ρ for points at off-axis distance ρ and depth z (the limit 1/z as ρ -> 0)."""
    theta = np.arctan2(rho, z)
    theta_d, _ = _fisheye_theta_d(coefficients, theta)
    safe = rho > 1e-300
    return np.where(safe, theta_d / np.where(safe, rho, 1.0), 1.0 / z)


def distort_normalized(intrinsics: CameraIntrinsics, normalized: NDArray[np.floating[Any]]) -> FloatArray:
    """Apply the model's distortion to normalized coordinates (x/z, y/z), (N, 2) -> (N, 2).

    For `OPENCV_FISHEYE` the result is θ_d (x, y) / r with θ = atan(r), as COLMAP defines it. Points
    beyond the monotonic range are distorted all the same (`project` is what marks them invalid).
    """
    xy = _as_points(normalized, 2)
    distortion = _distortion_of(intrinsics)
    if distortion.is_identity:
        return xy.copy()
    if distortion.fisheye:
        scale = _fisheye_scale(distortion.coefficients, np.hypot(xy[:, 0], xy[:, 1]), np.ones(len(xy)))
        return xy * scale[:, None]
    xd, yd, *_ = _brown_distort(distortion.coefficients, xy[:, 0], xy[:, 1])
    return np.stack([xd, yd], axis=1)


def _fisheye_theta(distortion: _Distortion, theta_d: FloatArray) -> FloatArray:
    """Invert θ_d(θ) on [0, limit] by Newton's method kept inside the range; NaN where θ_d is beyond it."""
    coefficients = distortion.coefficients
    theta_d_max = float(_fisheye_theta_d(coefficients, np.array([distortion.limit]))[0][0])
    theta = np.clip(theta_d, 0.0, distortion.limit)
    active = np.flatnonzero(np.isfinite(theta_d))
    for _ in range(_MAX_ITERATIONS):
        value, slope = _fisheye_theta_d(coefficients, theta[active])
        step = (value - theta_d[active]) / np.maximum(slope, 1e-12)
        theta[active] = np.clip(theta[active] - step, 0.0, distortion.limit)
        active = active[np.abs(step) >= _STEP_TOLERANCE * (1.0 + theta[active])]
        if active.size == 0:
            break
    residual = np.abs(_fisheye_theta_d(coefficients, theta)[0] - theta_d)
    ok = (theta_d <= theta_d_max) & (residual < UNDISTORT_TOLERANCE)
    return np.where(ok, theta, np.nan)


def _brown_undistort(distortion: _Distortion, xd: FloatArray, yd: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Invert the Brown distortion by Newton's method kept inside the monotonic radius; NaN if unsolved."""
    coefficients = distortion.coefficients
    x, y = xd.copy(), yd.copy()
    limit = distortion.limit * (1.0 - 1e-12)
    active = np.flatnonzero(np.isfinite(xd) & np.isfinite(yd))
    for _ in range(_MAX_ITERATIONS):
        xa, ya = x[active], y[active]
        fx, fy, a, b, d = _brown_distort(coefficients, xa, ya)
        rx, ry = fx - xd[active], fy - yd[active]
        det = a * d - b * b
        det = np.where(np.abs(det) > 1e-12, det, 1e-12)
        dx, dy = (d * rx - b * ry) / det, (a * ry - b * rx) / det
        xa, ya = xa - dx, ya - dy
        if np.isfinite(limit):
            radius = np.hypot(xa, ya)
            shrink = np.where(radius > limit, limit / np.maximum(radius, 1e-300), 1.0)
            xa, ya = xa * shrink, ya * shrink
        x[active], y[active] = xa, ya
        active = active[np.abs(dx) + np.abs(dy) >= _STEP_TOLERANCE * (1.0 + np.abs(xa) + np.abs(ya))]
        if active.size == 0:
            break
    fx, fy, a, b, d = _brown_distort(coefficients, x, y)
    residual = np.hypot(fx - xd, fy - yd)
    det = a * d - b * b
    ok = (residual < UNDISTORT_TOLERANCE) & (det > 0.0) & (np.hypot(x, y) < distortion.limit)
    return np.where(ok, x, np.nan), np.where(ok, y, np.nan)


def undistort_normalized(intrinsics: CameraIntrinsics, distorted: NDArray[np.floating[Any]]) -> FloatArray:
    """Invert `distort_normalized`: distorted normalized coordinates (N, 2) -> undistorted (N, 2).

    Iterative (Newton), converged to a residual below `UNDISTORT_TOLERANCE` (1e-12) in normalized units.
    Rows that no point inside the monotonic range maps to (and, for the fisheye, angles of 90 degrees
    or more, which have no normalized coordinates) come back NaN.
    """
    xy = _as_points(distorted, 2)
    distortion = _distortion_of(intrinsics)
    if distortion.is_identity:
        return xy.copy()
    if distortion.fisheye:
        theta_d = np.hypot(xy[:, 0], xy[:, 1])
        theta = _fisheye_theta(distortion, theta_d)
        theta = np.where(theta < _MAX_ANGLE_RAD, theta, np.nan)
        safe = theta_d > 1e-300
        scale = np.where(safe, np.tan(theta) / np.where(safe, theta_d, 1.0), 1.0)
        return xy * scale[:, None]
    x, y = _brown_undistort(distortion, xy[:, 0], xy[:, 1])
    return np.stack([x, y], axis=1)


def _focal_and_centre(intrinsics: CameraIntrinsics) -> tuple[FloatArray, FloatArray]:
    fx, fy, cx, cy = focal_and_centre(intrinsics)
    return np.array([fx, fy]), np.array([cx, cy])


def project(intrinsics: CameraIntrinsics, points_cam: NDArray[np.floating[Any]]) -> tuple[FloatArray, BoolArray]:
    """Project camera-frame points (N, 3), OpenCV axes, to COLMAP pixel coordinates (N, 2).

    Returns `(pixels, valid)`. `valid` is True where the point is in front of the camera (z > 0), within
    the monotonic range of the distortion (and, for Brown models, where the distortion's Jacobian keeps
    its orientation), and lands inside the image, [0, width) x [0, height). Pixels of points with
    z <= 0 are NaN; other invalid points still get their (meaningless) projection.
    """
    points = _as_points(points_cam, 3)
    x, y, z = points[:, 0], points[:, 1], points[:, 2]
    in_front = z > 0.0
    safe_z = np.where(in_front, z, 1.0)
    distortion = _distortion_of(intrinsics)
    if distortion.fisheye:
        rho = np.hypot(x, y)
        scale = _fisheye_scale(distortion.coefficients, rho, safe_z)
        distorted = np.stack([x * scale, y * scale], axis=1)
        in_range = np.arctan2(rho, safe_z) <= distortion.limit
    else:
        normalized = np.stack([x / safe_z, y / safe_z], axis=1)
        if distortion.is_identity:
            distorted, in_range = normalized, np.ones(len(points), dtype=bool)
        else:
            xd, yd, a, b, d = _brown_distort(distortion.coefficients, normalized[:, 0], normalized[:, 1])
            distorted = np.stack([xd, yd], axis=1)
            det = a * d - b * b
            in_range = (np.hypot(normalized[:, 0], normalized[:, 1]) < distortion.limit) & (det > 0.0)
    focal, centre = _focal_and_centre(intrinsics)
    pixels = distorted * focal + centre
    pixels[~in_front] = np.nan
    inside = (
        (pixels[:, 0] >= 0.0)
        & (pixels[:, 0] < intrinsics.width)
        & (pixels[:, 1] >= 0.0)
        & (pixels[:, 1] < intrinsics.height)
    )
    return pixels, in_front & in_range & inside


def unproject(intrinsics: CameraIntrinsics, pixels: NDArray[np.floating[Any]]) -> FloatArray:
    """Unit ray directions (N, 3), OpenCV camera axes, through COLMAP pixel coordinates (N, 2).

    Rows are NaN where the pixel lies outside the distortion's monotonic range (no ray maps there).
    For the fisheye the ray is built from the angle θ directly, so it stays exact up to 90 degrees.
    """
    uv = _as_points(pixels, 2)
    focal, centre = _focal_and_centre(intrinsics)
    distorted = (uv - centre) / focal
    distortion = _distortion_of(intrinsics)
    if distortion.fisheye:
        theta_d = np.hypot(distorted[:, 0], distorted[:, 1])
        theta = _fisheye_theta(distortion, theta_d)
        safe = theta_d > 1e-300
        scale = np.where(safe, np.sin(theta) / np.where(safe, theta_d, 1.0), 1.0)
        return np.column_stack([distorted * scale[:, None], np.cos(theta)])
    normalized = undistort_normalized(intrinsics, distorted)
    rays = np.column_stack([normalized, np.ones(len(normalized))])
    return rays / np.linalg.norm(rays, axis=1, keepdims=True)


_RAY_CACHE_SIZE = 8
_ray_cache: OrderedDict[tuple[CameraModel, int, int, tuple[float, ...]], FloatArray] = OrderedDict()


def pixel_rays(intrinsics: CameraIntrinsics) -> FloatArray:
    """Unit ray directions (H, W, 3), OpenCV camera axes, through every pixel centre (u + 0.5, v + 0.5).

    The result is cached per camera (the last 8 distinct intrinsics) and read-only; NaN marks pixels
    outside the distortion's monotonic range.
    """
    key = (intrinsics.model, intrinsics.width, intrinsics.height, tuple(intrinsics.params))
    rays = _ray_cache.get(key)
    if rays is None:
        u, v = np.meshgrid(
            np.arange(intrinsics.width) + PIXEL_CENTRE_OFFSET, np.arange(intrinsics.height) + PIXEL_CENTRE_OFFSET
        )
        rays = unproject(intrinsics, np.column_stack([u.ravel(), v.ravel()]))
        rays = rays.reshape(intrinsics.height, intrinsics.width, 3)
        rays.setflags(write=False)
        _ray_cache[key] = rays
        if len(_ray_cache) > _RAY_CACHE_SIZE:
            _ray_cache.popitem(last=False)
    else:
        _ray_cache.move_to_end(key)
    return rays


def scaled_intrinsics(intrinsics: CameraIntrinsics, factor: int) -> PixelCamera:
    """The same camera sampled `factor` times finer in each direction (for supersampling).

    Pixel (i, j) of the result covers the sub-pixel centred at ((i + 0.5) / factor, (j + 0.5) / factor)
    of the original image: focal lengths and principal point scale by `factor` (COLMAP's convention puts
    the image corner at 0, so no half-pixel shift is needed); distortion, defined on normalized
    coordinates, is unchanged.
    """
    if factor < 1:
        raise ValueError(f"scale factor must be a positive integer, got {factor}")
    names = intrinsics.model.param_names
    scaled_names = {"f", "fx", "fy", "cx", "cy"}
    params = tuple(p * factor if n in scaled_names else p for n, p in zip(names, intrinsics.params, strict=True))
    return PixelCamera(intrinsics.model, intrinsics.width * factor, intrinsics.height * factor, params)
