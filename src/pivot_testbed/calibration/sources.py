"""Calibration inputs as a stream of grey images: in-memory arrays, a folder of images, or a video.

Images are read as they are stored (no resizing); colour images become grey with OpenCV's BGR weights.
Video frames are decoded with PyAV, every `stride`-th frame in decoding order, numbered from 0.
"""

from __future__ import annotations

import os
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import av
import cv2
import numpy as np
from numpy.typing import NDArray

from pivot_testbed.calibration.errors import CalibrationError

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp", ".webp")
"""Files of a folder that are read as calibration images (case-insensitive), in name order."""


@dataclass(frozen=True)
class SourceImage:
    """One candidate view."""

    name: str
    """File name, `frame N` (video) or `image N` (arrays): how reports name the view."""
    index: int
    """Position in the source: the video frame number, or the image's position in name order."""
    gray: NDArray[np.uint8]
    """(H, W) grey levels."""


def sharpness(gray: NDArray[np.uint8]) -> float:
    """Variance of the Laplacian (grey levels^2): low for blurred images."""
    return float(cv2.Laplacian(gray, cv2.CV_64F).var())


def to_gray(image: NDArray[np.generic], name: str) -> NDArray[np.uint8]:
    """An (H, W) grey, (H, W, 3) BGR or (H, W, 4) BGRA uint8 image as (H, W) grey."""
    if image.dtype != np.uint8:
        raise CalibrationError(f"{name}: expected 8-bit images (uint8), got {image.dtype}")
    pixels = np.ascontiguousarray(image, dtype=np.uint8)
    if pixels.ndim == 2:
        return pixels
    if pixels.ndim == 3 and pixels.shape[2] in (3, 4):
        code = cv2.COLOR_BGR2GRAY if pixels.shape[2] == 3 else cv2.COLOR_BGRA2GRAY
        return np.asarray(cv2.cvtColor(pixels, code), np.uint8)
    raise CalibrationError(f"{name}: expected a grey (H, W) or colour (H, W, 3|4) image, got shape {image.shape}")


def iter_arrays(images: Sequence[NDArray[np.generic]]) -> Iterator[SourceImage]:
    for i, image in enumerate(images):
        name = f"image {i}"
        yield SourceImage(name, i, to_gray(np.asarray(image), name))


def image_files(folder: Path) -> list[Path]:
    """The calibration images of `folder`, in name order."""
    files = sorted(p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES)
    if not files:
        raise CalibrationError(f"no images in {folder} (looked for {', '.join(IMAGE_SUFFIXES)})")
    return files


def iter_folder(folder: Path) -> Iterator[SourceImage]:
    for i, path in enumerate(image_files(folder)):
        gray = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        if gray is None:
            raise CalibrationError(f"{path}: not a readable image")
        yield SourceImage(path.name, i, np.asarray(gray, np.uint8))


def iter_video(path: Path, stride: int) -> Iterator[SourceImage]:
    """Every `stride`-th frame of the first video stream of `path` (frames 0, stride, 2 stride, ...)."""
    if stride < 1:
        raise CalibrationError(f"video stride must be at least 1, got {stride}")
    try:
        container = av.open(str(path))
    except (av.FFmpegError, OSError) as error:
        raise CalibrationError(f"{path}: not a readable video ({error})") from error
    with container:
        if not container.streams.video:
            raise CalibrationError(f"{path}: has no video stream")
        try:
            for number, frame in enumerate(container.decode(video=0)):
                if number % stride == 0:
                    yield SourceImage(f"frame {number}", number, np.asarray(frame.to_ndarray(format="gray"), np.uint8))
        except av.FFmpegError as error:
            raise CalibrationError(f"{path}: video decoding failed ({error})") from error


def is_video(source: str | os.PathLike[str]) -> bool:
    """Whether a path input is read as a video (any existing file) rather than a folder of images."""
    return Path(source).is_file()


def iter_source(source: str | os.PathLike[str] | Sequence[NDArray[np.generic]], stride: int) -> Iterator[SourceImage]:
    """The views of any calibration input: arrays, a folder of images, or a video file (with `stride`)."""
    if not isinstance(source, str | os.PathLike):
        return iter_arrays(source)
    path = Path(source)
    if path.is_dir():
        return iter_folder(path)
    if path.is_file():
        return iter_video(path, stride)
    raise CalibrationError(f"calibration input {path} does not exist (give a folder of images or a video file)")
