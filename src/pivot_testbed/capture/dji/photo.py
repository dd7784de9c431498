"""Metadata of one DJI still photo (JPEG), read with Pillow only.

Sources, in the order they are trusted:

- The XMP packet's ``drone-dji:`` tags (namespace ``http://www.dji.com/drone-dji/1.0/``): position
  (``GpsLatitude``, ``GpsLongitude``, or the misspelt ``GpsLongtitude`` some models write), altitudes,
  gimbal and aircraft attitude, RTK standard deviations and flag.
- EXIF: the GPS IFD as the position fallback when the XMP has none (the Phantom 3 and other older models
  write no XMP position), the capture time, camera make and model, focal lengths.
- The camera's calibration tags, for intrinsics without a calibration file (`capture.image_intrinsics`):
  XMP ``DewarpData``, ``DewarpFlag``, ``CalibratedFocalLength``, ``CalibratedOpticalCenterX/Y``, and the EXIF
  ``PixelXDimension`` / ``PixelYDimension`` they are stated at.
- The mount: XMP ``GimbalReverse`` and ``CamReverse`` (1 = upside down; see `capture.dji.adapter`).

Time zone: the EXIF ``OffsetTimeOriginal`` (or ``OffsetTime``) when present, else the offset of the XMP
``xmp:CreateDate`` when it has a time with a zone (``2023-05-12T10:15:30+02:00``); DJI's date-only
``CreateDate`` (``2016-06-23``) carries none, and the time stays naive (camera-local).

Conventions (DJI's, kept as written): angles in degrees; yaw clockwise from north in [-180, 180];
pitch -90 = camera looking straight down (nadir), 0 = horizon; roll positive right side down.
Gimbal angles are the camera's attitude in the local north-east-down frame, flight angles the
aircraft body's. ``RelativeAltitude`` is metres above the take-off point; ``AbsoluteAltitude`` and the
EXIF ``GPSAltitude`` are metres as the aircraft reports them (barometric / GNSS, the reference datum
varies by model), and are kept apart because they need not agree.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta, timezone
from pathlib import Path
from typing import Any, Literal

from PIL import ExifTags, Image

from pivot_testbed.capture.dji.errors import TelemetryError

PositionSource = Literal["xmp", "exif"]

_JPEG_FORMATS = ("JPEG", "MPO")  # DJI photos carry an MPF APP2 segment, which Pillow names MPO
_DECODE_SCALE = 8  # decode at 1/8 size: every entropy-coded byte is still read, 10x faster than full


@dataclass(frozen=True)
class PhotoMetadata:
    """What a DJI photo says about itself. Fields the file does not carry are None.

    Attributes:
        path: the photo.
        latitude_deg, longitude_deg: WGS84 position of the aircraft, degrees (north, east positive).
        position_source: where latitude/longitude came from: ``"xmp"`` (drone-dji tags) or ``"exif"``.
        absolute_altitude_m: XMP ``AbsoluteAltitude``, metres.
        relative_altitude_m: XMP ``RelativeAltitude``, metres above the take-off point.
        gps_altitude_m: EXIF ``GPSAltitude`` signed by ``GPSAltitudeRef`` (below sea level negative), metres.
        gimbal_yaw_deg, gimbal_pitch_deg, gimbal_roll_deg: camera attitude, degrees (see module doc).
        flight_yaw_deg, flight_pitch_deg, flight_roll_deg: aircraft attitude, degrees.
        rtk_std_lon_m, rtk_std_lat_m, rtk_std_hgt_m: RTK position standard deviations, metres.
        rtk_flag: XMP ``RtkFlag`` (DJI: 0 no fix, 16 single point, 34 float, 50 fixed).
        timestamp: EXIF ``DateTimeOriginal`` plus ``SubSecTimeOriginal``; timezone-aware only when the
            file has ``OffsetTimeOriginal`` (or ``OffsetTime``), otherwise naive camera-local time.
        width, height: decoded image size, pixels.
        make, model: EXIF camera make and model (DJI's model is the camera, e.g. ``FC300S``).
        focal_length_mm: EXIF ``FocalLength``, millimetres (the physical lens).
        focal_length_35mm_mm: EXIF ``FocalLengthIn35mmFilm``, millimetres (None where 0 = unknown).
        capture_width, capture_height: EXIF ``PixelXDimension`` / ``PixelYDimension`` (the size the camera
            wrote, which a downscaled copy keeps), pixels.
        dewarp_data, dewarp_flag: XMP ``DewarpData`` (as written) and ``DewarpFlag``.
        calibrated_focal_length_px, calibrated_optical_center_x_px, calibrated_optical_center_y_px: XMP
            ``CalibratedFocalLength`` and ``CalibratedOpticalCenterX/Y``, pixels.
        gimbal_reverse, cam_reverse: XMP ``GimbalReverse`` / ``CamReverse`` (True = upside down).
    """

    path: Path
    latitude_deg: float
    longitude_deg: float
    position_source: PositionSource
    absolute_altitude_m: float | None
    relative_altitude_m: float | None
    gps_altitude_m: float | None
    gimbal_yaw_deg: float | None
    gimbal_pitch_deg: float | None
    gimbal_roll_deg: float | None
    flight_yaw_deg: float | None
    flight_pitch_deg: float | None
    flight_roll_deg: float | None
    rtk_std_lon_m: float | None
    rtk_std_lat_m: float | None
    rtk_std_hgt_m: float | None
    rtk_flag: int | None
    timestamp: datetime | None
    width: int
    height: int
    make: str | None
    model: str | None
    focal_length_mm: float | None
    focal_length_35mm_mm: float | None
    capture_width: int | None = None
    capture_height: int | None = None
    dewarp_data: str | None = None
    dewarp_flag: int | None = None
    calibrated_focal_length_px: float | None = None
    calibrated_optical_center_x_px: float | None = None
    calibrated_optical_center_y_px: float | None = None
    gimbal_reverse: bool | None = None
    cam_reverse: bool | None = None


def read_photo_metadata(path: str | os.PathLike[str]) -> PhotoMetadata:
    """Read the position, attitude, time and camera tags of a DJI JPEG.

    The image data is decoded (at reduced scale) so that a truncated or corrupt file is refused here,
    not later in feature extraction.

    Raises:
        TelemetryError: the file is not a decodable JPEG; it has no GPS position at all; the position is
            exactly (0, 0), NaN or out of range; or a tag holds something that is not a number/time.
    """
    path = Path(path)
    try:
        with Image.open(path) as img:
            if img.format not in _JPEG_FORMATS:
                raise TelemetryError(path, "image", f"not a JPEG (Pillow reads {img.format})")
            width, height = img.size
            xmp = _xmp_tags(path, img)
            exif = img.getexif()
            img.draft("RGB", (width // _DECODE_SCALE, height // _DECODE_SCALE))
            img.load()
    except (OSError, SyntaxError) as exc:  # UnidentifiedImageError is an OSError
        raise TelemetryError(path, "image", f"cannot decode the JPEG ({exc})") from exc
    gps_ifd = exif.get_ifd(ExifTags.IFD.GPSInfo)
    exif_ifd = exif.get_ifd(ExifTags.IFD.Exif)

    latitude, longitude, source = _position(path, xmp, gps_ifd)
    focal_35 = _exif_float(path, exif_ifd, ExifTags.Base.FocalLengthIn35mmFilm)
    return PhotoMetadata(
        path=path,
        latitude_deg=latitude,
        longitude_deg=longitude,
        position_source=source,
        absolute_altitude_m=_xmp_float(path, xmp, "AbsoluteAltitude"),
        relative_altitude_m=_xmp_float(path, xmp, "RelativeAltitude"),
        gps_altitude_m=_exif_altitude(path, gps_ifd),
        gimbal_yaw_deg=_xmp_float(path, xmp, "GimbalYawDegree"),
        gimbal_pitch_deg=_xmp_float(path, xmp, "GimbalPitchDegree"),
        gimbal_roll_deg=_xmp_float(path, xmp, "GimbalRollDegree"),
        flight_yaw_deg=_xmp_float(path, xmp, "FlightYawDegree"),
        flight_pitch_deg=_xmp_float(path, xmp, "FlightPitchDegree"),
        flight_roll_deg=_xmp_float(path, xmp, "FlightRollDegree"),
        rtk_std_lon_m=_xmp_float(path, xmp, "RtkStdLon"),
        rtk_std_lat_m=_xmp_float(path, xmp, "RtkStdLat"),
        rtk_std_hgt_m=_xmp_float(path, xmp, "RtkStdHgt"),
        rtk_flag=_xmp_int(path, xmp, "RtkFlag"),
        timestamp=_timestamp(path, exif_ifd, xmp),
        width=width,
        height=height,
        make=_exif_text(exif.get(ExifTags.Base.Make)),
        model=_exif_text(exif.get(ExifTags.Base.Model)),
        focal_length_mm=_exif_float(path, exif_ifd, ExifTags.Base.FocalLength),
        focal_length_35mm_mm=None if focal_35 == 0 else focal_35,
        capture_width=_exif_size(exif_ifd.get(ExifTags.Base.ExifImageWidth)),
        capture_height=_exif_size(exif_ifd.get(ExifTags.Base.ExifImageHeight)),
        dewarp_data=xmp.get("DewarpData"),
        dewarp_flag=_xmp_int(path, xmp, "DewarpFlag"),
        calibrated_focal_length_px=_xmp_float(path, xmp, "CalibratedFocalLength"),
        calibrated_optical_center_x_px=_xmp_float(path, xmp, "CalibratedOpticalCenterX"),
        calibrated_optical_center_y_px=_xmp_float(path, xmp, "CalibratedOpticalCenterY"),
        gimbal_reverse=_xmp_flag(path, xmp, "GimbalReverse"),
        cam_reverse=_xmp_flag(path, xmp, "CamReverse"),
    )


# --- XMP ---------------------------------------------------------------------------------------------


def _xmp_tags(path: Path, img: Image.Image) -> dict[str, str]:
    """The text-valued properties of every ``rdf:Description`` (namespace prefixes dropped by Pillow)."""
    try:
        tree = img.getxmp()
    except Exception as exc:  # defusedxml / ElementTree raise several unrelated types on bad XML
        raise TelemetryError(path, "XMP", f"malformed XMP packet ({exc})") from exc
    tags: dict[str, str] = {}
    for description in _descriptions(tree):
        tags.update((key, value) for key, value in description.items() if isinstance(value, str))
    return tags


def _descriptions(node: Any) -> Iterator[Mapping[str, Any]]:
    if isinstance(node, Mapping):
        for key, value in node.items():
            if key == "Description":
                items = value if isinstance(value, list) else [value]
                yield from (item for item in items if isinstance(item, Mapping))
            else:
                yield from _descriptions(value)
    elif isinstance(node, list):
        for item in node:
            yield from _descriptions(item)


def _xmp_float(path: Path, xmp: Mapping[str, str], key: str) -> float | None:
    text = xmp.get(key)
    if text is None:
        return None
    return _finite(path, f"XMP drone-dji:{key}", text)


def _xmp_int(path: Path, xmp: Mapping[str, str], key: str) -> int | None:
    text = xmp.get(key)
    if text is None:
        return None
    try:
        return int(text.strip())
    except ValueError:
        raise TelemetryError(path, f"XMP drone-dji:{key}", f"not an integer: {text!r}") from None


def _xmp_flag(path: Path, xmp: Mapping[str, str], key: str) -> bool | None:
    value = _xmp_int(path, xmp, key)
    if value is None:
        return None
    if value not in (0, 1):
        raise TelemetryError(path, f"XMP drone-dji:{key}", f"expected 0 or 1, got {value}")
    return value == 1


def _finite(path: Path, field: str, text: str) -> float:
    try:
        value = float(text.strip())
    except ValueError:
        raise TelemetryError(path, field, f"not a number: {text!r}") from None
    if not math.isfinite(value):
        raise TelemetryError(path, field, f"not a finite number: {text!r}")
    return value


# --- position ----------------------------------------------------------------------------------------


def _position(path: Path, xmp: Mapping[str, str], gps: Mapping[int, Any]) -> tuple[float, float, PositionSource]:
    lat = _xmp_float(path, xmp, "GpsLatitude")
    lon = _xmp_float(path, xmp, "GpsLongitude")
    if lon is None:
        lon = _xmp_float(path, xmp, "GpsLongtitude")
    if (lat is None) != (lon is None):
        raise TelemetryError(path, "XMP drone-dji:GpsLatitude/GpsLongitude", "only one of the two is present")
    source: PositionSource
    if lat is not None and lon is not None:
        source = "xmp"
    elif ExifTags.GPS.GPSLatitude in gps or ExifTags.GPS.GPSLongitude in gps:
        lat = _exif_coordinate(path, gps, ExifTags.GPS.GPSLatitude, ExifTags.GPS.GPSLatitudeRef, "NS")
        lon = _exif_coordinate(path, gps, ExifTags.GPS.GPSLongitude, ExifTags.GPS.GPSLongitudeRef, "EW")
        source = "exif"
    else:
        raise TelemetryError(path, "GPS", "no position: no XMP drone-dji:GpsLatitude, no EXIF GPSLatitude")
    if lat == 0.0 and lon == 0.0:
        raise TelemetryError(path, f"GPS ({source})", "position is exactly (0, 0): the aircraft had no fix")
    if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
        raise TelemetryError(path, f"GPS ({source})", f"position out of range: ({lat}, {lon})")
    return lat, lon, source


def _exif_coordinate(path: Path, gps: Mapping[int, Any], tag: int, ref_tag: int, refs: str) -> float:
    name = ExifTags.GPS(tag).name
    value = gps.get(tag)
    ref = _exif_text(gps.get(ref_tag))
    if value is None or ref is None:
        raise TelemetryError(path, f"EXIF {name}", "value or its reference (N/S, E/W) is missing")
    if ref not in refs:
        raise TelemetryError(path, f"EXIF {name}Ref", f"expected one of {tuple(refs)}, got {ref!r}")
    parts = tuple(value) if isinstance(value, tuple) else (value,)
    if not 1 <= len(parts) <= 3:
        raise TelemetryError(path, f"EXIF {name}", f"expected degrees, minutes, seconds, got {value!r}")
    degrees = 0.0
    for part, scale in zip(parts, (1.0, 60.0, 3600.0), strict=False):
        component = _rational(path, f"EXIF {name}", part)
        degrees += component / scale
    return -degrees if ref == refs[1] else degrees


def _exif_altitude(path: Path, gps: Mapping[int, Any]) -> float | None:
    value = gps.get(ExifTags.GPS.GPSAltitude)
    if value is None:
        return None
    altitude = _rational(path, "EXIF GPSAltitude", value)
    ref = gps.get(ExifTags.GPS.GPSAltitudeRef, 0)
    below = ref[0] if isinstance(ref, bytes) and ref else ref
    if below not in (0, 1):
        raise TelemetryError(path, "EXIF GPSAltitudeRef", f"expected 0 or 1, got {ref!r}")
    return -altitude if below == 1 else altitude


def _rational(path: Path, field: str, value: Any) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError, ZeroDivisionError):
        raise TelemetryError(path, field, f"not a number: {value!r}") from None
    if not math.isfinite(number):
        raise TelemetryError(path, field, f"not a finite number: {value!r}")
    return number


# --- other EXIF --------------------------------------------------------------------------------------


def _exif_text(value: Any) -> str | None:
    if isinstance(value, bytes):
        value = value.decode("ascii", errors="replace")
    if not isinstance(value, str):
        return None
    text = value.replace("\x00", "").strip()
    return text or None


def _exif_float(path: Path, ifd: Mapping[int, Any], tag: int) -> float | None:
    value = ifd.get(tag)
    return None if value is None else _rational(path, f"EXIF {ExifTags.Base(tag).name}", value)


def _exif_size(value: Any) -> int | None:
    return value if isinstance(value, int) and not isinstance(value, bool) and value > 0 else None


_XMP_ZONE = re.compile(r"T\d{2}:\d{2}(?::\d{2}(?:\.\d+)?)?(?P<zone>Z|[+-]\d{2}:\d{2})$")


def _xmp_zone(path: Path, xmp: Mapping[str, str]) -> timezone | None:
    """The UTC offset of the XMP ``CreateDate``, when it is a time with a zone (else None)."""
    text = (xmp.get("CreateDate") or "").strip()
    match = _XMP_ZONE.search(text)
    if match is None:
        return None
    zone = match.group("zone")
    return UTC if zone == "Z" else _utc_offset(path, zone, "XMP xmp:CreateDate")


def _timestamp(path: Path, exif_ifd: Mapping[int, Any], xmp: Mapping[str, str]) -> datetime | None:
    text = _exif_text(exif_ifd.get(ExifTags.Base.DateTimeOriginal))
    if text is None:
        return None
    try:
        stamp = datetime.strptime(text, "%Y:%m:%d %H:%M:%S")
    except ValueError:
        raise TelemetryError(path, "EXIF DateTimeOriginal", f"not 'YYYY:MM:DD HH:MM:SS': {text!r}") from None
    subsec = _exif_text(exif_ifd.get(ExifTags.Base.SubsecTimeOriginal))
    if subsec is not None:
        if not subsec.isdigit():
            raise TelemetryError(path, "EXIF SubSecTimeOriginal", f"not digits: {subsec!r}")
        stamp += timedelta(seconds=int(subsec) / 10 ** len(subsec))
    offset = _exif_text(exif_ifd.get(ExifTags.Base.OffsetTimeOriginal)) or _exif_text(
        exif_ifd.get(ExifTags.Base.OffsetTime)
    )
    if offset is not None:
        return stamp.replace(tzinfo=_utc_offset(path, offset))
    zone = _xmp_zone(path, xmp)
    return stamp if zone is None else stamp.replace(tzinfo=zone)


def _utc_offset(path: Path, text: str, field: str = "EXIF OffsetTimeOriginal") -> timezone:
    sign = {"+": 1, "-": -1}.get(text[:1])
    hours, _, minutes = text[1:].partition(":")
    if sign is None or not (hours.isdigit() and minutes.isdigit()):
        raise TelemetryError(path, field, f"not '+HH:MM': {text!r}")
    return timezone(sign * timedelta(hours=int(hours), minutes=int(minutes)))
