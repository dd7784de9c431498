"""write_dji_jpeg round trips: through read_photo_metadata, through Pillow directly, through ExifTool."""

from __future__ import annotations

import json
import struct
import subprocess
from dataclasses import replace
from datetime import datetime, timedelta, timezone
from pathlib import Path

import numpy as np
import pytest
from PIL import ExifTags, Image

from pivot_testbed.capture.dji import read_photo_metadata
from pivot_testbed.synth.formats import PhotoTags, dji_photo_name, write_dji_jpeg
from pivot_testbed.synth.formats.dji_jpeg import DRONE_DJI_NAMESPACE, XMP_HEADER
from tests.system import require_executable

GPS_QUANTUM = 1e-6 / 3600  # degrees: the EXIF seconds are written in micro-arcseconds
TAGS = PhotoTags(
    latitude_deg=46.123456789,
    longitude_deg=7.987654321,
    absolute_altitude_m=530.25,
    relative_altitude_m=30.1,
    gimbal_yaw_deg=12.3,
    gimbal_pitch_deg=-90.0,
    gimbal_roll_deg=0.0,
    flight_yaw_deg=14.56,
    flight_pitch_deg=-3.21,
    flight_roll_deg=1.5,
    timestamp=datetime(2026, 12, 13, 10, 15, 0, 33000),
    focal_length_mm=6.72,
    focal_length_35mm_mm=24,
)


def _image(height: int = 48, width: int = 64) -> np.ndarray:
    y, x = np.mgrid[0:height, 0:width]
    return np.stack([x * 4 % 256, y * 5 % 256, (x + y) * 2 % 256], axis=-1).astype(np.uint8)


def _segments(data: bytes) -> list[tuple[int, bytes]]:
    """(marker, payload) of each segment before the scan."""
    out, position = [], 2
    while data[position + 1] != 0xDA:
        (length,) = struct.unpack(">H", data[position + 2 : position + 4])
        out.append((data[position + 1], data[position + 4 : position + 2 + length]))
        position += 2 + length
    return out


def test_round_trip_through_the_reader(tmp_path: Path) -> None:
    path = tmp_path / dji_photo_name(TAGS.timestamp, 1)
    write_dji_jpeg(path, _image(), TAGS)
    meta = read_photo_metadata(path)
    assert meta.position_source == "xmp"
    assert meta.latitude_deg == pytest.approx(TAGS.latitude_deg, abs=1e-9)
    assert meta.longitude_deg == pytest.approx(TAGS.longitude_deg, abs=1e-9)
    assert meta.absolute_altitude_m == TAGS.absolute_altitude_m
    assert meta.relative_altitude_m == TAGS.relative_altitude_m
    assert meta.gps_altitude_m == pytest.approx(TAGS.absolute_altitude_m, abs=1e-3)
    written = (meta.gimbal_yaw_deg, meta.gimbal_pitch_deg, meta.gimbal_roll_deg, meta.flight_yaw_deg,
               meta.flight_pitch_deg, meta.flight_roll_deg)  # fmt: skip
    assert written == (12.3, -90.0, 0.0, 14.56, -3.21, 1.5)
    assert meta.timestamp == TAGS.timestamp
    assert (meta.make, meta.model) == ("DJI", "FC8482")
    assert meta.focal_length_mm == pytest.approx(6.72)
    assert meta.focal_length_35mm_mm == 24.0
    assert (meta.width, meta.height) == (64, 48)


def test_pillow_reads_the_xmp_and_exif_directly(tmp_path: Path) -> None:
    path = tmp_path / "p.JPG"
    write_dji_jpeg(path, _image(), TAGS, quality=90)
    with Image.open(path) as img:
        description = img.getxmp()["xmpmeta"]["RDF"]["Description"]
        exif = img.getexif()
        pixels = np.asarray(img.convert("RGB"))
    assert description["GpsLatitude"] == "+46.123456789"
    assert description["GpsLongitude"] == "+7.987654321"
    assert description["AbsoluteAltitude"] == "+530.25"
    assert description["RelativeAltitude"] == "+30.10"
    assert description["GimbalYawDegree"] == "+12.30"
    assert description["GimbalPitchDegree"] == "-90.00"
    assert description["GimbalRollDegree"] == "+0.00"
    assert description["FlightYawDegree"] == "+14.56"
    assert description["FlightPitchDegree"] == "-3.21"
    assert description["FlightRollDegree"] == "+1.50"
    assert (description["Make"], description["Model"]) == ("DJI", "FC8482")
    gps = exif.get_ifd(ExifTags.IFD.GPSInfo)
    d, m, s = (float(v) for v in gps[ExifTags.GPS.GPSLatitude])
    assert gps[ExifTags.GPS.GPSLatitudeRef] == "N"
    assert d + m / 60 + s / 3600 == pytest.approx(TAGS.latitude_deg, abs=GPS_QUANTUM)
    d, m, s = (float(v) for v in gps[ExifTags.GPS.GPSLongitude])
    assert gps[ExifTags.GPS.GPSLongitudeRef] == "E"
    assert d + m / 60 + s / 3600 == pytest.approx(TAGS.longitude_deg, abs=GPS_QUANTUM)
    assert float(gps[ExifTags.GPS.GPSAltitude]) == pytest.approx(530.25)
    assert gps[ExifTags.GPS.GPSAltitudeRef] in (0, b"\x00")
    assert (exif[ExifTags.Base.Make], exif[ExifTags.Base.Model]) == ("DJI", "FC8482")
    sub = exif.get_ifd(ExifTags.IFD.Exif)
    assert sub[ExifTags.Base.DateTimeOriginal] == "2026:12:13 10:15:00"
    assert sub[ExifTags.Base.SubsecTimeOriginal] == "033"
    assert float(sub[ExifTags.Base.FocalLength]) == pytest.approx(6.72)
    assert sub[ExifTags.Base.FocalLengthIn35mmFilm] == 24
    assert (sub[ExifTags.Base.ExifImageWidth], sub[ExifTags.Base.ExifImageHeight]) == (64, 48)
    assert np.abs(pixels.astype(int) - _image()).mean() < 3  # a JPEG of the array, not something else


def test_segment_layout_is_djis(tmp_path: Path) -> None:
    path = tmp_path / "p.JPG"
    write_dji_jpeg(path, _image(), TAGS)
    data = path.read_bytes()
    assert data[:2] == b"\xff\xd8" and data[-2:] == b"\xff\xd9"
    segments = _segments(data)
    assert segments[0][0] == 0xE1 and segments[0][1].startswith(b"Exif\x00\x00")
    assert segments[1][0] == 0xE1 and segments[1][1].startswith(XMP_HEADER)
    assert DRONE_DJI_NAMESPACE.encode() in segments[1][1]
    assert not any(marker == 0xE0 for marker, _ in segments)  # no JFIF APP0: DJI writes none


def test_southern_western_below_sea_level_and_aware_time(tmp_path: Path) -> None:
    tz = timezone(timedelta(hours=-5))
    tags = replace(TAGS, latitude_deg=-33.8688, longitude_deg=-151.2093, absolute_altitude_m=-12.5,
                   relative_altitude_m=-0.4, gimbal_yaw_deg=-179.99,
                   timestamp=datetime(2026, 12, 13, 10, 15, 0, 999999, tzinfo=tz))  # fmt: skip
    path = tmp_path / "s.JPG"
    write_dji_jpeg(path, _image(), tags)
    meta = read_photo_metadata(path)
    assert (meta.latitude_deg, meta.longitude_deg) == (-33.8688, -151.2093)
    assert (meta.absolute_altitude_m, meta.relative_altitude_m, meta.gimbal_yaw_deg) == (-12.5, -0.4, -179.99)
    assert meta.gps_altitude_m == pytest.approx(-12.5)
    assert meta.timestamp == datetime(2026, 12, 13, 10, 15, 0, 999000, tzinfo=tz)  # milliseconds kept
    with Image.open(path) as img:
        gps = img.getexif().get_ifd(ExifTags.IFD.GPSInfo)
    assert (gps[ExifTags.GPS.GPSLatitudeRef], gps[ExifTags.GPS.GPSLongitudeRef]) == ("S", "W")
    d, m, s = (float(v) for v in gps[ExifTags.GPS.GPSLongitude])
    assert -(d + m / 60 + s / 3600) == pytest.approx(-151.2093, abs=GPS_QUANTUM)


def test_exiftool_reads_the_tags(tmp_path: Path) -> None:
    require_executable("exiftool", "libimage-exiftool-perl")
    path = tmp_path / "e.JPG"
    write_dji_jpeg(path, _image(), TAGS)
    result = subprocess.run(["exiftool", "-j", "-n", str(path)], capture_output=True, check=True, text=True)
    (tags,) = json.loads(result.stdout)
    # ExifTool passes XMP text through as written: signed decimals, like a DJI camera's own ("+198.31").
    xmp = {name: float(tags[name]) for name in ("AbsoluteAltitude", "RelativeAltitude", "GimbalYawDegree",
                                                "GimbalPitchDegree", "FlightYawDegree")}  # fmt: skip
    assert tags["AbsoluteAltitude"].startswith("+")
    assert tags["GPSLatitude"] == pytest.approx(TAGS.latitude_deg, abs=1e-9)
    assert tags["GPSLongitude"] == pytest.approx(TAGS.longitude_deg, abs=1e-9)
    assert tags["GPSAltitude"] == pytest.approx(530.25, abs=1e-3)
    assert xmp["AbsoluteAltitude"] == pytest.approx(530.25)
    assert xmp["RelativeAltitude"] == pytest.approx(30.1)
    assert xmp["GimbalYawDegree"] == pytest.approx(12.3)
    assert xmp["GimbalPitchDegree"] == pytest.approx(-90.0)
    assert xmp["FlightYawDegree"] == pytest.approx(14.56)
    assert (tags["Make"], tags["Model"]) == ("DJI", "FC8482")
    assert tags["FocalLengthIn35mmFormat"] == 24
    assert (tags["ImageWidth"], tags["ImageHeight"]) == (64, 48)


def test_write_is_atomic_and_overwrites(tmp_path: Path) -> None:
    path = tmp_path / "sub" / "a.JPG"
    write_dji_jpeg(path, _image(), TAGS)
    write_dji_jpeg(path, _image(24, 32), replace(TAGS, gimbal_yaw_deg=45.0))
    assert read_photo_metadata(path).gimbal_yaw_deg == 45.0
    with pytest.raises(ValueError, match="uint8"):
        write_dji_jpeg(path, _image().astype(np.float32), TAGS)
    assert read_photo_metadata(path).width == 32  # the failed write left the old file in place
    assert [p.name for p in path.parent.iterdir()] == ["a.JPG"]  # no temporary file left behind


def test_invalid_input_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="finite"):
        replace(TAGS, gimbal_yaw_deg=float("nan"))
    with pytest.raises(ValueError, match="range"):
        replace(TAGS, latitude_deg=91.0)
    with pytest.raises(ValueError, match="focal"):
        replace(TAGS, focal_length_35mm_mm=0)
    with pytest.raises(ValueError, match="height, width, 3"):
        write_dji_jpeg(tmp_path / "g.JPG", _image()[..., 0], TAGS)
    with pytest.raises(ValueError, match="quality"):
        write_dji_jpeg(tmp_path / "q.JPG", _image(), TAGS, quality=100)
    assert list(tmp_path.iterdir()) == []


def test_dji_photo_name() -> None:
    assert dji_photo_name(datetime(2026, 12, 13, 10, 15, 0), 1) == "DJI_20261213101500_0001_D.JPG"
    assert dji_photo_name(datetime(2026, 1, 2, 3, 4, 5, 600000), 9999) == "DJI_20260102030405_9999_D.JPG"
    for index in (0, 10000):
        with pytest.raises(ValueError):
            dji_photo_name(datetime(2026, 12, 13), index)
