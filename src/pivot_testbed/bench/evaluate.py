"""Score a folder of renders against the ground truth of `eval_cameras.json`: one row per frame.

A render is `<renders>/<frame id>.png` (the id is `<trajectory>/<index>`), exactly the evaluation
camera's width x height. It is compared with the captured image pixel to pixel; every pixel counts
(a method that leaves pixels unrendered is scored on whatever it wrote there, as nerfstudio does).

Renders are 8-bit RGB or RGBA (alpha ignored, not composited). Images whose conversion is unambiguous are
converted and the conversion reported (`check_renders` returns one line per kind): 16-bit RGB(A) and
16-bit greyscale are scaled by 1/257 onto the 8-bit range, greyscale (8- or 16-bit, with or without alpha)
is repeated into R, G and B, a palette image is looked up in its palette. Any other image (1-bit, 32-bit
integer or float, CMYK ...), and a file that is no image, is an error naming the file and what it holds,
raised before any frame is scored.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image

from pivot_testbed.bench.methods.protocol import EvalCamera
from pivot_testbed.metrics import ImageMetrics
from pivot_testbed.metrics.inputs import float_rgb

RENDER_SUFFIX = ".png"


@dataclass(frozen=True)
class FrameScore:
    frame_id: str
    trajectory: str
    role: str
    psnr: float
    ssim: float
    lpips: float


def render_path(renders_dir: Path, camera: EvalCamera) -> Path:
    return renders_dir / f"{camera.id}{RENDER_SUFFIX}"


_RENDER_KINDS = {"RGB": None, "RGBA": None, "L": "8-bit greyscale", "LA": "8-bit greyscale with alpha",
                 "I;16": "16-bit greyscale", "I;16B": "16-bit greyscale", "I;16L": "16-bit greyscale",
                 "P": "palette", "PA": "palette with alpha"}  # fmt: skip
"""Pillow modes scored (None: as they are; else converted, see the module docstring)."""
_MODE_NAMES = {"1": "1-bit black and white", "I": "32-bit integer", "F": "32-bit float", "CMYK": "CMYK",
               "YCbCr": "YCbCr", "LAB": "CIELAB", "HSV": "HSV"}  # fmt: skip
ACCEPTED = "8-bit RGB or RGBA (8/16-bit greyscale, 16-bit RGB and palette images are converted)"


def _open(path: Path) -> Image.Image:
    try:
        return Image.open(path)
    except Image.DecompressionBombError as error:
        raise ValueError(f"{path}: image too large to read safely ({error})") from None
    except OSError as error:  # UnidentifiedImageError included
        raise ValueError(f"{path}: not a readable image ({error})") from None


def _sixteen_bit(image: Image.Image) -> bool:
    """Whether an RGB(A) image has 16 bits per channel (Pillow decodes only the high byte of those)."""
    return any(";16" in str(tile.args) for tile in getattr(image, "tile", ()))


def render_kind(path: Path) -> tuple[tuple[int, int], str | None]:
    """A render's (width, height) and the conversion it needs (None: 8-bit RGB or RGBA), from its header;
    ValueError naming the file for one that is no image or holds what cannot be scored."""
    with _open(path) as image:
        mode, size = image.mode, image.size
        if mode in ("RGB", "RGBA") and _sixteen_bit(image):
            return size, f"16-bit {mode}"
    if mode not in _RENDER_KINDS:
        raise ValueError(
            f"{path}: render is {_MODE_NAMES.get(mode, 'an image')} (Pillow mode {mode}); expected {ACCEPTED}"
        )
    return size, _RENDER_KINDS[mode]


def load_image_rgb(path: Path) -> np.ndarray:
    """An image file as float32 RGB (H, W, 3) in [0, 1], converted as the module docstring says; a file that
    cannot be read or decoded (a truncated PNG) is a ValueError naming it."""
    try:
        with _open(path) as image:
            if image.mode in ("RGB", "RGBA") and _sixteen_bit(image):
                return _load_16_bit_rgb(path)
            if image.mode in ("P", "PA"):
                image = image.convert("RGBA" if "transparency" in image.info or image.mode == "PA" else "RGB")
            elif image.mode not in _RENDER_KINDS:  # a captured image (a JPEG in CMYK): Pillow's own conversion
                image = image.convert("RGB")
            pixels = np.asarray(image)
    except OSError as error:
        raise ValueError(f"{path}: cannot decode the image ({error})") from None
    if pixels.dtype.byteorder == ">":
        pixels = pixels.astype(pixels.dtype.newbyteorder("="))
    return float_rgb(pixels)[0]


def _load_16_bit_rgb(path: Path) -> np.ndarray:
    import cv2

    pixels = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if pixels is None or pixels.dtype != np.uint16 or pixels.ndim != 3:
        raise ValueError(f"{path}: cannot decode the 16-bit image")
    order = [2, 1, 0, 3][: pixels.shape[2]]  # OpenCV's BGR(A) -> RGB(A)
    return float_rgb(np.ascontiguousarray(pixels[:, :, order]))[0]


def check_renders(renders_dir: Path, cameras: Sequence[EvalCamera]) -> list[str]:
    """Every camera has a readable render of its size; otherwise one error listing what is wrong.

    Returns one line per kind of conversion the renders need (none for 8-bit RGB / RGBA), naming the renders.
    """
    missing = [c.id for c in cameras if not render_path(renders_dir, c).is_file()]
    if missing:
        shown = ", ".join(missing[:5]) + (" ..." if len(missing) > 5 else "")
        raise ValueError(f"{renders_dir}: {len(missing)} of {len(cameras)} renders missing ({shown})")
    converted: dict[str, list[str]] = {}
    for camera in cameras:
        size, conversion = render_kind(render_path(renders_dir, camera))
        expected = (camera.intrinsics.width, camera.intrinsics.height)
        if size != expected:
            raise ValueError(
                f"{render_path(renders_dir, camera)}: render is {size[0]}x{size[1]}, "
                f"camera {camera.id} is {expected[0]}x{expected[1]}"
            )
        if conversion is not None:
            converted.setdefault(conversion, []).append(f"{camera.id}{RENDER_SUFFIX}")
    return [
        f"{len(names)} render(s) {kind}, {_CONVERSIONS[kind.split(' with ')[0]]}: "
        + ", ".join(names[:5])
        + (" ..." if len(names) > 5 else "")
        for kind, names in converted.items()
    ]


_CONVERSIONS = {
    "16-bit RGB": "scaled by 1/257 to the 8-bit range",
    "16-bit RGBA": "scaled by 1/257 to the 8-bit range, alpha ignored",
    "8-bit greyscale": "grey repeated into R, G and B",
    "16-bit greyscale": "scaled by 1/257 and grey repeated into R, G and B",
    "palette": "colours looked up in the palette",
}


def score_renders(
    export_dir: Path,
    renders_dir: Path,
    cameras: Sequence[EvalCamera],
    metrics: ImageMetrics,
    batch_size: int = 8,
    progress: Callable[[int, int], None] | None = None,
    on_conversion: Callable[[str], None] | None = None,
) -> list[FrameScore]:
    """PSNR, SSIM and LPIPS of every render against its captured image, in camera order; `on_conversion` is
    told each line of `check_renders` (renders that were not 8-bit RGB / RGBA, and what was done)."""
    for line in check_renders(renders_dir, cameras):
        if on_conversion:
            on_conversion(line)
    scores: list[FrameScore] = []
    for start in range(0, len(cameras), batch_size):
        chunk = cameras[start : start + batch_size]
        by_size: dict[tuple[int, int], list[EvalCamera]] = {}
        for camera in chunk:
            by_size.setdefault((camera.intrinsics.width, camera.intrinsics.height), []).append(camera)
        results = {}
        for group in by_size.values():
            predictions = np.stack([load_image_rgb(render_path(renders_dir, c)) for c in group])
            targets = np.stack([load_image_rgb(export_dir / c.image) for c in group])
            if targets.shape != predictions.shape:
                raise ValueError(
                    f"ground truth of {group[0].id} is {targets.shape[1:3]}, expected {predictions.shape[1:3]}"
                )
            for camera, frame in zip(group, metrics.compute(predictions, targets), strict=True):
                results[camera.id] = frame
        for camera in chunk:
            frame = results[camera.id]
            scores.append(FrameScore(camera.id, camera.trajectory, camera.role, frame.psnr, frame.ssim, frame.lpips))
        if progress:
            progress(len(scores), len(cameras))
    return scores
