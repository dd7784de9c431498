"""The ExifTool path: parsing its -ee JSON for DJI's embedded track, finding a new enough ExifTool, a live run."""

from __future__ import annotations

import json
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

from pivot_testbed.capture.dji import TelemetryError
from pivot_testbed.capture.dji.exiftool import (
    EXIFTOOL_ENV,
    ExifTool,
    find_exiftool,
    parse_embedded_telemetry,
    read_embedded_telemetry,
)

from ..builders import write_video
from ..fake_exiftool import VIDEO, mini4pro_json, write_fake_exiftool


def test_parse_maps_tags_orders_samples_and_applies_protobuf_defaults() -> None:
    telemetry = parse_embedded_telemetry(json.dumps([mini4pro_json()]), VIDEO)
    assert telemetry is not None
    np.testing.assert_allclose(telemetry.time_s, [0.0, 0.0333667, 0.0667334, 0.1001001])
    np.testing.assert_allclose(telemetry.duration_s, 0.0333667)
    v = telemetry.values
    np.testing.assert_allclose(v["latitude_deg"], [46.5001, np.nan, 46.5003, 46.5004])  # Doc2: no fix
    np.testing.assert_allclose(v["longitude_deg"], [7.2501, np.nan, 7.2503, 7.2504])
    np.testing.assert_allclose(v["absolute_altitude_m"], [530.1, 530.2, 530.3, 530.4])
    np.testing.assert_allclose(v["relative_altitude_m"], [30.1, 30.2, 30.3, 30.4])
    np.testing.assert_allclose(v["gimbal_pitch_deg"], [-30.0, -30.5, 0.0, -31.0])  # Doc3: dropped at 0
    np.testing.assert_allclose(v["gimbal_roll_deg"], [0.0, 0.0, 0.0, 0.0])  # never written: always 0
    np.testing.assert_allclose(v["gimbal_yaw_deg"], [179.0, 179.5, 180.0, -179.0])
    np.testing.assert_allclose(v["flight_pitch_deg"], [-2.0, -2.0, 0.0, -2.1])
    np.testing.assert_allclose(v["flight_roll_deg"], [0.0, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(v["flight_yaw_deg"], [-179.5, -179.8, 179.9, -178.0])


def test_parse_without_a_tag_in_the_whole_track_leaves_it_unknown() -> None:
    doc = {"Doc1": {"SampleTime": 0.0, "GPSLatitude": 46.5, "GPSLongitude": 7.25}}
    telemetry = parse_embedded_telemetry(json.dumps([doc]), VIDEO)
    assert telemetry is not None
    assert np.isnan(telemetry.values["gimbal_yaw_deg"]).all() and np.isnan(telemetry.values["flight_yaw_deg"]).all()
    assert np.isnan(telemetry.values["relative_altitude_m"]).all() and np.isnan(telemetry.duration_s).all()


def test_parse_returns_none_without_telemetry_samples() -> None:
    assert parse_embedded_telemetry(json.dumps([{"SourceFile": "x", "Main": {"Duration": 2.0}}]), VIDEO) is None
    assert parse_embedded_telemetry(json.dumps([{"Doc1": {"SampleTime": 0, "Text": "hello"}}]), VIDEO) is None


def test_parse_reads_exactly_zero_zero_as_no_fix() -> None:
    doc = {"Doc1": {"SampleTime": 0.0, "GPSLatitude": 0, "GimbalYaw": 5.0}}  # longitude dropped at 0 too
    telemetry = parse_embedded_telemetry(json.dumps([doc]), VIDEO)
    assert telemetry is not None and np.isnan(telemetry.values["latitude_deg"][0])


@pytest.mark.parametrize(
    ("document", "message"),
    [
        ("{not json", "ExifTool JSON: not JSON"),
        (json.dumps({"Doc1": {}}), "expected a list holding one object"),
        (json.dumps([{"Doc4": {"SampleTime": 0.1, "GimbalYaw": "north"}}]), r"ExifTool Doc4:GimbalYaw: not a number"),
        (json.dumps([{"Doc2": {"SampleTime": 0.1, "GPSLatitude": 95.0, "GPSLongitude": 7.0}}]), "out of range"),
        (json.dumps([{"Doc3": {"SampleTime": None, "GimbalYaw": 1.0}}]), r"Doc3:SampleTime: not a number"),
    ],
)
def test_parse_errors_name_the_video_and_the_tag(document: str, message: str) -> None:
    with pytest.raises(TelemetryError, match=rf"^{VIDEO}: .*{message}"):
        parse_embedded_telemetry(document, VIDEO)


def test_find_exiftool_takes_the_environment_variable(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    fake = write_fake_exiftool(tmp_path / "new", "13.59")
    monkeypatch.setenv(EXIFTOOL_ENV, str(fake))
    assert find_exiftool() == ExifTool(fake, (13, 59))
    monkeypatch.setenv(EXIFTOOL_ENV, str(write_fake_exiftool(tmp_path / "old", "12.57")))
    with pytest.raises(ValueError, match=r"is ExifTool 12\.57; the DJI embedded telemetry needs 13\.0 or newer"):
        find_exiftool()
    monkeypatch.setenv(EXIFTOOL_ENV, str(tmp_path / "missing"))
    with pytest.raises(ValueError, match="does not run as ExifTool"):
        find_exiftool()


def test_find_exiftool_passes_over_an_old_one_on_path(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(EXIFTOOL_ENV, raising=False)
    old = write_fake_exiftool(tmp_path / "old", "12.57")
    monkeypatch.setenv("PATH", str(old.parent))
    assert find_exiftool() is None
    new = write_fake_exiftool(tmp_path / "new", "13.10")
    monkeypatch.setenv("PATH", str(new.parent))
    assert find_exiftool() == ExifTool(new, (13, 10))
    monkeypatch.setenv("PATH", str(tmp_path / "nothing-here"))
    assert find_exiftool() is None


def test_read_embedded_telemetry_runs_the_executable(tmp_path: Path) -> None:
    fake = write_fake_exiftool(tmp_path / "bin", "13.59", json.dumps([mini4pro_json()]))
    telemetry = read_embedded_telemetry(ExifTool(fake, (13, 59)), VIDEO)
    assert telemetry is not None and len(telemetry.time_s) == 4 and telemetry.path == VIDEO
    failing = write_fake_exiftool(tmp_path / "failing", "13.59", "", exit_status=1)
    with pytest.raises(TelemetryError, match=rf"^{VIDEO}: ExifTool: failed: fake exiftool says no"):
        read_embedded_telemetry(ExifTool(failing, (13, 59)), VIDEO)


def test_live_exiftool_finds_no_embedded_track_in_a_plain_mp4(tmp_path: Path) -> None:
    """Runs only where an ExifTool >= 13 is installed ($PIVOT_EXIFTOOL or PATH); a PyAV MP4 has no djmd track."""
    exiftool = find_exiftool()
    if exiftool is None:
        pytest.skip("no ExifTool >= 13 on PATH or in $PIVOT_EXIFTOOL")
    video = write_video(tmp_path / "DJI_0001.MP4", 5, Fraction(30))
    assert read_embedded_telemetry(exiftool, video) is None
