"""DJI-style still photos: a JPEG with the EXIF and ``drone-dji:`` XMP tags a DJI camera writes.

Layout as in a real DJI file: SOI, APP1 EXIF, APP1 XMP, then the image (Pillow's JFIF APP0 is dropped,
DJI writes none). EXIF carries the GPS position (degrees / minutes / seconds with N/S/E/W references,
altitude with its above/below-sea-level reference; the altitude written is ``absolute_altitude_m``, as
DJI does), the capture time, make, model, focal lengths and pixel size. The XMP packet carries
``drone-dji:GpsLatitude`` / ``GpsLongitude`` (signed, 9 decimals), ``AbsoluteAltitude``,
``RelativeAltitude`` and the six attitude angles, formatted like DJI (``+12.30``, two decimals).

Conventions: degrees, metres; yaw clockwise from north, pitch -90 = nadir (DJI's).
"""

from __future__ import annotations

import io
import math
import os
import struct
from dataclasses import dataclass, fields
from datetime import datetime
from xml.sax.saxutils import quoteattr

import numpy as np
import piexif
from numpy.typing import NDArray
from PIL import Image

from pivot_testbed.fsutil import atomic_write_bytes

XMP_HEADER = b"http://ns.adobe.com/xap/1.0/\x00"
DRONE_DJI_NAMESPACE = "http://www.dji.com/drone-dji/1.0/"
_EXIF_HEADER = b"Exif\x00\x00"
_JFIF_HEADER = b"JFIF\x00"
_GPS_SECONDS_DENOMINATOR = 1_000_000  # arc-second resolution of the EXIF GPS rationals (~30 µm)


@dataclass(frozen=True)
class PhotoTags:
    """What the simulated camera writes into one photo.

    Attributes:
        latitude_deg, longitude_deg: WGS84 position of the aircraft, degrees.
        absolute_altitude_m: altitude as the aircraft reports it (XMP AbsoluteAltitude, EXIF GPSAltitude), m.
        relative_altitude_m: height above the take-off point, metres.
        gimbal_yaw_deg, gimbal_pitch_deg, gimbal_roll_deg: camera attitude, degrees (DJI convention).
        flight_yaw_deg, flight_pitch_deg, flight_roll_deg: aircraft attitude, degrees.
        timestamp: capture time; naive = camera-local (DJI writes no zone); an aware one also gets an
            EXIF ``OffsetTimeOriginal``. Milliseconds go to ``SubSecTimeOriginal``.
        focal_length_mm: physical focal length, millimetres.
        focal_length_35mm_mm: 35 mm-equivalent focal length, whole millimetres.
        make, model: EXIF / XMP make and camera model (default: DJI Mini 4 Pro's camera, FC8482).
    """

    latitude_deg: float
    longitude_deg: float
    absolute_altitude_m: float
    relative_altitude_m: float
    gimbal_yaw_deg: float
    gimbal_pitch_deg: float
    gimbal_roll_deg: float
    flight_yaw_deg: float
    flight_pitch_deg: float
    flight_roll_deg: float
    timestamp: datetime
    focal_length_mm: float
    focal_length_35mm_mm: int
    make: str = "DJI"
    model: str = "FC8482"

    def __post_init__(self) -> None:
        for field in fields(self):
            value = getattr(self, field.name)
            if isinstance(value, float) and not math.isfinite(value):
                raise ValueError(f"{field.name} must be finite, got {value}")
        if not (-90.0 <= self.latitude_deg <= 90.0 and -180.0 <= self.longitude_deg <= 180.0):
            raise ValueError(f"position out of range: ({self.latitude_deg}, {self.longitude_deg})")
        if self.focal_length_mm <= 0 or not 0 < self.focal_length_35mm_mm < 65536:
            raise ValueError("focal lengths must be positive (the 35 mm one a 16-bit integer)")


def dji_photo_name(timestamp: datetime, index: int) -> str:
    """DJI's file name for a photo: ``DJI_<YYYYMMDDhhmmss>_<index:04d>_D.JPG`` (index 1-9999)."""
    if not 1 <= index <= 9999:
        raise ValueError(f"DJI photo index runs from 1 to 9999, got {index}")
    return f"DJI_{timestamp:%Y%m%d%H%M%S}_{index:04d}_D.JPG"


def write_dji_jpeg(
    path: str | os.PathLike[str], rgb_uint8: NDArray[np.uint8], tags: PhotoTags, quality: int = 95
) -> None:
    """Write ``rgb_uint8`` (shape (height, width, 3), uint8) as a DJI-tagged JPEG, atomically.

    Args:
        path: destination; the folder is created if needed.
        rgb_uint8: the image.
        tags: position, attitude, time and camera tags.
        quality: JPEG quality, 1-95 (Pillow's scale).
    """
    image = np.asarray(rgb_uint8)
    if image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] != 3:
        raise ValueError(f"expected a (height, width, 3) uint8 array, got {image.dtype} {image.shape}")
    if not 1 <= quality <= 95:
        raise ValueError(f"quality must be in 1..95, got {quality}")
    height, width = image.shape[:2]
    buffer = io.BytesIO()
    Image.fromarray(image).save(buffer, "JPEG", quality=quality, exif=_exif(tags, width, height))
    atomic_write_bytes(path, _insert_xmp(buffer.getvalue(), _xmp_packet(tags)))


def _exif(tags: PhotoTags, width: int, height: int) -> bytes:
    stamp = tags.timestamp
    when = f"{stamp:%Y:%m:%d %H:%M:%S}".encode()
    exif_ifd: dict[int, object] = {
        piexif.ExifIFD.ExifVersion: b"0230",
        piexif.ExifIFD.DateTimeOriginal: when,
        piexif.ExifIFD.DateTimeDigitized: when,
        piexif.ExifIFD.SubSecTimeOriginal: f"{stamp.microsecond // 1000:03d}".encode(),
        piexif.ExifIFD.FocalLength: (round(tags.focal_length_mm * 1000), 1000),
        piexif.ExifIFD.FocalLengthIn35mmFilm: tags.focal_length_35mm_mm,
        piexif.ExifIFD.PixelXDimension: width,
        piexif.ExifIFD.PixelYDimension: height,
    }
    offset = stamp.utcoffset()
    if offset is not None:
        minutes = round(offset.total_seconds() / 60)
        sign = "+" if minutes >= 0 else "-"
        hours, minutes = divmod(abs(minutes), 60)
        exif_ifd[piexif.ExifIFD.OffsetTimeOriginal] = f"{sign}{hours:02d}:{minutes:02d}".encode()
    gps_ifd: dict[int, object] = {
        piexif.GPSIFD.GPSVersionID: (2, 3, 0, 0),
        piexif.GPSIFD.GPSLatitudeRef: b"N" if tags.latitude_deg >= 0 else b"S",
        piexif.GPSIFD.GPSLatitude: _dms(tags.latitude_deg),
        piexif.GPSIFD.GPSLongitudeRef: b"E" if tags.longitude_deg >= 0 else b"W",
        piexif.GPSIFD.GPSLongitude: _dms(tags.longitude_deg),
        piexif.GPSIFD.GPSAltitudeRef: 0 if tags.absolute_altitude_m >= 0 else 1,
        piexif.GPSIFD.GPSAltitude: (round(abs(tags.absolute_altitude_m) * 1000), 1000),
    }
    zeroth: dict[int, object] = {
        piexif.ImageIFD.Make: tags.make.encode(),
        piexif.ImageIFD.Model: tags.model.encode(),
        piexif.ImageIFD.Orientation: 1,
        piexif.ImageIFD.DateTime: when,
    }
    return bytes(piexif.dump({"0th": zeroth, "Exif": exif_ifd, "GPS": gps_ifd}))


def _dms(degrees: float) -> tuple[tuple[int, int], tuple[int, int], tuple[int, int]]:
    """|degrees| as EXIF (degrees, minutes, seconds) rationals; the sign goes into the reference tag."""
    total = round(abs(degrees) * 3600 * _GPS_SECONDS_DENOMINATOR)
    whole_seconds, fraction = divmod(total, _GPS_SECONDS_DENOMINATOR)
    minutes, seconds = divmod(whole_seconds, 60)
    deg, minutes = divmod(minutes, 60)
    return (deg, 1), (minutes, 1), (seconds * _GPS_SECONDS_DENOMINATOR + fraction, _GPS_SECONDS_DENOMINATOR)


def _xmp_packet(tags: PhotoTags) -> bytes:
    drone = {
        "GpsLatitude": f"{tags.latitude_deg:+.9f}",
        "GpsLongitude": f"{tags.longitude_deg:+.9f}",
        "AbsoluteAltitude": f"{tags.absolute_altitude_m:+.2f}",
        "RelativeAltitude": f"{tags.relative_altitude_m:+.2f}",
        "GimbalRollDegree": f"{tags.gimbal_roll_deg:+.2f}",
        "GimbalYawDegree": f"{tags.gimbal_yaw_deg:+.2f}",
        "GimbalPitchDegree": f"{tags.gimbal_pitch_deg:+.2f}",
        "FlightRollDegree": f"{tags.flight_roll_deg:+.2f}",
        "FlightYawDegree": f"{tags.flight_yaw_deg:+.2f}",
        "FlightPitchDegree": f"{tags.flight_pitch_deg:+.2f}",
    }
    date = f"{tags.timestamp:%Y-%m-%d}"
    attributes = [
        f'xmp:ModifyDate="{date}"',
        f'xmp:CreateDate="{date}"',
        f"tiff:Make={quoteattr(tags.make)}",
        f"tiff:Model={quoteattr(tags.model)}",
        'dc:format="image/jpeg"',
        *(f'drone-dji:{name}="{value}"' for name, value in drone.items()),
    ]
    body = "\n".join(f"   {attribute}" for attribute in attributes)
    packet = (
        '<?xpacket begin="\ufeff" id="W5M0MpCehiHzreSzNTczkc9d"?>\n'
        '<x:xmpmeta xmlns:x="adobe:ns:meta/">\n'
        ' <rdf:RDF xmlns:rdf="http://www.w3.org/1999/02/22-rdf-syntax-ns#">\n'
        '  <rdf:Description rdf:about="DJI Meta Data"\n'
        '    xmlns:tiff="http://ns.adobe.com/tiff/1.0/"\n'
        '    xmlns:xmp="http://ns.adobe.com/xap/1.0/"\n'
        '    xmlns:dc="http://purl.org/dc/elements/1.1/"\n'
        f'    xmlns:drone-dji="{DRONE_DJI_NAMESPACE}"\n'
        f"{body}>\n"
        "  </rdf:Description>\n"
        " </rdf:RDF>\n"
        "</x:xmpmeta>\n"
        '<?xpacket end="w"?>'
    )
    return XMP_HEADER + packet.encode("utf-8")


def _insert_xmp(jpeg: bytes, xmp_payload: bytes) -> bytes:
    """Rebuild the marker segments before the scan: EXIF APP1, then the XMP APP1, then the rest (no JFIF)."""
    if jpeg[:2] != b"\xff\xd8":
        raise ValueError("not a JPEG stream")
    if len(xmp_payload) + 2 > 0xFFFF:
        raise ValueError("XMP packet too large for one APP1 segment")
    xmp_segment = b"\xff\xe1" + struct.pack(">H", len(xmp_payload) + 2) + xmp_payload
    out = [jpeg[:2]]
    position = 2
    inserted = False
    while True:
        if jpeg[position] != 0xFF:
            raise ValueError(f"expected a JPEG marker at byte {position}")
        marker = jpeg[position + 1]
        if marker == 0xDA:  # start of scan: the entropy-coded image follows, copied as it is
            break
        (length,) = struct.unpack(">H", jpeg[position + 2 : position + 4])
        segment = jpeg[position : position + 2 + length]
        payload = segment[4:]
        if not (marker == 0xE0 and payload.startswith(_JFIF_HEADER)):
            out.append(segment)
        if marker == 0xE1 and payload.startswith(_EXIF_HEADER):
            out.append(xmp_segment)
            inserted = True
        position += 2 + length
    if not inserted:
        raise ValueError("Pillow wrote no EXIF APP1 segment")
    out.append(jpeg[position:])
    return b"".join(out)
