"""write_flight_log: real column names in the real order, and a round trip through read_flight_log."""

from __future__ import annotations

from dataclasses import replace
from datetime import UTC, datetime, timedelta
from pathlib import Path

import numpy as np
import pytest

from pivot_testbed.capture.dji import REQUIRED_COLUMNS, read_flight_log
from pivot_testbed.synth.formats import FlightLogRow, write_flight_log
from pivot_testbed.synth.formats.dji_flightlog import COLUMNS

START = datetime(2026, 12, 13, 10, 15, 0)
RATE_HZ = 10
TENTH = 0.05 + 1e-9  # half the 0.1 m / 0.1 deg the tool writes, plus float slack
MICRODEGREE = 5e-7 + 1e-12  # half the 6th decimal of the coordinates


def _rows(seconds: float = 3.0) -> list[FlightLogRow]:
    rows = []
    for i in range(round(seconds * RATE_HZ) + 1):
        t = i / RATE_HZ
        rows.append(
            FlightLogRow(
                time=START + timedelta(seconds=t),
                latitude_deg=46.1234567 + 1e-5 * t,
                longitude_deg=7.654321 - 2e-5 * t,
                height_m=30.0 + 0.5 * t,
                altitude_m=30.0 + 0.5 * t,
                flight_pitch_deg=-5.0,
                flight_roll_deg=2.0 * np.sin(t),
                flight_yaw_deg=170.0 + 10.0 * t,  # crosses +-180 at t = 1 s, written wrapped
                gimbal_pitch_deg=-90.0,
                gimbal_roll_deg=0.0,
                gimbal_yaw_deg=-175.0 - 3.0 * t,  # crosses the seam the other way
                is_video=1.0 <= t <= 2.0,
                is_photo=i == 5,
                gimbal_mode="YawNoFollow" if t > 2.5 else "YawFollow",
            )
        )
    return rows


def _wrap(degrees: np.ndarray) -> np.ndarray:
    return (degrees + 180.0) % 360.0 - 180.0


def test_header_is_the_real_tools_in_its_order(fixtures_dir: Path) -> None:
    real = (fixtures_dir / "real" / "dji_flightlog" / "phantom4pro_flight_log.csv").open(encoding="latin-1")
    with real:
        real_header = real.readline().rstrip("\r\n").split(",")
    positions = [real_header.index(column) for column in COLUMNS]
    assert positions == sorted(positions)
    assert set(REQUIRED_COLUMNS) <= set(COLUMNS)
    assert len(COLUMNS) > len(REQUIRED_COLUMNS)


def test_round_trip_through_the_reader(tmp_path: Path) -> None:
    rows = _rows()
    path = tmp_path / "DJIFlightRecord_2026-12-13_[10-15-00].csv"
    write_flight_log(path, rows)
    offset = timedelta(hours=1)
    log = read_flight_log(path, utc_offset=offset)
    s = log.samples
    expected_t = np.array([(row.time - offset).replace(tzinfo=UTC).timestamp() for row in rows])
    assert np.allclose(s.time_s, expected_t, rtol=0, atol=1e-6)
    assert log.start_time.replace(tzinfo=None) == START
    assert np.allclose(s.latitude_deg, [r.latitude_deg for r in rows], rtol=0, atol=MICRODEGREE)
    assert np.allclose(s.longitude_deg, [r.longitude_deg for r in rows], rtol=0, atol=MICRODEGREE)
    assert np.allclose(s.height_m, [r.height_m for r in rows], rtol=0, atol=TENTH)
    assert np.allclose(s.altitude_m, [r.altitude_m for r in rows], rtol=0, atol=TENTH)
    assert np.allclose(s.flight_roll_deg, [r.flight_roll_deg for r in rows], rtol=0, atol=TENTH)
    assert np.allclose(s.flight_yaw_deg, _wrap(np.array([r.flight_yaw_deg for r in rows])), rtol=0, atol=TENTH)
    assert np.allclose(s.gimbal_yaw_deg, _wrap(np.array([r.gimbal_yaw_deg for r in rows])), rtol=0, atol=TENTH)
    assert np.all(s.flight_yaw_deg < 180) and np.all(s.gimbal_yaw_deg >= -180)
    assert np.all(s.flight_pitch_deg == -5.0) and np.all(s.gimbal_pitch_deg == -90.0)
    assert log.gimbal_mode == tuple(r.gimbal_mode for r in rows)
    assert log.is_video.tolist() == [r.is_video for r in rows]
    (segment,) = log.recording_segments()
    assert segment == pytest.approx((expected_t[10], expected_t[20]), abs=1e-6)
    mid = log.interpolate(expected_t[10] + 0.05)  # yaw 180.0 -> 181.0, i.e. -180.0 -> -179.0 on file
    assert mid.flight_yaw_deg[0] == pytest.approx(-179.5, abs=1e-3)


def test_file_bytes_look_like_the_tools(tmp_path: Path) -> None:
    path = tmp_path / "log.csv"
    write_flight_log(path, _rows(2.2))
    lines = path.read_bytes().decode("latin-1").split("\r\n")
    assert lines[-1] == "" and all("\n" not in line for line in lines)  # CRLF throughout, final CRLF
    header = lines[0].split(",")
    row = dict(zip(header, lines[1].split(","), strict=True))
    assert row["CUSTOM.updateTime"] == "2026/12/13 10:15:00.000"
    assert row["OSD.latitude"] == "46.123457"
    assert row["OSD.height [m]"] == "30"  # shortest form, as the tool writes
    assert row["GIMBAL.roll"] == "0"
    assert row["OSD.flyTime [s]"] == "0"
    videos = [dict(zip(header, line.split(","), strict=True))["CUSTOM.isVideo"] for line in lines[1:-1]]
    assert videos[9:12] == ["", "Recording", "Recording"]
    assert videos[20:23] == ["Recording", "Stop", ""]  # 'Stop' on the row after recording ends
    photos = [dict(zip(header, line.split(","), strict=True))["CUSTOM.isPhoto"] for line in lines[1:-1]]
    assert photos.index("Yes") == 5 and photos.count("Yes") == 1


def test_invalid_input_is_refused(tmp_path: Path) -> None:
    rows = _rows(0.5)
    path = tmp_path / "log.csv"
    with pytest.raises(ValueError, match="no rows"):
        write_flight_log(path, [])
    with pytest.raises(ValueError, match="backwards"):
        write_flight_log(path, [rows[1], rows[0]])
    with pytest.raises(ValueError, match="naive"):
        replace(rows[0], time=START.replace(tzinfo=UTC))
    with pytest.raises(ValueError, match="finite"):
        replace(rows[0], height_m=float("inf"))
    assert not path.exists()
