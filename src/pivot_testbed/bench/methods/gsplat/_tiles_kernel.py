"""gsplat's per-pixel compositing loops, compiled with Numba: the fast path of `_composite`.

The same fragments as the vectorized PyTorch form (a pixel sees the Gaussians whose box holds it, nearest
first; alpha = min(0.999, o exp(-sigma)), skipped below 1/255, stopped before the transmittance reaches
1e-4), visited the way gsplat's CUDA kernels visit them: 16x16 tiles, each with the list of Gaussians whose
box touches it, every pixel walking that list and stopping at the cut-off, so fragments behind opaque
surfaces cost nothing and nothing per fragment is stored. The backward pass walks each pixel's list back
to front from its last drawn Gaussian, recovering the transmittance by division as gsplat does.

Tiles run in parallel (`prange`); each (tile, Gaussian) entry accumulates its own gradient, which the
caller sums per Gaussian in a fixed order, so results do not depend on how threads split the tiles.
`cache=True` keeps the compiled code beside this file (or in Numba's user cache), so only the first
process compiles.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import NDArray

TILE_PX = 16
_ALPHA_THRESHOLD = 1.0 / 255.0
_MAX_ALPHA = 0.999
_MIN_TRANSMITTANCE = 1e-4


@numba.njit(cache=True, nogil=True, inline="always")
def _tile_pixels(tile: int, tiles_x: int, tiles_y: int, width: int, height: int) -> tuple[int, int, int, int]:
    """Columns [x0, x1) and rows [y0, y1) (tall image) of tile `tile` (camera-major, then row-major)."""
    camera = tile // (tiles_x * tiles_y)
    in_camera = tile - camera * tiles_x * tiles_y
    ty = in_camera // tiles_x
    tx = in_camera - ty * tiles_x
    x0 = tx * TILE_PX
    y0 = ty * TILE_PX
    return x0, min(x0 + TILE_PX, width), camera * height + y0, camera * height + min(y0 + TILE_PX, height)


@numba.njit(cache=True, nogil=True, parallel=True)
def composite_forward(
    tile_start: NDArray[np.int64],
    entries: NDArray[np.int64],
    boxes: NDArray[np.int64],
    gaussians: NDArray[np.float64],
    colors: NDArray[np.float64],
    tiles_x: int,
    tiles_y: int,
    width: int,
    height: int,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int64]]:
    """Colour sums [P, D], final transmittance [P] and last drawn entry [P] (-1: none) of the tall image.

    `entries` are indices into the pairs (nearest first within each tile's run `tile_start[t]:tile_start[t+1]`);
    per pair, `boxes` [V, 4] = x0, x1, y0, y1 (tall rows) and `gaussians` [V, 6] = mean x, mean y (tall),
    conic xx, xy, yy, opacity.
    """
    n_tiles = len(tile_start) - 1
    n_pixels = n_tiles // (tiles_x * tiles_y) * width * height
    n_channels = colors.shape[1]
    accumulated = np.zeros((n_pixels, n_channels))
    transmittance_out = np.ones(n_pixels)
    last_out = np.full(n_pixels, -1, dtype=np.int64)
    for tile in numba.prange(n_tiles):
        x_first, x_end, y_first, y_end = _tile_pixels(tile, tiles_x, tiles_y, width, height)
        start, end = tile_start[tile], tile_start[tile + 1]
        for y in range(y_first, y_end):
            for x in range(x_first, x_end):
                pixel = y * width + x
                transmittance = 1.0
                last = -1
                for k in range(start, end):
                    g = entries[k]
                    if x < boxes[g, 0] or x >= boxes[g, 1] or y < boxes[g, 2] or y >= boxes[g, 3]:
                        continue
                    dx = gaussians[g, 0] - (x + 0.5)
                    dy = gaussians[g, 1] - (y + 0.5)
                    sigma = 0.5 * (gaussians[g, 2] * dx * dx + gaussians[g, 4] * dy * dy) + gaussians[g, 3] * dx * dy
                    alpha = min(_MAX_ALPHA, gaussians[g, 5] * math.exp(-sigma))
                    if sigma < 0.0 or alpha < _ALPHA_THRESHOLD:
                        continue
                    after = transmittance * (1.0 - alpha)
                    if after <= _MIN_TRANSMITTANCE:
                        break
                    weight = alpha * transmittance
                    for d in range(n_channels):
                        accumulated[pixel, d] += weight * colors[g, d]
                    transmittance = after
                    last = k
                transmittance_out[pixel] = transmittance
                last_out[pixel] = last
    return accumulated, transmittance_out, last_out


@numba.njit(cache=True, nogil=True, parallel=True)
def composite_backward(
    tile_start: NDArray[np.int64],
    entries: NDArray[np.int64],
    boxes: NDArray[np.int64],
    gaussians: NDArray[np.float64],
    colors: NDArray[np.float64],
    tiles_x: int,
    tiles_y: int,
    width: int,
    height: int,
    transmittance_final: NDArray[np.float64],
    last_drawn: NDArray[np.int64],
    grad_accumulated: NDArray[np.float64],
    grad_alpha: NDArray[np.float64],
) -> NDArray[np.float64]:
    """Gradient per entry [n_entries, 8 + D]: mean x, y, conic xx, xy, yy, opacity, |mean x|, |mean y|, colours.

    The |mean| columns are gsplat's `absgrad`: the sum over pixels of each pixel's absolute contribution.
    """
    n_tiles = len(tile_start) - 1
    n_channels = colors.shape[1]
    grads = np.zeros((len(entries), 8 + n_channels))
    for tile in numba.prange(n_tiles):
        x_first, x_end, y_first, y_end = _tile_pixels(tile, tiles_x, tiles_y, width, height)
        start = tile_start[tile]
        behind = np.zeros(n_channels)
        for y in range(y_first, y_end):
            for x in range(x_first, x_end):
                pixel = y * width + x
                last = last_drawn[pixel]
                if last < 0:
                    continue
                final = transmittance_final[pixel]
                transmittance = final
                behind[:] = 0.0
                grad_alpha_pixel = grad_alpha[pixel] * final
                for k in range(last, start - 1, -1):
                    g = entries[k]
                    if x < boxes[g, 0] or x >= boxes[g, 1] or y < boxes[g, 2] or y >= boxes[g, 3]:
                        continue
                    dx = gaussians[g, 0] - (x + 0.5)
                    dy = gaussians[g, 1] - (y + 0.5)
                    conic_xx, conic_xy, conic_yy = gaussians[g, 2], gaussians[g, 3], gaussians[g, 4]
                    sigma = 0.5 * (conic_xx * dx * dx + conic_yy * dy * dy) + conic_xy * dx * dy
                    falloff = math.exp(-sigma)
                    raw = gaussians[g, 5] * falloff
                    alpha = min(_MAX_ALPHA, raw)
                    if sigma < 0.0 or alpha < _ALPHA_THRESHOLD:
                        continue
                    inverse = 1.0 / (1.0 - alpha)
                    transmittance *= inverse  # now the transmittance in front of this Gaussian
                    weight = alpha * transmittance
                    grad_alpha_k = grad_alpha_pixel * inverse
                    for d in range(n_channels):
                        upstream = grad_accumulated[pixel, d]
                        grads[k, 8 + d] += weight * upstream
                        grad_alpha_k += (colors[g, d] * transmittance - behind[d] * inverse) * upstream
                        behind[d] += weight * colors[g, d]
                    if raw <= _MAX_ALPHA:
                        grad_sigma = -alpha * grad_alpha_k
                        grad_x = grad_sigma * (conic_xx * dx + conic_xy * dy)
                        grad_y = grad_sigma * (conic_yy * dy + conic_xy * dx)
                        grads[k, 0] += grad_x
                        grads[k, 1] += grad_y
                        grads[k, 2] += 0.5 * dx * dx * grad_sigma
                        grads[k, 3] += dx * dy * grad_sigma
                        grads[k, 4] += 0.5 * dy * dy * grad_sigma
                        grads[k, 5] += falloff * grad_alpha_k
                        grads[k, 6] += abs(grad_x)
                        grads[k, 7] += abs(grad_y)
    return grads
