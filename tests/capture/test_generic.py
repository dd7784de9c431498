"""The generic adapter: images plus poses.csv, in WGS84 or ENU, with angles or quaternions, and bad CSVs."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta, timezone
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from PIL import Image
from scipy.spatial.transform import Rotation

from pivot_testbed.capture import AdapterOptions, TrajectoryFiles, adapter_for
from pivot_testbed.geometry.dji import enu_from_cam_rotation
from pivot_testbed.geometry.geodesy import enu_from_geodetic
from pivot_testbed.geometry.rotations import geodesic_angle_deg
from pivot_testbed.scene.enums import YawSource
from pivot_testbed.scene.model import GeodeticOrigin

from .dji.test_dji_photos import metadata

ORIGIN = GeodeticOrigin(latitude_deg=46.5, longitude_deg=7.25, height_m=500.0)


def _images(folder: Path, *names: str) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    for name in names:
        Image.new("RGB", (32, 24), (20, 200, 90)).save(folder / name)


def _read(folder: Path, **options: Any) -> TrajectoryFiles:
    return adapter_for("generic").read_trajectory(
        folder, "phone", metadata(device="generic"), AdapterOptions(**options)
    )


def test_wgs84_positions_with_dji_angles_accuracy_and_time(tmp_path: Path) -> None:
    _images(tmp_path, "b.jpg", "a.png")
    (tmp_path / "poses.csv").write_text(
        "image,latitude_deg,longitude_deg,height_m,yaw_deg,pitch_deg,roll_deg,timestamp,horizontal_accuracy_m,"
        "vertical_accuracy_m\n"
        "b.jpg,46.5,7.25,530.0,45.0,-30.0,1.0,2026-12-13T10:15:00,0.5,1.5\n"
        "a.png,46.5001,7.2501,531.0,50.0,-31.0,0.0,2026-12-13T10:15:01+00:00,,\n"
    )
    (tmp_path / "c.jpg").write_bytes(b"not listed")
    (tmp_path / ".DS_Store").write_bytes(b"")
    files = _read(tmp_path, utc_offset_hours=2.0)
    assert [frame.source.name for frame in files.frames] == ["b.jpg", "a.png"]  # CSV order
    assert files.used == [tmp_path / "poses.csv", tmp_path / "b.jpg", tmp_path / "a.png"]
    assert [p.name for p in files.recognised] == [".DS_Store"] and [p.name for p in files.unrecognised] == ["c.jpg"]
    first, second = (frame.raw for frame in files.frames)
    assert (first.latitude_deg, first.longitude_deg, first.absolute_altitude_m) == (46.5, 7.25, 530.0)
    assert (first.gimbal_yaw_deg, first.gimbal_pitch_deg, first.gimbal_roll_deg) == (45.0, -30.0, 1.0)
    assert first.flight_yaw_deg is None and first.relative_altitude_m is None
    assert (first.horizontal_accuracy_m, first.vertical_accuracy_m) == (0.5, 1.5)
    assert second.horizontal_accuracy_m is None
    assert (first.position_source, first.attitude_source) == ("csv", "csv:gimbal")
    assert files.frames[0].timestamp == datetime(2026, 12, 13, 10, 15, tzinfo=timezone(timedelta(hours=2)))
    assert files.frames[1].timestamp == datetime(2026, 12, 13, 10, 15, 1, tzinfo=UTC)


def test_enu_positions_and_quaternions_convert_without_loss(tmp_path: Path) -> None:
    rng = np.random.default_rng(42)
    rotations = Rotation.random(4, random_state=rng).as_matrix()
    rotations[0] = enu_from_cam_rotation(30.0, -90.0, 0.0)[0]  # nadir: yaw and roll merge
    positions = rng.uniform(-200.0, 200.0, size=(4, 3))
    names = [f"IMG_{i}.JPG" for i in range(4)]
    _images(tmp_path, *names)
    lines = ["# exported by a phone app", "# origin: 46.5, 7.25, 500.0", "image,east_m,north_m,up_m,qw,qx,qy,qz"]
    for name, position, rotation in zip(names, positions, rotations, strict=True):
        x, y, z, w = Rotation.from_matrix(rotation).as_quat()
        lines.append(",".join([name, *(repr(float(v)) for v in (*position, w, x, y, z))]))
    (tmp_path / "poses.csv").write_text("\n".join(lines) + "\n")
    raws = [frame.raw for frame in _read(tmp_path).frames]
    back = enu_from_geodetic(
        [r.latitude_deg for r in raws], [r.longitude_deg for r in raws], [r.absolute_altitude_m for r in raws], ORIGIN
    )
    np.testing.assert_allclose(back, positions, atol=1e-6)
    measured = enu_from_cam_rotation(
        [r.gimbal_yaw_deg for r in raws], [r.gimbal_pitch_deg for r in raws], [r.gimbal_roll_deg for r in raws]
    )
    assert float(geodesic_angle_deg(measured, rotations).max()) < 1e-6


@pytest.mark.parametrize(
    ("csv", "message"),
    [
        (
            "image,latitude_deg,longitude_deg,yaw_deg,pitch_deg,roll_deg\na.jpg,1,2,3,4,5\n",
            r"poses\.csv:1: missing column\(s\) \['height_m'\] of the position",
        ),
        (
            "image,latitude_deg,longitude_deg,height_m,yaw_deg,pitch_deg,roll_deg\na.jpg,46.5,7.2,x5,0,-90,0\n",
            r"poses\.csv:2: column 'height_m': not a number: 'x5'",
        ),
        (
            "# comment\nimage,latitude_deg,longitude_deg,height_m,qw,qx,qy,qz\n\na.jpg,46.5,7.2,5,1,1,0,0\n",
            r"poses\.csv:4: column 'qw': the quaternion \(qw, qx, qy, qz\) has norm 1\.414214, expected 1",
        ),
        (
            "image,latitude_deg,longitude_deg,height_m,yaw_deg,pitch_deg,roll_deg\nz.jpg,46.5,7.2,5,0,-90,0\n",
            r"poses\.csv:2: column 'image': .*z\.jpg not found",
        ),
        (
            "image,east_m,north_m,up_m,yaw_deg,pitch_deg,roll_deg\na.jpg,1,2,3,0,-90,0\n",
            r"poses\.csv: ENU columns need a '# origin: latitude_deg, longitude_deg, height_m' line",
        ),
        (
            "image,latitude_deg,longitude_deg,height_m,yaw,pitch_deg,roll_deg\na.jpg,1,2,3,0,-90,0\n",
            r"poses\.csv:1: unknown column\(s\) \['yaw'\]",
        ),
        (
            "image,latitude_deg,longitude_deg,height_m,east_m,north_m,up_m,yaw_deg,pitch_deg,roll_deg\n",
            r"poses\.csv:1: two positions given",
        ),
        (
            "image,latitude_deg,longitude_deg,height_m,yaw_deg,pitch_deg\na.jpg,1,2,3,0,-90\n",
            r"poses\.csv:1: missing column\(s\) \['roll_deg'\] of the attitude",
        ),
        (
            "image,latitude_deg,longitude_deg,height_m,yaw_deg,pitch_deg,roll_deg\na.jpg,91,2,3,0,-90,0\n",
            r"poses\.csv:2: column 'latitude_deg': out of \[-90, 90\]: 91\.0",
        ),
        (
            "image,latitude_deg,longitude_deg,height_m,yaw_deg,pitch_deg,roll_deg\na.jpg,1,2,3,0,-90\n",
            r"poses\.csv:2: 6 fields, the header names 7",
        ),
        (
            "image,latitude_deg,longitude_deg,height_m,yaw_deg,pitch_deg,roll_deg,timestamp\na.jpg,1,2,3,0,0,0,noon\n",
            r"poses\.csv:2: column 'timestamp': not an ISO 8601 time: 'noon'",
        ),
    ],
)
def test_a_bad_csv_is_one_error_naming_the_line_and_column(tmp_path: Path, csv: str, message: str) -> None:
    _images(tmp_path, "a.jpg")
    (tmp_path / "poses.csv").write_text(csv)
    with pytest.raises(ValueError, match=message) as caught:
        _read(tmp_path)
    assert "\n" not in str(caught.value)


def test_a_truncated_image_and_a_missing_csv_are_errors(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match=r"trajectory 'phone': .*poses\.csv not found"):
        _read(tmp_path)
    _images(tmp_path, "a.jpg")
    data = (tmp_path / "a.jpg").read_bytes()
    (tmp_path / "a.jpg").write_bytes(data[: len(data) // 2])
    (tmp_path / "poses.csv").write_text(
        "image,latitude_deg,longitude_deg,height_m,yaw_deg,pitch_deg,roll_deg\na.jpg,1,2,3,0,-90,0\n"
    )
    with pytest.raises(ValueError, match=r"poses\.csv:2: column 'image': cannot decode .*a\.jpg"):
        _read(tmp_path)


def test_yaw_source_flight_is_refused(tmp_path: Path) -> None:
    (tmp_path / "poses.csv").write_text("image,latitude_deg,longitude_deg,height_m,yaw_deg,pitch_deg,roll_deg\n")
    with pytest.raises(ValueError, match="camera's attitude only; yaw_source=flight needs an aircraft yaw"):
        _read(tmp_path, yaw_source=YawSource.FLIGHT)
