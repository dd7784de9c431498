"""The disc z-buffer of the splatting renderer, compiled with Numba.

Why compiled: every visible point covers up to (2 * max_radius_px + 1)² pixels, so a frame of a trained
cloud is millions of (point, pixel) fragments. The vectorized numpy form materialized them as arrays,
most of the built-in method's render time; these loops visit the same fragments without storing them
(`benchmarks/splat_speed.py` compares the two). They run in one thread (`pivot bench run --jobs` already
keeps every core on a run of its own), so the sums are accumulated in a fixed order and the result is
deterministic. `cache=True` keeps the compiled code beside this file (where that is read-only, in
Numba's user cache or ``NUMBA_CACHE_DIR``), so only the first process compiles.

The arithmetic follows the renderer's definition (see `splat.py`): a point sits at a sub-pixel position
in its pixel, covers the pixels whose centre lies within its screen radius (always its own pixel), with a
Gaussian weight of sigma = radius / 2 (at least 0.5 px); a pixel shows the discs lying at most
`band` (the point's depth band) behind the nearest disc there.
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray


@numba.njit(cache=True, nogil=True)
def _disc_bounds(column: int, radius: float, size: int) -> tuple[int, int]:
    """First and one-past-last pixel index a disc of `radius` centred in pixel `column` may cover (the
    centre lies within half a pixel of the pixel's centre, so no covered pixel is further than
    ``ceil(radius)``)."""
    reach = int(np.ceil(radius))
    return max(0, column - reach), min(size, column + reach + 1)


@numba.njit(cache=True, nogil=True)
def splat_discs(
    column: NDArray[np.int64],
    row: NDArray[np.int64],
    offset_u: NDArray[np.float32],
    offset_v: NDArray[np.float32],
    radius_px: NDArray[np.float64],
    depth: NDArray[np.float32],
    band: NDArray[np.float32],
    rgb: NDArray[np.float32],
    width: int,
    height: int,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Weighted colour sums (H * W, 3) and weights (H * W,) of the nearest surface's discs at each pixel.

    Per point: its pixel (`column`, `row`), its offset from that pixel's centre (pixels), its screen radius
    (pixels), depth, depth band (same unit as depth) and colour in [0, 1]. Two passes over the discs: the
    nearest depth at each pixel, then the weights of the discs within their band of it.
    """
    nearest = np.full(width * height, np.inf, dtype=np.float32)
    total = np.zeros(width * height, dtype=np.float64)
    sums = np.zeros((width * height, 3), dtype=np.float64)
    for visit in range(2):  # 0: lower `nearest` to each covered pixel's depth; 1: add the front discs' weights
        accumulate = visit == 1
        for i in range(len(column)):
            r2 = np.float32(radius_px[i] * radius_px[i])
            reach2 = max(r2, np.float32(0.5))  # the pixel holding the point is always covered
            sigma2 = max(np.float32(0.25) * r2, np.float32(0.25))
            u0, u1 = _disc_bounds(column[i], radius_px[i], width)
            v0, v1 = _disc_bounds(row[i], radius_px[i], height)
            for v in range(v0, v1):
                ey = np.float64(v - row[i]) - np.float64(offset_v[i])
                for u in range(u0, u1):
                    ex = np.float64(u - column[i]) - np.float64(offset_u[i])
                    d2 = ex * ex + ey * ey
                    if d2 > reach2:
                        continue
                    p = v * width + u
                    if not accumulate:
                        nearest[p] = min(nearest[p], depth[i])
                    elif depth[i] <= nearest[p] + band[i]:
                        weight = np.float32(np.exp(-0.5 * d2 / sigma2))
                        total[p] += weight
                        for c in range(3):
                            sums[p, c] += weight * rgb[i, c]
    return sums, total
