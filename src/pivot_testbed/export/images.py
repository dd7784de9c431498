"""Putting images into an export: hard links (else copies) of the captured files, and integer downscales.

A downscale by n keeps nerfstudio's `downscale_factor` convention: the image is `floor(w / n)` x
`floor(h / n)` pixels and the intrinsics are fx/n, fy/n, cx/n, cy/n with the distortion unchanged. To make
that exact, the right and bottom `w mod n`, `h mod n` pixels are cut and every n x n block is averaged
(`PIL.Image.reduce`), so pixel edges map onto pixel edges and no resampling shifts the image.
"""

from __future__ import annotations

from enum import StrEnum
from pathlib import Path

from PIL import Image

from pivot_testbed import fsutil
from pivot_testbed.scene.model import Intrinsics

JPEG_QUALITY = 95
"""Quality of JPEG files the export writes itself (downscales, undistorted training images)."""


class Placement(StrEnum):
    LINKED = "linked"
    COPIED = "copied"
    WRITTEN = "written"
    """A new file (undistorted)."""


def link_or_copy(source: Path, target: Path) -> Placement:
    """Hard-link `source` at `target`; copy it where links are impossible (another file system, no support)."""
    return Placement.LINKED if fsutil.link_or_copy(source, target) else Placement.COPIED


def image_size(path: Path) -> tuple[int, int]:
    """(width, height) in pixels, from the file header."""
    try:
        with Image.open(path) as image:
            return image.size
    except FileNotFoundError:
        raise FileNotFoundError(f"{path}: image not found") from None
    except OSError as error:
        raise ValueError(f"{path}: not a readable image ({error})") from None


def save_image(image: Image.Image, target: Path) -> None:
    target.parent.mkdir(parents=True, exist_ok=True)
    if target.suffix.lower() in (".jpg", ".jpeg"):
        image.save(target, quality=JPEG_QUALITY)
    else:
        image.save(target)


def write_downscaled(source: Path, target: Path, factor: int, captured: Path | None = None) -> tuple[int, int]:
    """Write `source` reduced by the integer `factor` (see the module docstring); return the new size.

    `captured` names the file in errors when `source` is a link or copy of it (the export's staging folder
    is hidden and removed on failure, so its paths would mean nothing to the user).
    """
    name = captured or source
    try:
        with Image.open(source) as opened:
            image = opened.convert("RGB") if opened.mode not in ("RGB", "RGBA", "L") else opened.copy()
    except FileNotFoundError:
        raise FileNotFoundError(f"{name}: image not found") from None
    except OSError as error:  # PIL's "cannot identify image file", "image file is truncated" ...
        raise ValueError(f"{name}: not a readable image ({error})") from None
    width, height = image.width // factor, image.height // factor
    if width == 0 or height == 0:
        raise ValueError(f"{name}: {image.width}x{image.height} is too small to downscale by {factor}")
    reduced = image.crop((0, 0, width * factor, height * factor)).reduce(factor)
    save_image(reduced, target)
    return width, height


def downscaled_intrinsics(intrinsics: Intrinsics, factor: int) -> Intrinsics:
    """The intrinsics of the image `write_downscaled` writes: focal lengths and principal point / factor."""
    params = list(intrinsics.params)
    for index, name in enumerate(intrinsics.model.param_names):
        if name in ("f", "fx", "fy", "cx", "cy"):
            params[index] = params[index] / factor
    return intrinsics.model_copy(
        update={"width": intrinsics.width // factor, "height": intrinsics.height // factor, "params": params}
    )
