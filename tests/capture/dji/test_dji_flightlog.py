"""read_flight_log on the real Phantom 4 Pro log (values read off the CSV) and on broken copies of it."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta, timezone
from pathlib import Path

import numpy as np
import pytest

from pivot_testbed.capture.dji import REQUIRED_COLUMNS, FlightLog, TelemetryError, read_flight_log

LOG = Path("real") / "dji_flightlog" / "phantom4pro_flight_log.csv"
CEST = timedelta(hours=2)  # the log was recorded in Denmark in July
ANGLE_TOL = 1e-4  # degrees: float64 epoch seconds resolve 0.24 us, i.e. ~1e-5 deg at these yaw rates


def _utc(year: int, month: int, day: int, hour: int, minute: int, second: int, micro: int = 0) -> float:
    return datetime(year, month, day, hour, minute, second, micro, tzinfo=UTC).timestamp()


@pytest.fixture(scope="module")
def log(fixtures_dir: Path) -> FlightLog:
    return read_flight_log(fixtures_dir / LOG, utc_offset=CEST)


def test_real_log_rows_and_time(log: FlightLog, fixtures_dir: Path) -> None:
    s = log.samples
    assert len(s.time_s) == len(log.is_video) == len(log.gimbal_mode) == 2437
    assert log.start_time == datetime(2018, 7, 4, 9, 19, 31, 701000, tzinfo=timezone(CEST))
    assert s.time_s[0] == pytest.approx(_utc(2018, 7, 4, 7, 19, 31, 701000), abs=1e-6)
    assert s.time_s[-1] == pytest.approx(_utc(2018, 7, 4, 7, 23, 37, 280000), abs=1e-6)
    assert s.time_s[1967] == pytest.approx(_utc(2018, 7, 4, 7, 22, 50), abs=1e-6)  # written without fraction
    assert np.all(np.diff(s.time_s) >= 0)
    assert not s.time_s.flags.writeable
    default = read_flight_log(fixtures_dir / LOG)  # default: the times are taken as UTC
    assert default.samples.time_s[0] - s.time_s[0] == pytest.approx(7200.0)
    assert default.start_time.utcoffset() == timedelta(0)


def test_real_log_first_and_last_rows(log: FlightLog) -> None:
    s = log.samples
    first = [s.latitude_deg[0], s.longitude_deg[0], s.height_m[0], s.altitude_m[0], s.flight_pitch_deg[0],
             s.flight_roll_deg[0], s.flight_yaw_deg[0], s.gimbal_pitch_deg[0], s.gimbal_roll_deg[0],
             s.gimbal_yaw_deg[0]]  # fmt: skip
    assert first == [55.507158, 10.717078, 0.0, 0.0, 1.0, 3.5, 131.0, 0.0, 0.0, 135.4]
    last = [s.latitude_deg[-1], s.longitude_deg[-1], s.height_m[-1], s.altitude_m[-1], s.flight_pitch_deg[-1],
            s.flight_roll_deg[-1], s.flight_yaw_deg[-1], s.gimbal_pitch_deg[-1], s.gimbal_roll_deg[-1],
            s.gimbal_yaw_deg[-1]]  # fmt: skip
    assert last == [55.507157, 10.717069, 0.6, 1.0, 0.2, 0.4, 141.8, -90.0, 0.0, 141.1]
    assert set(log.gimbal_mode) == {"YawFollow", "YawNoFollow"}


def test_real_log_recording_segments(log: FlightLog) -> None:
    segments = log.recording_segments()
    expected = [
        (_utc(2018, 7, 4, 7, 22, 23, 412000), _utc(2018, 7, 4, 7, 22, 40, 598000)),
        (_utc(2018, 7, 4, 7, 22, 55, 391000), _utc(2018, 7, 4, 7, 23, 16, 201000)),
    ]
    assert np.allclose(segments, expected, rtol=0, atol=1e-6)
    assert int(log.is_video.sum()) == (1874 - 1704) + (2228 - 2021)


def test_interpolate_hits_rows_and_midpoints(log: FlightLog) -> None:
    s = log.samples
    row = 2312  # CSV line 2314, 09:23:24.701
    at_row = log.interpolate(s.time_s[row])
    assert at_row.latitude_deg[0] == pytest.approx(55.50717, abs=1e-9)
    assert at_row.flight_yaw_deg[0] == pytest.approx(176.9, abs=1e-6)
    middle = log.interpolate([(s.time_s[row - 1] + s.time_s[row]) / 2])
    assert middle.height_m[0] == pytest.approx((7.1 + 6.9) / 2, abs=1e-6)
    assert middle.flight_roll_deg[0] == pytest.approx((-21.9 - 23.8) / 2, abs=1e-6)
    assert middle.time_s.shape == (1,)


def test_interpolate_yaw_on_the_circle(log: FlightLog) -> None:
    s = log.samples
    t = (s.time_s[2312] + s.time_s[2313]) / 2  # flight yaw 176.9 -> -179.3 across the +-180 seam
    assert log.interpolate(t).flight_yaw_deg[0] == pytest.approx(178.8, abs=ANGLE_TOL)
    t = (s.time_s[2313] + s.time_s[2314]) / 2  # gimbal yaw 177.5 -> -178.2
    assert log.interpolate(t).gimbal_yaw_deg[0] == pytest.approx(179.65, abs=ANGLE_TOL)
    t = s.time_s[2313] + 0.75 * (s.time_s[2314] - s.time_s[2313])  # past the seam: wrapped into [-180, 180)
    assert log.interpolate(t).gimbal_yaw_deg[0] == pytest.approx(-179.275, abs=ANGLE_TOL)


def test_interpolate_repeated_time_uses_last_row_and_refuses_extrapolation(log: FlightLog) -> None:
    s = log.samples
    assert log.interpolate(s.time_s[0]).flight_yaw_deg[0] == pytest.approx(130.9)  # 4th row at 09:19:31.701
    with pytest.raises(ValueError, match="within the log"):
        log.interpolate([s.time_s[0] - 0.1])
    with pytest.raises(ValueError, match="within the log"):
        log.interpolate(s.time_s[-1] + 0.1)
    with pytest.raises(ValueError, match="finite"):
        log.interpolate(np.nan)


# --- broken copies of the real log --------------------------------------------------------------------


@pytest.fixture(scope="module")
def real_lines(fixtures_dir: Path) -> list[str]:
    return (fixtures_dir / LOG).read_text(encoding="latin-1").splitlines()


def _write(tmp_path: Path, lines: list[str]) -> Path:
    path = tmp_path / "log.csv"
    path.write_bytes(("\r\n".join(lines) + "\r\n").encode("latin-1"))
    return path


def _set(line: str, header: str, column: str, value: str) -> str:
    cells = line.split(",")  # the real log quotes no cell
    cells[header.split(",").index(column)] = value
    return ",".join(cells)


def test_missing_columns_are_named(real_lines: list[str], tmp_path: Path) -> None:
    header = real_lines[0].replace("OSD.yaw,", "OSD.yaw_renamed,").replace("GIMBAL.mode,", "GIMBAL.moed,")
    with pytest.raises(TelemetryError) as info:
        read_flight_log(_write(tmp_path, [header, *real_lines[1:5]]))
    assert info.value.field == "OSD.yaw, GIMBAL.mode"
    assert "OSD.yaw" in str(info.value) and info.value.line == 1


def test_unparseable_values_give_the_csv_line(real_lines: list[str], tmp_path: Path) -> None:
    header = real_lines[0]
    for column, value in [("OSD.height [m]", "ten"), ("GIMBAL.yaw", ""), ("OSD.latitude", "nan")]:
        lines = [header, *real_lines[1:4], _set(real_lines[4], header, column, value)]
        with pytest.raises(TelemetryError) as info:
            read_flight_log(_write(tmp_path, lines))
        assert (info.value.field, info.value.line) == (column, 5)
    lines = [header, real_lines[1], _set(real_lines[2], header, "CUSTOM.updateTime", "04.07.2018 09:19")]
    with pytest.raises(TelemetryError) as info:
        read_flight_log(_write(tmp_path, lines))
    assert (info.value.field, info.value.line) == ("CUSTOM.updateTime", 3)


def test_time_going_backwards(real_lines: list[str], tmp_path: Path) -> None:
    with pytest.raises(TelemetryError, match="backwards") as info:
        read_flight_log(_write(tmp_path, [real_lines[0], real_lines[10], real_lines[5]]))
    assert info.value.line == 3


def test_short_row_empty_file_and_header_only(real_lines: list[str], tmp_path: Path) -> None:
    with pytest.raises(TelemetryError) as info:
        read_flight_log(_write(tmp_path, [real_lines[0], real_lines[1], "2018/07/04 09:19:32.000,,"]))
    assert (info.value.field, info.value.line) == ("row", 3)
    empty = tmp_path / "empty.csv"
    empty.write_bytes(b"")
    with pytest.raises(TelemetryError, match="empty"):
        read_flight_log(empty)
    with pytest.raises(TelemetryError, match="no data row"):
        read_flight_log(_write(tmp_path, [real_lines[0], ""]))


def test_no_fix_becomes_nan(real_lines: list[str], tmp_path: Path) -> None:
    header = real_lines[0]
    no_fix = _set(_set(real_lines[5], header, "OSD.latitude", "0"), header, "OSD.longitude", "0")
    log = read_flight_log(_write(tmp_path, [header, real_lines[4], no_fix, real_lines[6]]))
    assert np.isnan(log.samples.latitude_deg[1]) and np.isnan(log.samples.longitude_deg[1])
    assert log.samples.latitude_deg[0] == 55.507158


def test_required_columns_are_the_documented_ones() -> None:
    assert REQUIRED_COLUMNS == (
        "CUSTOM.updateTime", "CUSTOM.isVideo", "OSD.latitude", "OSD.longitude", "OSD.height [m]",
        "OSD.altitude [m]", "OSD.pitch", "OSD.roll", "OSD.yaw", "GIMBAL.pitch", "GIMBAL.roll", "GIMBAL.yaw",
        "GIMBAL.mode",
    )  # fmt: skip
