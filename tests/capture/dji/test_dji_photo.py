"""read_photo_metadata on the real Phantom 3 photos (against the ExifTool dump) and on crafted edge cases."""

from __future__ import annotations

import csv
from datetime import datetime, timedelta, timezone
from pathlib import Path

import numpy as np
import piexif
import pytest
from PIL import Image

from pivot_testbed.capture.dji import TelemetryError, read_photo_metadata

BEACH = Path("real") / "dji_photos_brighton_beach"


def _exiftool_rows(fixtures_dir: Path) -> list[dict[str, str]]:
    with (fixtures_dir / BEACH / "exiftool_metadata.csv").open(newline="") as handle:
        return list(csv.DictReader(handle))


def test_every_real_photo_matches_the_exiftool_dump(fixtures_dir: Path) -> None:
    rows = _exiftool_rows(fixtures_dir)
    assert len(rows) == 18
    for row in rows:
        meta = read_photo_metadata(fixtures_dir / BEACH / row["FileName"])
        name = row["FileName"]
        assert meta.position_source == "exif", name  # this model writes no XMP position
        assert meta.latitude_deg == pytest.approx(float(row["GPSLatitude"]), abs=1e-9), name
        assert meta.longitude_deg == pytest.approx(float(row["GPSLongitude"]), abs=1e-9), name
        assert meta.gps_altitude_m == pytest.approx(float(row["GPSAltitude"]), abs=1e-6), name
        assert meta.absolute_altitude_m == float(row["AbsoluteAltitude"]), name
        assert meta.relative_altitude_m == float(row["RelativeAltitude"]), name
        assert meta.gimbal_roll_deg == float(row["GimbalRollDegree"]), name
        assert meta.gimbal_pitch_deg == float(row["GimbalPitchDegree"]), name
        assert meta.gimbal_yaw_deg == float(row["GimbalYawDegree"]), name
        assert meta.flight_roll_deg == float(row["FlightRollDegree"]), name
        assert meta.flight_pitch_deg == float(row["FlightPitchDegree"]), name
        assert meta.flight_yaw_deg == float(row["FlightYawDegree"]), name
        assert meta.timestamp == datetime.strptime(row["DateTimeOriginal"], "%Y:%m:%d %H:%M:%S"), name
        assert meta.model == row["Model"], name
        # The repository keeps 640x360 copies of the 4000x2250 originals the dump was made from.
        assert (meta.width, meta.height) == (640, 360), name
        assert row["ImageSize"] == "4000 2250", name


def test_real_photo_camera_tags(fixtures_dir: Path) -> None:
    meta = read_photo_metadata(fixtures_dir / BEACH / "DJI_0018.JPG")
    assert meta.make == "DJI"  # EXIF pads it with NULs
    assert meta.model == "FC300S"
    assert meta.focal_length_mm == pytest.approx(3.61)
    assert meta.focal_length_35mm_mm == 20.0
    assert meta.timestamp is not None and meta.timestamp.tzinfo is None
    assert (meta.rtk_flag, meta.rtk_std_lat_m, meta.rtk_std_lon_m, meta.rtk_std_hgt_m) == (None,) * 4
    assert meta.gimbal_pitch_deg == pytest.approx(-89.9)  # nadir


# --- crafted files: Pillow writes the EXIF / XMP directly, independent of the synth writers ----------

_DJI_NS = 'xmlns:drone-dji="http://www.dji.com/drone-dji/1.0/"'


def _xmp(attributes: str) -> bytes:
    return (
        '<x:xmpmeta xmlns:x="adobe:ns:meta/"><rdf:RDF xmlns:rdf="http://www.w3.org/1999/02/22-rdf-syntax-ns#">'
        f'<rdf:Description rdf:about="DJI Meta Data" {_DJI_NS} {attributes}/></rdf:RDF></x:xmpmeta>'
    ).encode()


def _gps_exif(lat: tuple, lat_ref: bytes, lon: tuple, lon_ref: bytes, **extra: dict) -> bytes:
    gps = {
        piexif.GPSIFD.GPSLatitudeRef: lat_ref,
        piexif.GPSIFD.GPSLatitude: lat,
        piexif.GPSIFD.GPSLongitudeRef: lon_ref,
        piexif.GPSIFD.GPSLongitude: lon,
    }
    return piexif.dump({"GPS": gps, **extra})


def _jpeg(path: Path, exif: bytes | None = None, xmp: bytes | None = None, size: tuple[int, int] = (64, 48)) -> Path:
    image = Image.fromarray(np.full((size[1], size[0], 3), 128, np.uint8))
    options: dict[str, bytes] = {}
    if exif is not None:
        options["exif"] = exif
    if xmp is not None:
        options["xmp"] = xmp
    image.save(path, "JPEG", **options)
    return path


def test_xmp_position_wins_over_exif_and_rtk_tags_are_read(tmp_path: Path) -> None:
    exif = _gps_exif(((10, 1), (0, 1), (0, 1)), b"N", ((20, 1), (0, 1), (0, 1)), b"E")
    xmp = _xmp(
        'drone-dji:GpsLatitude="+46.123456789" drone-dji:GpsLongitude="-7.5" '
        'drone-dji:AbsoluteAltitude="+530.25" drone-dji:RelativeAltitude="+30.10" '
        'drone-dji:RtkFlag="50" drone-dji:RtkStdLon="0.012" drone-dji:RtkStdLat="0.011" '
        'drone-dji:RtkStdHgt="0.02"'
    )
    meta = read_photo_metadata(_jpeg(tmp_path / "a.jpg", exif, xmp))
    assert meta.position_source == "xmp"
    assert (meta.latitude_deg, meta.longitude_deg) == (46.123456789, -7.5)
    assert (meta.absolute_altitude_m, meta.relative_altitude_m) == (530.25, 30.1)
    assert meta.rtk_flag == 50
    assert (meta.rtk_std_lon_m, meta.rtk_std_lat_m, meta.rtk_std_hgt_m) == (0.012, 0.011, 0.02)
    assert meta.gps_altitude_m is None and meta.gimbal_yaw_deg is None
    assert (meta.width, meta.height) == (64, 48)


def test_misspelt_longtitude_and_element_form_xmp(tmp_path: Path) -> None:
    xmp = (
        '<x:xmpmeta xmlns:x="adobe:ns:meta/"><rdf:RDF xmlns:rdf="http://www.w3.org/1999/02/22-rdf-syntax-ns#">'
        f"<rdf:Description {_DJI_NS}>"
        "<drone-dji:GpsLatitude>-33.5</drone-dji:GpsLatitude>"
        "<drone-dji:GpsLongtitude>151.25</drone-dji:GpsLongtitude>"
        "<drone-dji:GimbalYawDegree>-40.10</drone-dji:GimbalYawDegree>"
        "</rdf:Description></rdf:RDF></x:xmpmeta>"
    ).encode()
    meta = read_photo_metadata(_jpeg(tmp_path / "b.jpg", xmp=xmp))
    assert (meta.latitude_deg, meta.longitude_deg, meta.gimbal_yaw_deg) == (-33.5, 151.25, -40.1)


def test_exif_fallback_signs_altitude_below_sea_level_and_time_with_offset(tmp_path: Path) -> None:
    exif = _gps_exif(
        ((33, 1), (30, 1), (0, 1)),
        b"S",
        ((70, 1), (15, 1), (36, 1)),
        b"W",
        Exif={
            piexif.ExifIFD.DateTimeOriginal: b"2026:12:13 10:15:00",
            piexif.ExifIFD.SubSecTimeOriginal: b"25",
            piexif.ExifIFD.OffsetTimeOriginal: b"-03:30",
        },
    )
    exif_dict = piexif.load(exif)
    exif_dict["GPS"][piexif.GPSIFD.GPSAltitudeRef] = 1
    exif_dict["GPS"][piexif.GPSIFD.GPSAltitude] = (12500, 1000)
    meta = read_photo_metadata(_jpeg(tmp_path / "c.jpg", piexif.dump(exif_dict)))
    assert meta.position_source == "exif"
    assert meta.latitude_deg == pytest.approx(-33.5)
    assert meta.longitude_deg == pytest.approx(-(70 + 15 / 60 + 36 / 3600))
    assert meta.gps_altitude_m == pytest.approx(-12.5)
    tz = timezone(-timedelta(hours=3, minutes=30))
    assert meta.timestamp == datetime(2026, 12, 13, 10, 15, 0, 250000, tzinfo=tz)


def _raises(path: Path, field_part: str) -> TelemetryError:
    with pytest.raises(TelemetryError) as info:
        read_photo_metadata(path)
    assert field_part in info.value.field
    assert info.value.path == path
    assert str(path) in str(info.value)
    return info.value


def test_truncated_real_photo_is_refused(fixtures_dir: Path, tmp_path: Path) -> None:
    data = (fixtures_dir / BEACH / "DJI_0018.JPG").read_bytes()
    truncated = tmp_path / "DJI_0018.JPG"
    truncated.write_bytes(data[: len(data) // 2])
    _raises(truncated, "image")


def test_not_a_jpeg_and_garbage_are_refused(tmp_path: Path) -> None:
    png = tmp_path / "x.png"
    Image.new("RGB", (8, 8)).save(png)
    _raises(png, "image")
    garbage = tmp_path / "y.jpg"
    garbage.write_bytes(b"not an image at all")
    _raises(garbage, "image")


def test_no_gps_at_all(tmp_path: Path) -> None:
    _raises(_jpeg(tmp_path / "nogps.jpg"), "GPS")
    xmp_without_position = _xmp('drone-dji:GimbalYawDegree="+1.00"')
    _raises(_jpeg(tmp_path / "nogps2.jpg", xmp=xmp_without_position), "GPS")


def test_position_zero_zero_is_refused_from_either_source(tmp_path: Path) -> None:
    zero = ((0, 1), (0, 1), (0, 1))
    error = _raises(_jpeg(tmp_path / "z1.jpg", _gps_exif(zero, b"N", zero, b"E")), "GPS")
    assert "(0, 0)" in error.reason
    xmp = _xmp('drone-dji:GpsLatitude="0.000000" drone-dji:GpsLongitude="0.000000"')
    _raises(_jpeg(tmp_path / "z2.jpg", xmp=xmp), "GPS")


def test_nan_and_unparseable_numbers_are_refused(tmp_path: Path) -> None:
    nan_exif = _gps_exif(((46, 0), (0, 1), (0, 1)), b"N", ((7, 1), (0, 1), (0, 1)), b"E")  # 46/0 = NaN
    _raises(_jpeg(tmp_path / "n1.jpg", nan_exif), "GPSLatitude")
    nan_xmp = _xmp('drone-dji:GpsLatitude="nan" drone-dji:GpsLongitude="7.0"')
    _raises(_jpeg(tmp_path / "n2.jpg", xmp=nan_xmp), "GpsLatitude")
    bad_yaw = _xmp('drone-dji:GpsLatitude="46.0" drone-dji:GpsLongitude="7.0" drone-dji:GimbalYawDegree="+4a.0"')
    error = _raises(_jpeg(tmp_path / "n3.jpg", xmp=bad_yaw), "GimbalYawDegree")
    assert "+4a.0" in error.reason
    bad_flag = _xmp('drone-dji:GpsLatitude="46.0" drone-dji:GpsLongitude="7.0" drone-dji:RtkFlag="fixed"')
    _raises(_jpeg(tmp_path / "n4.jpg", xmp=bad_flag), "RtkFlag")


def test_bad_references_half_positions_and_bad_times_are_refused(tmp_path: Path) -> None:
    one = ((46, 1), (0, 1), (0, 1))
    _raises(_jpeg(tmp_path / "r1.jpg", _gps_exif(one, b"X", one, b"E")), "GPSLatitudeRef")
    _raises(_jpeg(tmp_path / "r2.jpg", xmp=_xmp('drone-dji:GpsLatitude="46.0"')), "GpsLatitude/GpsLongitude")
    out_of_range = _xmp('drone-dji:GpsLatitude="95.0" drone-dji:GpsLongitude="7.0"')
    _raises(_jpeg(tmp_path / "r3.jpg", xmp=out_of_range), "GPS")
    bad_time = _gps_exif(one, b"N", one, b"E", Exif={piexif.ExifIFD.DateTimeOriginal: b"2026-12-13 10:15"})
    _raises(_jpeg(tmp_path / "r4.jpg", bad_time), "DateTimeOriginal")
