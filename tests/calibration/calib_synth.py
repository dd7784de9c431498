"""Synthetic calibration views with known intrinsics: boards rendered by inverse mapping.

A board is a printed sheet (a texture in board coordinates: metres, x right, y down, the board plane
z = 0). A view places it in front of the camera (`cam_point = R @ board_point + t`) and renders every
output pixel by following its ray: undistort the pixel (OpenCV's iterative undistortion, pinhole or
fisheye, run to convergence), intersect the board plane, sample the texture bilinearly. Each pixel is
the mean of 3x3 sub-pixel rays (anti-aliasing). Pixel coordinates follow OpenCV: the centre of the
top-left pixel is (0, 0), so the true camera matrices here are in OpenCV's convention.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Literal

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

SUPERSAMPLE = 3
TEXELS_PER_SQUARE = 128
BACKGROUND = 96.0
"""Grey level (0-255) of everything that is not the sheet."""


@dataclass(frozen=True)
class SyntheticCamera:
    """A camera with known OpenCV intrinsics (OpenCV pixel convention)."""

    model: Literal["opencv", "fisheye"]
    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    dist: tuple[float, ...]
    """OpenCV pinhole k1 k2 p1 p2 [k3], or fisheye k1 k2 k3 k4."""

    @property
    def camera_matrix(self) -> NDArray[np.float64]:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def project(self, points_cam: NDArray[np.float64]) -> NDArray[np.float64]:
        """Pixels (N, 2) of camera-frame points (N, 3)."""
        zero = np.zeros(3)
        pts = points_cam.reshape(-1, 1, 3).astype(np.float64)
        if self.model == "fisheye":
            pixels, _ = cv2.fisheye.projectPoints(pts, zero, zero, self.camera_matrix, np.array(self.dist))
        else:
            pixels, _ = cv2.projectPoints(pts, zero, zero, self.camera_matrix, np.array(self.dist))
        return np.asarray(pixels).reshape(-1, 2)

    def rays(self, pixels: NDArray[np.float64]) -> NDArray[np.float64]:
        """Camera-frame ray directions (N, 3), z = 1, of pixels (N, 2): inverses of `project` to ~1e-9 px."""
        criteria = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 20, 1e-10)
        distorted = pixels.reshape(-1, 1, 2).astype(np.float64)
        # The fisheye inverse holds while rays stay within 90 degrees of the optical axis (true here).
        undistort = cv2.fisheye.undistortPoints if self.model == "fisheye" else cv2.undistortPoints
        normalized = undistort(distorted, self.camera_matrix, np.array(self.dist), criteria=criteria).reshape(-1, 2)
        return np.concatenate([normalized, np.ones((len(normalized), 1))], axis=1)

    @cached_property
    def pixel_rays(self) -> NDArray[np.float32]:
        """Rays (H*S, W*S, 3) of the sub-pixel sample points, S = SUPERSAMPLE."""
        offsets = (np.arange(SUPERSAMPLE) + 0.5) / SUPERSAMPLE - 0.5
        us = (np.arange(self.width)[:, None] + offsets[None, :]).ravel()
        vs = (np.arange(self.height)[:, None] + offsets[None, :]).ravel()
        grid = np.stack(np.meshgrid(us, vs), axis=-1).reshape(-1, 2)
        rays = self.rays(grid)
        return rays.reshape(len(vs), len(us), 3).astype(np.float32)


@dataclass(frozen=True)
class Sheet:
    """A printed board: a grey texture (0-255) whose top-left texel edge is at board point `origin_m`."""

    texture: NDArray[np.uint8]
    metres_per_texel: float
    origin_m: tuple[float, float]
    points: NDArray[np.float64] = field(repr=False)
    """Board points the detector should find (N, 3), metres, z = 0."""

    @property
    def extent_m(self) -> NDArray[np.float64]:
        """The sheet's four corners in board coordinates (4, 3)."""
        h, w = self.texture.shape
        x0, y0 = self.origin_m
        x1, y1 = x0 + w * self.metres_per_texel, y0 + h * self.metres_per_texel
        return np.array([[x0, y0, 0], [x1, y0, 0], [x1, y1, 0], [x0, y1, 0]], dtype=np.float64)


def chessboard_sheet(cols: int, rows: int, square_m: float) -> Sheet:
    """A chessboard with cols x rows inner corners (corner (i, j) at (i, j) * square) and a one-square margin."""
    n = TEXELS_PER_SQUARE
    squares = np.indices((rows + 1, cols + 1)).sum(axis=0) % 2
    pattern = np.where(np.kron(squares, np.ones((n, n))) == 0, 0, 255).astype(np.uint8)
    texture = np.pad(pattern, n, constant_values=255)
    points = np.array([[i * square_m, j * square_m, 0.0] for j in range(rows) for i in range(cols)])
    return Sheet(texture, square_m / n, (-2 * square_m, -2 * square_m), points)


def charuco_sheet(board: cv2.aruco.CharucoBoard) -> Sheet:
    """A ChArUco board (as OpenCV generates it, board origin at its top-left corner) with a one-square margin."""
    sx, sy = board.getChessboardSize()
    n = TEXELS_PER_SQUARE
    image = board.generateImage((sx * n, sy * n), marginSize=0, borderBits=1)
    texture = np.pad(image, n, constant_values=255)
    square = board.getSquareLength()
    return Sheet(texture, square / n, (-square, -square), np.asarray(board.getChessboardCorners(), np.float64))


@dataclass(frozen=True)
class View:
    rotation: NDArray[np.float64]
    """cam_from_board rotation (3, 3)."""
    translation: NDArray[np.float64]
    """cam_from_board translation (3,), metres."""

    def to_cam(self, points: NDArray[np.float64]) -> NDArray[np.float64]:
        return points @ self.rotation.T + self.translation


def random_views(
    camera: SyntheticCamera,
    sheet: Sheet,
    count: int,
    seed: int,
    tilt_deg: tuple[float, float] = (10.0, 45.0),
    fill: tuple[float, float] = (0.45, 0.75),
) -> list[View]:
    """`count` board poses that keep the whole sheet in view.

    Each board is tilted away from facing the camera by an angle in `tilt_deg` about a random in-plane
    axis, spun up to 30 degrees about its normal, and centred anywhere in the middle 70 % of the image;
    `fill` is the range of its apparent width as a fraction of the image width.
    """
    rng = np.random.default_rng(seed)
    extent = sheet.extent_m
    centre = extent.mean(axis=0)
    width_m = extent[1, 0] - extent[0, 0]
    views: list[View] = []
    while len(views) < count:
        axis_angle = rng.uniform(0.0, 2.0 * np.pi)
        tilt = np.radians(rng.uniform(*tilt_deg)) * np.array([np.cos(axis_angle), np.sin(axis_angle), 0.0])
        spin = Rotation.from_euler("z", rng.uniform(-30.0, 30.0), degrees=True)
        rotation = (spin * Rotation.from_rotvec(tilt)).as_matrix()
        target = rng.uniform([0.15 * camera.width, 0.15 * camera.height], [0.85 * camera.width, 0.85 * camera.height])
        ray = camera.rays(target[None, :])[0]
        ray = ray / np.linalg.norm(ray)
        distance = camera.fx * width_m / (rng.uniform(*fill) * camera.width)
        view = View(rotation, distance * ray - rotation @ centre)
        corners = view.to_cam(extent)
        if np.any(corners[:, 2] < 0.05):
            continue
        pixels = camera.project(corners)
        inside = (pixels[:, 0] > 2) & (pixels[:, 0] < camera.width - 3) & (pixels[:, 1] > 2)
        if np.all(inside & (pixels[:, 1] < camera.height - 3)):
            views.append(view)
    return views


def render(
    camera: SyntheticCamera, sheet: Sheet, view: View, noise_seed: int, noise_sigma: float = 1.5
) -> NDArray[np.uint8]:
    """The grey image (H, W) uint8 of `sheet` seen in `view`, with Gaussian sensor noise (grey levels).

    Only the sub-pixels inside the sheet's bounding box (from its projected outline) are traced.
    """
    s = SUPERSAMPLE
    sampled = np.full((camera.height * s, camera.width * s), BACKGROUND, dtype=np.float32)
    x0, y0, x1, y1 = _outline_box(camera, sheet, view)
    rays = camera.pixel_rays[y0 * s : y1 * s, x0 * s : x1 * s]
    rotation = view.rotation.astype(np.float32)
    # Board coordinates of the ray through each sample: cam = R b + t  =>  b = R^T (lambda d - t), b_z = 0.
    d_board = rays @ rotation  # (R^T d) per row
    t_board = (rotation.T @ view.translation.astype(np.float32)).astype(np.float32)
    with np.errstate(divide="ignore", invalid="ignore"):
        lam = t_board[2] / d_board[..., 2]
    behind = ~(lam > 0)
    map_x = (lam * d_board[..., 0] - t_board[0] - sheet.origin_m[0]) / sheet.metres_per_texel - 0.5
    map_y = (lam * d_board[..., 1] - t_board[1] - sheet.origin_m[1]) / sheet.metres_per_texel - 0.5
    map_x[behind] = -1e6
    map_y[behind] = -1e6
    sampled[y0 * s : y1 * s, x0 * s : x1 * s] = cv2.remap(
        sheet.texture.astype(np.float32), map_x.astype(np.float32), map_y.astype(np.float32), cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_CONSTANT, borderValue=BACKGROUND,
    )  # fmt: skip
    image = cv2.resize(sampled, (camera.width, camera.height), interpolation=cv2.INTER_AREA)
    noise = np.random.default_rng(noise_seed).normal(0.0, noise_sigma, image.shape)
    return np.clip(np.rint(image + noise), 0, 255).astype(np.uint8)


def _outline_box(camera: SyntheticCamera, sheet: Sheet, view: View) -> tuple[int, int, int, int]:
    """Pixel box (x0, y0, x1, y1), end exclusive, holding the sheet's projected outline plus 2 px."""
    corners = sheet.extent_m
    t = np.linspace(0.0, 1.0, 50)[:, None]
    outline = np.concatenate([corners[i] + t * (corners[(i + 1) % 4] - corners[i]) for i in range(4)])
    pixels = camera.project(view.to_cam(outline))
    x0, y0 = np.floor(pixels.min(axis=0)).astype(int) - 2
    x1, y1 = np.ceil(pixels.max(axis=0)).astype(int) + 3
    return max(x0, 0), max(y0, 0), min(x1, camera.width), min(y1, camera.height)


def render_views(camera: SyntheticCamera, sheet: Sheet, views: list[View], seed: int) -> list[NDArray[np.uint8]]:
    return [render(camera, sheet, view, noise_seed=seed + i) for i, view in enumerate(views)]
