"""gsplat's per-pixel compositing loops, compiled with Numba: the fast path of `_composite`.

The same fragments as the vectorized PyTorch form (a pixel sees the Gaussians whose box holds it, nearest
first; alpha = min(0.999, o exp(-sigma)), skipped below 1/255, stopped before the transmittance reaches
1e-4), in tiles as gsplat's CUDA kernels do: each tile has the list of Gaussians whose box touches it, nearest
first. Where gsplat's threads (one per pixel) each walk the whole list, here the list is walked once per
tile and each Gaussian visits only the tile's pixels inside its box, which keep their own transmittance
and stop at the cut-off; each pixel still sees its Gaussians in depth order, so the arithmetic is the
per-pixel loop's, and fragments behind opaque surfaces cost a flag test. Nothing per fragment is stored.
The backward pass walks the list back to front from the tile's last drawn Gaussian, each pixel recovering
its transmittance by division from the final one, as gsplat does.

The loops run in one thread: on the shared 2-core machines Numba's OpenMP threads, spinning between
calls, made a training step up to 10x slower (10k Gaussians at 320x180: 1.2 s against 0.10-0.14 s with
one thread, with workqueue threads or with OMP_WAIT_POLICY=PASSIVE), and at a load average of 4 two
threads were no faster than one; `pivot bench run --jobs` gives each core a run of its own anyway. Each
(tile, Gaussian) entry accumulates its own gradient, summed per Gaussian by the caller in a fixed order.
`cache=True` keeps the compiled code beside this file (or in Numba's user cache), so only the first
process compiles.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import NDArray

_ALPHA_THRESHOLD = 1.0 / 255.0
_MAX_ALPHA = 0.999
_MIN_TRANSMITTANCE = 1e-4


@numba.njit(cache=True, nogil=True, inline="always")
def _tile_pixels(
    tile: int, tile_px: int, tiles_x: int, tiles_y: int, width: int, height: int
) -> tuple[int, int, int, int]:
    """Columns [x0, x1) and rows [y0, y1) (tall image) of tile `tile` (camera-major, then row-major)."""
    camera = tile // (tiles_x * tiles_y)
    in_camera = tile - camera * tiles_x * tiles_y
    ty = in_camera // tiles_x
    tx = in_camera - ty * tiles_x
    x0 = tx * tile_px
    y0 = ty * tile_px
    return x0, min(x0 + tile_px, width), camera * height + y0, camera * height + min(y0 + tile_px, height)


@numba.njit(cache=True, nogil=True, inline="always")
def _sigma_limit(opacity: float) -> float:
    """A Mahalanobis term sigma beyond which opacity exp(-sigma) cannot reach the 1/255 threshold (-1 when it
    never can): such a fragment is skipped without computing the exponential. The 1e-6 margin leaves the
    fragments at the threshold itself to the exact test, so the skip changes no result."""
    if opacity < _ALPHA_THRESHOLD:
        return -1.0
    return math.log(opacity / _ALPHA_THRESHOLD) + 1e-6


@numba.njit(cache=True, nogil=True)
def composite_forward(
    tile_start: NDArray[np.int64],
    entries: NDArray[np.int64],
    entry_boxes: NDArray[np.int64],
    entry_gaussians: NDArray[np.float64],
    colors: NDArray[np.float64],
    tile_px: int,
    tiles_x: int,
    tiles_y: int,
    width: int,
    height: int,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int64]]:
    """Colour sums [P, D], final transmittance [P] and last drawn entry [P] (-1: none) of the tall image.

    `entries` are indices into the pairs (nearest first within each tile's run `tile_start[t]:tile_start[t+1]`),
    `colors` [V, D] per pair; per entry (copied in entry order, so that the walk reads them in sequence),
    `entry_boxes` [E, 4] = x0, x1, y0, y1 (tall rows) and `entry_gaussians` [E, 6] = mean x, mean y (tall),
    conic xx, xy, yy, opacity.
    """
    n_tiles = len(tile_start) - 1
    n_pixels = n_tiles // (tiles_x * tiles_y) * width * height
    n_channels = colors.shape[1]
    accumulated = np.zeros((n_pixels, n_channels))
    transmittance_out = np.ones(n_pixels)
    last_out = np.full(n_pixels, -1, dtype=np.int64)
    for tile in range(n_tiles):
        x_first, x_end, y_first, y_end = _tile_pixels(tile, tile_px, tiles_x, tiles_y, width, height)
        span = x_end - x_first
        n_tile_pixels = span * (y_end - y_first)
        transmittance = np.ones(n_tile_pixels)
        last = np.full(n_tile_pixels, -1, dtype=np.int64)
        done = np.zeros(n_tile_pixels, dtype=np.bool_)
        tile_sums = np.zeros((n_tile_pixels, n_channels))
        n_done = 0
        for k in range(tile_start[tile], tile_start[tile + 1]):
            g = entries[k]
            mean_x, mean_y = entry_gaussians[k, 0], entry_gaussians[k, 1]
            conic_xx, conic_xy, conic_yy = entry_gaussians[k, 2], entry_gaussians[k, 3], entry_gaussians[k, 4]
            opacity = entry_gaussians[k, 5]
            sigma_limit = _sigma_limit(opacity)
            for y in range(max(y_first, entry_boxes[k, 2]), min(y_end, entry_boxes[k, 3])):
                dy = mean_y - (y + 0.5)
                for x in range(max(x_first, entry_boxes[k, 0]), min(x_end, entry_boxes[k, 1])):
                    p = (y - y_first) * span + (x - x_first)
                    if done[p]:
                        continue
                    dx = mean_x - (x + 0.5)
                    sigma = 0.5 * (conic_xx * dx * dx + conic_yy * dy * dy) + conic_xy * dx * dy
                    if sigma < 0.0 or sigma > sigma_limit:
                        continue
                    alpha = min(_MAX_ALPHA, opacity * math.exp(-sigma))
                    if alpha < _ALPHA_THRESHOLD:
                        continue
                    after = transmittance[p] * (1.0 - alpha)
                    if after <= _MIN_TRANSMITTANCE:
                        done[p] = True
                        n_done += 1
                        continue
                    weight = alpha * transmittance[p]
                    for d in range(n_channels):
                        tile_sums[p, d] += weight * colors[g, d]
                    transmittance[p] = after
                    last[p] = k
            if n_done == n_tile_pixels:
                break
        for y in range(y_first, y_end):
            for x in range(x_first, x_end):
                p = (y - y_first) * span + (x - x_first)
                pixel = y * width + x
                transmittance_out[pixel] = transmittance[p]
                last_out[pixel] = last[p]
                for d in range(n_channels):
                    accumulated[pixel, d] = tile_sums[p, d]
    return accumulated, transmittance_out, last_out


@numba.njit(cache=True, nogil=True)
def composite_backward(
    tile_start: NDArray[np.int64],
    entries: NDArray[np.int64],
    entry_boxes: NDArray[np.int64],
    entry_gaussians: NDArray[np.float64],
    colors: NDArray[np.float64],
    tile_px: int,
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
    for tile in range(n_tiles):
        x_first, x_end, y_first, y_end = _tile_pixels(tile, tile_px, tiles_x, tiles_y, width, height)
        span = x_end - x_first
        n_tile_pixels = span * (y_end - y_first)
        transmittance = np.empty(n_tile_pixels)
        last = np.empty(n_tile_pixels, dtype=np.int64)
        grad_alpha_final = np.empty(n_tile_pixels)  # dL/d(render alpha) * final transmittance
        upstream = np.empty((n_tile_pixels, n_channels))
        behind = np.zeros((n_tile_pixels, n_channels))  # colour sum of the Gaussians behind, so far
        tile_last = -1
        for y in range(y_first, y_end):
            for x in range(x_first, x_end):
                p = (y - y_first) * span + (x - x_first)
                pixel = y * width + x
                transmittance[p] = transmittance_final[pixel]
                last[p] = last_drawn[pixel]
                tile_last = max(tile_last, last[p])
                grad_alpha_final[p] = grad_alpha[pixel] * transmittance_final[pixel]
                for d in range(n_channels):
                    upstream[p, d] = grad_accumulated[pixel, d]
        for k in range(tile_last, tile_start[tile] - 1, -1):
            g = entries[k]
            mean_x, mean_y = entry_gaussians[k, 0], entry_gaussians[k, 1]
            conic_xx, conic_xy, conic_yy = entry_gaussians[k, 2], entry_gaussians[k, 3], entry_gaussians[k, 4]
            opacity = entry_gaussians[k, 5]
            sigma_limit = _sigma_limit(opacity)
            # this entry's gradient, summed in locals (Numba cannot keep array cells in registers)
            g_x = g_y = g_xx = g_xy = g_yy = g_opacity = g_abs_x = g_abs_y = 0.0
            g_colour = np.zeros(n_channels)
            for y in range(max(y_first, entry_boxes[k, 2]), min(y_end, entry_boxes[k, 3])):
                dy = mean_y - (y + 0.5)
                for x in range(max(x_first, entry_boxes[k, 0]), min(x_end, entry_boxes[k, 1])):
                    p = (y - y_first) * span + (x - x_first)
                    if k > last[p]:
                        continue
                    dx = mean_x - (x + 0.5)
                    sigma = 0.5 * (conic_xx * dx * dx + conic_yy * dy * dy) + conic_xy * dx * dy
                    if sigma < 0.0 or sigma > sigma_limit:
                        continue
                    falloff = math.exp(-sigma)
                    raw = opacity * falloff
                    alpha = min(_MAX_ALPHA, raw)
                    if alpha < _ALPHA_THRESHOLD:
                        continue
                    inverse = 1.0 / (1.0 - alpha)
                    transmittance[p] *= inverse  # now the transmittance in front of this Gaussian
                    weight = alpha * transmittance[p]
                    grad_alpha_k = grad_alpha_final[p] * inverse
                    for d in range(n_channels):
                        g_colour[d] += weight * upstream[p, d]
                        grad_alpha_k += (colors[g, d] * transmittance[p] - behind[p, d] * inverse) * upstream[p, d]
                        behind[p, d] += weight * colors[g, d]
                    if raw <= _MAX_ALPHA:
                        grad_sigma = -alpha * grad_alpha_k
                        grad_x = grad_sigma * (conic_xx * dx + conic_xy * dy)
                        grad_y = grad_sigma * (conic_yy * dy + conic_xy * dx)
                        g_x += grad_x
                        g_y += grad_y
                        g_xx += 0.5 * dx * dx * grad_sigma
                        g_xy += dx * dy * grad_sigma
                        g_yy += 0.5 * dy * dy * grad_sigma
                        g_opacity += falloff * grad_alpha_k
                        g_abs_x += abs(grad_x)
                        g_abs_y += abs(grad_y)
            grads[k, 0] = g_x
            grads[k, 1] = g_y
            grads[k, 2] = g_xx
            grads[k, 3] = g_xy
            grads[k, 4] = g_yy
            grads[k, 5] = g_opacity
            grads[k, 6] = g_abs_x
            grads[k, 7] = g_abs_y
            for d in range(n_channels):
                grads[k, 8 + d] = g_colour[d]
    return grads
