"""Intrinsics without a calibration file: from the image's own tags, and calibrations at another size.

`intrinsics_from_image` reads, in the order they are trusted (the first one a photo carries wins):

1. DJI XMP ``drone-dji:DewarpData`` (``CalibrationSource.DJI_DEWARP_DATA``): the factory calibration,
   ``"<date>;fx,fy,cx,cy,k1,k2,p1,p2,k3"`` in pixels of the full-size photo, with ``cx``/``cy`` the offset of
   the principal point from the photo centre (DJI's user manuals: "origin point: photo center"; the Phantom 4
   RTK's ``CalibratedOpticalCenterX`` = 2432 on its 4864-wide photos is that centre). In COLMAP's convention
   (pixel centres at +0.5, the image spanning [0, W]) the centre is ``W / 2``, so ``cx = W / 2 + offset``.
   k1 k2 p1 p2 k3 are OpenCV's; k3 == 0 gives COLMAP ``OPENCV``, else ``FULL_OPENCV`` with k4-k6 = 0 (as a v1
   file does). Where ``drone-dji:DewarpFlag`` is 1 the camera already removed the distortion: ``PINHOLE``.
2. DJI XMP ``CalibratedFocalLength`` with ``CalibratedOpticalCenterX/Y`` (``DJI_CALIBRATED_FOCAL_LENGTH``):
   the lens's designed focal length and optical centre in pixels (absolute); ``SIMPLE_RADIAL`` with k = 0
   (for COLMAP to refine), ``PINHOLE`` when fx and fy are known apart.
3. EXIF ``FocalLength`` (mm) with the sensor width of the camera model in `SENSOR_WIDTH_MM`
   (``EXIF_FOCAL_LENGTH_SENSOR``): ``f = FocalLength / sensor width * image width``, principal point at the
   centre, ``SIMPLE_RADIAL`` with k = 0. This assumes the image spans the sensor's full width, which a 16:9
   mode need not: on the real Phantom 3 (FC300S) 16:9 photos in ``tests/data`` it gives 374 px at 640 px
   wide, and COLMAP refined that to 434 px (all 18 frames registered), a 16% crop of the width as well.
4. EXIF ``FocalLengthIn35mmFilm`` (``EXIF_FOCAL_LENGTH_35MM``): the focal length of a 36 x 24 mm frame with
   the same diagonal angle of view, so ``f = f35 / 43.27 mm * image diagonal (px)``. Cameras that crop the
   sensor (16:9 from 4:3) often still write the full sensor's figure: then f comes out about 9% short,
   which the mapper's focal refinement takes up. The weakest source, and so the last.

The DJI values are stated at the photo's capture size (EXIF ``PixelXDimension`` / ``PixelYDimension``
where present, else the decoded size) and rescaled to the decoded size (`rescale_intrinsics`), so a
downscaled copy of a photo keeps its calibration.

Units: pixels and millimetres as named; the returned intrinsics are in COLMAP's pixel convention.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from PIL import ExifTags, Image, UnidentifiedImageError

from pivot_testbed.scene.enums import CalibrationSource, CameraModel, IntrinsicsSource
from pivot_testbed.scene.model import Intrinsics

FULL_FRAME_DIAGONAL_MM = math.hypot(36.0, 24.0)
"""Diagonal of the 35 mm film frame that ``FocalLengthIn35mmFilm`` is stated against (43.27 mm)."""

SENSOR_WIDTH_MM: dict[str, float] = {
    # 1/2.3" sensors (6.17 x 4.55 mm)
    "FC300S": 6.17,  # Phantom 3 Advanced / Professional
    "FC300X": 6.17,  # Phantom 3 Professional (4K)
    "FC300C": 6.17,  # Phantom 3 Standard
    "FC330": 6.17,  # Phantom 4
    "FC350": 6.17,  # Zenmuse X3 (Inspire 1)
    "FC220": 6.17,  # Mavic Pro
    "FC7203": 6.17,  # Mavic Mini
    "FC7303": 6.17,  # Mini 2
    # 1" sensors (13.2 x 8.8 mm)
    "FC6310": 13.2,  # Phantom 4 Pro
    "FC6310S": 13.2,  # Phantom 4 Pro V2.0
    "FC6310R": 13.2,  # Phantom 4 RTK
    "L1D-20C": 13.2,  # Mavic 2 Pro (Hasselblad)
}
"""Sensor width (mm) by EXIF ``Model`` of DJI cameras (DJI's published sensor sizes), upper-case keys."""

_DEWARP_COUNT = 9


class ImageIntrinsicsError(ValueError):
    """A photo's calibration tags are present but cannot be used (the file and the tag named)."""


@dataclass(frozen=True)
class ImageCameraTags:
    """What one image says about its camera (None where it has no such tag)."""

    where: str
    """The image, for errors."""
    width: int
    height: int
    """Decoded size, pixels."""
    capture_width: int | None = None
    capture_height: int | None = None
    """EXIF ``PixelXDimension`` / ``PixelYDimension``: the size the camera wrote (before any downscaling)."""
    make: str | None = None
    model: str | None = None
    focal_length_mm: float | None = None
    focal_length_35mm_mm: float | None = None
    dewarp_data: str | None = None
    """XMP ``drone-dji:DewarpData`` as written."""
    dewarp_flag: int | None = None
    """XMP ``drone-dji:DewarpFlag``: 1 = the distortion was already removed in the camera."""
    calibrated_focal_length_px: float | None = None
    calibrated_optical_center_x_px: float | None = None
    calibrated_optical_center_y_px: float | None = None


@dataclass(frozen=True)
class ImageIntrinsics:
    intrinsics: Intrinsics
    source: CalibrationSource


def _exif_number(value: Any) -> float | None:
    try:
        number = float(value)
    except (TypeError, ValueError, ZeroDivisionError):
        return None
    return number if math.isfinite(number) and number > 0 else None


def _exif_text(value: Any) -> str | None:
    if not isinstance(value, str):
        return None
    return value.replace("\x00", "").strip() or None


def exif_camera_tags(path: Path) -> ImageCameraTags | None:
    """The EXIF camera tags of any image Pillow reads (make, model, focal lengths, pixel dimensions): for
    cameras without DJI's XMP (the generic adapter). None when the file is not a readable image."""
    try:
        with Image.open(path) as image:
            width, height = image.size
            exif = image.getexif()
    except (OSError, UnidentifiedImageError):
        return None
    ifd = exif.get_ifd(ExifTags.IFD.Exif)
    pixel_x, pixel_y = ifd.get(ExifTags.Base.ExifImageWidth), ifd.get(ExifTags.Base.ExifImageHeight)
    return ImageCameraTags(
        where=str(path),
        width=width,
        height=height,
        capture_width=pixel_x if isinstance(pixel_x, int) and pixel_x > 0 else None,
        capture_height=pixel_y if isinstance(pixel_y, int) and pixel_y > 0 else None,
        make=_exif_text(exif.get(ExifTags.Base.Make)),
        model=_exif_text(exif.get(ExifTags.Base.Model)),
        focal_length_mm=_exif_number(ifd.get(ExifTags.Base.FocalLength)),
        focal_length_35mm_mm=_exif_number(ifd.get(ExifTags.Base.FocalLengthIn35mmFilm)),
    )


def _intrinsics(model: CameraModel, width: int, height: int, params: list[float], where: str) -> Intrinsics:
    try:
        return Intrinsics(model=model, width=width, height=height, params=params, source=IntrinsicsSource.CALIBRATED)
    except ValueError as error:
        raise ImageIntrinsicsError(f"{where}: the camera tags give unusable intrinsics ({error})") from None


def _dewarp(tags: ImageCameraTags, width: int, height: int) -> Intrinsics:
    assert tags.dewarp_data is not None
    text = tags.dewarp_data.strip()
    _, _, values = text.rpartition(";")
    try:
        numbers = [float(part) for part in values.split(",")]
    except ValueError:
        raise ImageIntrinsicsError(
            f"{tags.where}: XMP drone-dji:DewarpData: expected '<date>;fx,fy,cx,cy,k1,k2,p1,p2,k3', got {text!r}"
        ) from None
    if len(numbers) != _DEWARP_COUNT or not all(math.isfinite(v) for v in numbers):
        raise ImageIntrinsicsError(
            f"{tags.where}: XMP drone-dji:DewarpData: expected 9 finite numbers fx,fy,cx,cy,k1,k2,p1,p2,k3 after "
            f"the date, got {text!r}"
        )
    fx, fy, cx_offset, cy_offset, k1, k2, p1, p2, k3 = numbers
    pinhole = [fx, fy, width / 2.0 + cx_offset, height / 2.0 + cy_offset]
    if tags.dewarp_flag == 1:
        return _intrinsics(CameraModel.PINHOLE, width, height, pinhole, tags.where)
    if k3 == 0.0:
        return _intrinsics(CameraModel.OPENCV, width, height, [*pinhole, k1, k2, p1, p2], tags.where)
    return _intrinsics(
        CameraModel.FULL_OPENCV, width, height, [*pinhole, k1, k2, p1, p2, k3, 0.0, 0.0, 0.0], tags.where
    )


def _capture_size(tags: ImageCameraTags) -> tuple[int, int]:
    """The size the DJI tags are stated at: the EXIF pixel dimensions when they keep the decoded aspect."""
    if tags.capture_width and tags.capture_height:
        scaled = tags.capture_height * tags.width / tags.capture_width
        if abs(scaled - tags.height) <= 1.0:
            return tags.capture_width, tags.capture_height
    return tags.width, tags.height


def intrinsics_from_image(tags: ImageCameraTags) -> ImageIntrinsics | None:
    """The camera's intrinsics from the image's tags (the module doc's order), at the decoded size.

    None when the image carries none of them. Raises `ImageIntrinsicsError` for a malformed DewarpData.
    """
    width, height = tags.width, tags.height
    capture_width, capture_height = _capture_size(tags)
    if tags.dewarp_data is not None and tags.dewarp_data.strip():
        at_capture = _dewarp(tags, capture_width, capture_height)
        intrinsics = rescale_intrinsics(at_capture, (width, height), tags.where)
        return ImageIntrinsics(intrinsics, CalibrationSource.DJI_DEWARP_DATA)
    if tags.calibrated_focal_length_px is not None and tags.calibrated_focal_length_px > 0:
        cx = tags.calibrated_optical_center_x_px
        cy = tags.calibrated_optical_center_y_px
        params = [
            tags.calibrated_focal_length_px,
            capture_width / 2.0 if cx is None else cx,
            capture_height / 2.0 if cy is None else cy,
            0.0,
        ]
        at_capture = _intrinsics(CameraModel.SIMPLE_RADIAL, capture_width, capture_height, params, tags.where)
        intrinsics = rescale_intrinsics(at_capture, (width, height), tags.where)
        return ImageIntrinsics(intrinsics, CalibrationSource.DJI_CALIBRATED_FOCAL_LENGTH)
    sensor_width_mm = None if tags.model is None else SENSOR_WIDTH_MM.get(tags.model.upper())
    if tags.focal_length_mm and sensor_width_mm is not None:
        focal_px = tags.focal_length_mm / sensor_width_mm * width
        intrinsics = _intrinsics(
            CameraModel.SIMPLE_RADIAL, width, height, [focal_px, width / 2.0, height / 2.0, 0.0], tags.where
        )
        return ImageIntrinsics(intrinsics, CalibrationSource.EXIF_FOCAL_LENGTH_SENSOR)
    if tags.focal_length_35mm_mm:
        focal_px = tags.focal_length_35mm_mm / FULL_FRAME_DIAGONAL_MM * math.hypot(width, height)
        intrinsics = _intrinsics(
            CameraModel.SIMPLE_RADIAL, width, height, [focal_px, width / 2.0, height / 2.0, 0.0], tags.where
        )
        return ImageIntrinsics(intrinsics, CalibrationSource.EXIF_FOCAL_LENGTH_35MM)
    return None


def rescale_intrinsics(intrinsics: Intrinsics, size: tuple[int, int], where: str) -> Intrinsics:
    """`intrinsics` for images of `size` (width, height) pixels: the same camera, scaled.

    The images must have the calibration's aspect ratio (their height within one pixel of the calibration's
    height scaled by the width ratio), else ValueError naming `where`: a different aspect ratio is a crop
    (16:9 video from a 4:3 sensor), whose principal point no scale recovers. Focal lengths and principal
    point scale with the image (COLMAP's convention: the image spans [0, W] x [0, H], so x -> s x is exact);
    the distortion coefficients act on normalized coordinates and stay; `rms_px` scales with the width.
    """
    width, height = size
    if (width, height) == (intrinsics.width, intrinsics.height):
        return intrinsics
    scale_x = width / intrinsics.width
    scale_y = height / intrinsics.height
    if abs(intrinsics.height * scale_x - height) > 1.0:
        raise ValueError(
            f"{where}: calibration is {intrinsics.width}x{intrinsics.height} but the images are {width}x{height}, "
            "another aspect ratio (a crop, which rescaling cannot undo): give a calibration of this image format"
        )
    names = intrinsics.model.param_names
    scales = {"f": (scale_x + scale_y) / 2.0, "fx": scale_x, "cx": scale_x, "fy": scale_y, "cy": scale_y}
    params = [value * scales.get(name, 1.0) for name, value in zip(names, intrinsics.params, strict=True)]
    rms_px = None if intrinsics.rms_px is None else intrinsics.rms_px * scale_x
    return intrinsics.model_copy(update={"width": width, "height": height, "params": params, "rms_px": rms_px})
