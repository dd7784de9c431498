"""Small frame images for frustums and the frame panel, and their packing into texture atlases.

JPEGs are decoded at reduced scale (libjpeg's DCT scaling through Pillow's `draft`), so a 4000x3000
photo costs about what its thumbnail does. An image that is missing or unreadable gives a grey
placeholder and is counted, never an exception.
"""

from __future__ import annotations

import threading
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from PIL import Image

ImageArray = NDArray[np.uint8]

THUMBNAIL_LONG_SIDE_PX = 96
"""Longest side of a frustum thumbnail (pixels)."""
ATLAS_MAX_SIDE_PX = 4096
"""Largest atlas side: WebGL guarantees 4096-pixel textures on all but the oldest devices."""
PLACEHOLDER_GREY = 200


def thumbnail_size(aspect: float, long_side_px: int = THUMBNAIL_LONG_SIDE_PX) -> tuple[int, int]:
    """(width, height) in pixels of a thumbnail of aspect `aspect` (width / height)."""
    if aspect >= 1.0:
        return long_side_px, max(1, round(long_side_px / aspect))
    return max(1, round(long_side_px * aspect)), long_side_px


def load_image(path: Path, size_px: tuple[int, int]) -> ImageArray | None:
    """The image at `path` resized to exactly `size_px` (width, height) as (H, W, 3) uint8; None if unreadable."""
    try:
        with Image.open(path) as image:
            image.draft("RGB", size_px)
            return np.asarray(image.convert("RGB").resize(size_px, Image.Resampling.BILINEAR), dtype=np.uint8)
    except (OSError, ValueError, Image.DecompressionBombError):
        return None


def fit_size(path: Path, long_side_px: int) -> tuple[int, int] | None:
    """The size of the image at `path` scaled so that its longest side is `long_side_px`; None if unreadable."""
    try:
        with Image.open(path) as image:
            width, height = image.size
    except (OSError, ValueError, Image.DecompressionBombError):
        return None
    return thumbnail_size(width / height, long_side_px)


class ThumbnailCache:
    """Thumbnails by (path, size), loaded on demand with a few threads; safe to use from several threads.

    Holds at most `max_entries` thumbnails (about 15 KB each at 96 px), dropping the oldest first.
    """

    def __init__(self, workers: int = 4, max_entries: int = 10_000) -> None:
        self._images: dict[tuple[Path, tuple[int, int]], ImageArray | None] = {}
        self._lock = threading.Lock()
        self._workers = workers
        self._max_entries = max_entries

    def get_many(self, paths: Sequence[Path | None], size_px: tuple[int, int]) -> tuple[list[ImageArray], int]:
        """Thumbnails of `paths` at `size_px` (placeholders where unreadable or None) and how many those were."""
        readable = [p for p in paths if p is not None]
        with self._lock:
            known = {p: self._images[(p, size_px)] for p in readable if (p, size_px) in self._images}
        missing = [p for p in dict.fromkeys(readable) if p not in known]
        if missing:
            with ThreadPoolExecutor(max_workers=self._workers) as pool:
                known.update(zip(missing, pool.map(lambda p: load_image(p, size_px), missing), strict=True))
            with self._lock:
                self._images.update({(p, size_px): known[p] for p in missing})
                for key in list(self._images)[: max(0, len(self._images) - self._max_entries)]:
                    del self._images[key]
        placeholder = np.full((size_px[1], size_px[0], 3), PLACEHOLDER_GREY, dtype=np.uint8)
        found = [None if p is None else known[p] for p in paths]
        return [placeholder if image is None else image for image in found], sum(image is None for image in found)


@dataclass(frozen=True, eq=False)
class Atlas:
    """Equal-sized thumbnails tiled row by row into one image, with each one's texture rectangle."""

    image: ImageArray
    """(H, W, 3) uint8."""
    uv_rects: NDArray[np.float64]
    """(M, 4) texture rectangles u0, v0, u1, v1 in [0, 1], v down from the top (glTF's convention)."""


def pack_atlases(thumbnails: Sequence[ImageArray], max_side_px: int = ATLAS_MAX_SIDE_PX) -> list[Atlas]:
    """Tile same-sized thumbnails into as few atlases of at most `max_side_px` a side as they need."""
    if not thumbnails:
        return []
    cell_h, cell_w = thumbnails[0].shape[:2]
    columns_max = max(1, max_side_px // cell_w)
    capacity = columns_max * max(1, max_side_px // cell_h)
    atlases = []
    for start in range(0, len(thumbnails), capacity):
        chunk = thumbnails[start : start + capacity]
        columns = min(columns_max, len(chunk))
        rows = -(-len(chunk) // columns)
        image = np.zeros((rows * cell_h, columns * cell_w, 3), dtype=np.uint8)
        rects = np.empty((len(chunk), 4))
        for i, thumbnail in enumerate(chunk):
            row, column = divmod(i, columns)
            image[row * cell_h : (row + 1) * cell_h, column * cell_w : (column + 1) * cell_w] = thumbnail
            rects[i] = (column / columns, row / rows, (column + 1) / columns, (row + 1) / rows)
        atlases.append(Atlas(image, rects))
    return atlases
