"""The DJI adapter on photo trajectories: the real Brighton Beach photos, synthetic ones, and broken files."""

from __future__ import annotations

import csv
import math
from datetime import datetime, timedelta, timezone
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from pivot_testbed.capture import AdapterOptions, adapter_for
from pivot_testbed.capture.dji import TelemetryError
from pivot_testbed.scene.enums import (
    AltitudeBand,
    CameraDirection,
    CaptureMode,
    LensType,
    MandatoryLevel,
    MotionType,
    YawSource,
)
from pivot_testbed.scene.model import TrajectoryMetadata
from pivot_testbed.synth.formats import write_dji_jpeg

from ..builders import patch_xmp, photo_tags

BRIGHTON = Path("real") / "dji_photos_brighton_beach"
CDT = timezone(timedelta(hours=-5))  # Duluth, MN in June
ANGLE_COLUMNS = [
    ("gimbal_yaw_deg", "GimbalYawDegree"),
    ("gimbal_pitch_deg", "GimbalPitchDegree"),
    ("gimbal_roll_deg", "GimbalRollDegree"),
    ("flight_yaw_deg", "FlightYawDegree"),
    ("flight_pitch_deg", "FlightPitchDegree"),
    ("flight_roll_deg", "FlightRollDegree"),
]


def metadata(mode: CaptureMode = CaptureMode.PHOTOS, device: str = "dji_phantom_3") -> TrajectoryMetadata:
    return TrajectoryMetadata(
        mandatory_level=MandatoryLevel.CORE,
        motion_type=MotionType.BEV_TRAVERSE,
        altitude_band=AltitudeBand.MID,
        path_closed=False,
        camera_direction=CameraDirection.NADIR,
        lens_type=LensType.WIDE_FOV,
        resolution=(4000, 2250),
        aspect_ratio="16:9",
        capture_mode=mode,
        capture_device=device,
    )


def test_brighton_beach_photos_read_as_one_trajectory(fixtures_dir: Path) -> None:
    folder = fixtures_dir / BRIGHTON
    files = adapter_for("dji_phantom_3").read_trajectory(
        folder, "bev_traverse_mid", metadata(), AdapterOptions(utc_offset_hours=-5.0)
    )
    names = [frame.source.name for frame in files.frames]
    assert names == [f"DJI_{i:04d}.JPG" for i in range(18, 36)]  # capture order = name order here
    assert files.used == [frame.source for frame in files.frames]
    assert sorted(path.name for path in files.unrecognised) == ["LICENSE", "exiftool_metadata.csv"]
    assert files.recognised == []
    with (folder / "exiftool_metadata.csv").open(newline="") as handle:
        expected = {row["FileName"]: row for row in csv.DictReader(handle)}
    for frame in files.frames:
        row, raw = expected[frame.source.name], frame.raw
        assert raw.latitude_deg == pytest.approx(float(row["GPSLatitude"]), abs=1e-9)
        assert raw.longitude_deg == pytest.approx(float(row["GPSLongitude"]), abs=1e-9)
        assert raw.absolute_altitude_m == pytest.approx(float(row["AbsoluteAltitude"]))
        assert raw.relative_altitude_m == pytest.approx(float(row["RelativeAltitude"]))
        for field, column in ANGLE_COLUMNS:
            assert getattr(raw, field) == pytest.approx(float(row[column]))
        assert (raw.position_source, raw.attitude_source) == ("exif", "xmp:gimbal")
        assert raw.horizontal_accuracy_m is None and raw.vertical_accuracy_m is None
        stamp = datetime.strptime(row["DateTimeOriginal"], "%Y:%m:%d %H:%M:%S").replace(tzinfo=CDT)
        assert frame.timestamp == stamp and frame.video_frame_index is None and frame.video_time_s is None
    times = [frame.timestamp for frame in files.frames]
    assert times == sorted(times)


def _write_photos(folder: Path, stamps: list[tuple[str, datetime]], **changes: float) -> None:
    rgb = np.random.default_rng(7).integers(0, 256, size=(24, 32, 3), dtype=np.uint8)
    for index, (name, stamp) in enumerate(stamps):
        write_dji_jpeg(folder / name, rgb, photo_tags(index, stamp, **changes))


def test_photos_are_ordered_by_capture_time_then_name(tmp_path: Path) -> None:
    t0 = datetime(2026, 12, 13, 10, 0, 0)
    _write_photos(
        tmp_path,
        [
            ("DJI_0001.JPG", t0 + timedelta(seconds=5)),
            ("DJI_0002.JPG", t0),
            ("b.jpeg", t0 + timedelta(seconds=2)),
            ("a.JPG", t0 + timedelta(seconds=2)),
        ],
    )
    (tmp_path / "DJI_0001.DNG").write_bytes(b"raw")
    (tmp_path / ".DS_Store").write_bytes(b"")
    (tmp_path / "DJI_0003.MP4").write_bytes(b"")
    (tmp_path / "notes").mkdir()
    files = adapter_for("dji_drone_mini_4_pro").read_trajectory(
        tmp_path, "scattered", metadata(), AdapterOptions(yaw_source=YawSource.FLIGHT, utc_offset_hours=1.0)
    )
    assert [frame.source.name for frame in files.frames] == ["DJI_0002.JPG", "a.JPG", "b.jpeg", "DJI_0001.JPG"]
    assert sorted(path.name for path in files.recognised) == [".DS_Store", "DJI_0001.DNG"]
    assert sorted(path.name for path in files.unrecognised) == ["DJI_0003.MP4", "notes"]
    first = files.frames[0]
    assert first.timestamp == t0.replace(tzinfo=timezone(timedelta(hours=1)))
    assert first.raw.position_source == "xmp" and first.raw.attitude_source == "xmp:flight"
    assert first.raw.gimbal_yaw_deg == pytest.approx(10.0) and first.raw.flight_yaw_deg == pytest.approx(11.0)
    assert first.raw.latitude_deg == pytest.approx(46.5001) and first.raw.absolute_altitude_m == pytest.approx(540.0)


def test_rtk_standard_deviations_give_the_accuracies(tmp_path: Path) -> None:
    _write_photos(tmp_path, [("DJI_0001.JPG", datetime(2026, 12, 13, 10, 0, 0))])
    patch_xmp(
        tmp_path / "DJI_0001.JPG",
        b"drone-dji:FlightPitchDegree=",
        b'drone-dji:RtkStdLon="0.030" drone-dji:RtkStdLat="0.040" drone-dji:RtkStdHgt="0.050"\n'
        b"   drone-dji:FlightPitchDegree=",
    )
    raw = adapter_for("dji_mavic_3").read_trajectory(tmp_path, "t", metadata(), AdapterOptions()).frames[0].raw
    assert raw.horizontal_accuracy_m == pytest.approx(math.sqrt((0.03**2 + 0.04**2) / 2))
    assert raw.vertical_accuracy_m == pytest.approx(0.05)


@pytest.mark.parametrize(
    ("damage", "message"),
    [
        ("truncate", r"DJI_0001\.JPG: image: cannot decode the JPEG"),
        ("no_gps", r"DJI_0001\.JPG: GPS: no position"),
        ("zero", r"DJI_0001\.JPG: GPS \(xmp\): position is exactly \(0, 0\)"),
        ("nan", r"DJI_0001\.JPG: XMP drone-dji:GpsLatitude: not a finite number"),
        ("no_gimbal_yaw", r"DJI_0001\.JPG: XMP drone-dji:GimbalYawDegree: missing, and the camera attitude needs it"),
    ],
)
def test_a_broken_photo_is_one_error_naming_the_file(tmp_path: Path, damage: str, message: str) -> None:
    path = tmp_path / "DJI_0001.JPG"
    if damage == "no_gps":
        Image.new("RGB", (32, 24), (90, 120, 30)).save(path, "JPEG")
    else:
        _write_photos(
            tmp_path,
            [(path.name, datetime(2026, 12, 13, 10, 0, 0))],
            **({"latitude_deg": 0.0, "longitude_deg": 0.0} if damage == "zero" else {}),
        )
    if damage == "truncate":
        data = path.read_bytes()
        path.write_bytes(data[: len(data) // 2])
    elif damage == "nan":
        patch_xmp(path, b'GpsLatitude="+46.500000000"', b'GpsLatitude="NaN"')
    elif damage == "no_gimbal_yaw":
        patch_xmp(path, b'drone-dji:GimbalYawDegree="+0.00"', b"")
    _write_photos(tmp_path, [("DJI_0002.JPG", datetime(2026, 12, 13, 10, 0, 5))])
    with pytest.raises(TelemetryError, match=message) as caught:
        adapter_for("dji_drone_mini_4_pro").read_trajectory(tmp_path, "t", metadata(), AdapterOptions())
    assert "\n" not in str(caught.value)


def test_an_empty_photo_folder_is_an_error(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match=r"trajectory 'orbit': no JPG/JPEG photo in"):
        adapter_for("dji_drone_mini_4_pro").read_trajectory(tmp_path, "orbit", metadata(), AdapterOptions())
