"""read_srt on every real DJI SRT file (values read off the files by hand) and on malformed input."""

from __future__ import annotations

from datetime import datetime
from pathlib import Path
from typing import Any

import pytest

from pivot_testbed.capture.dji import SrtCue, TelemetryError, read_srt

SRT = Path("real") / "dji_srt"

# file -> (cue count, fields of the first cue, fields of the last cue); times in seconds, altitudes in metres
EXPECTED: dict[str, tuple[int, dict[str, Any], dict[str, Any]]] = {
    "Avata360_clip.SRT": (
        5,
        dict(start_s=0.0, end_s=0.041, frame_count=1, diff_time_s=0.041,
             timestamp=datetime(2026, 5, 27, 13, 10, 0, 15000), latitude_deg=53.365080,
             longitude_deg=6.460739,
             relative_altitude_m=5.4, absolute_altitude_m=-124.744, gimbal_yaw_deg=-162.8,
             gimbal_pitch_deg=0.0,
             gimbal_roll_deg=0.0, iso=200, exposure_time_s=1 / 6400, fnumber=1.9, ev=0.0,
             focal_length_35mm_mm=28.0, color_temperature_k=5845, color_mode="dlog_m"),
        dict(start_s=0.166, end_s=0.207, frame_count=5, timestamp=datetime(2026, 5, 27, 13, 10, 0, 181000),
             gimbal_yaw_deg=-162.8, color_temperature_k=5846),
    ),
    "MAVIC3_first3000.srt": (
        3000,
        dict(start_s=0.0, end_s=0.02, frame_count=1, diff_time_s=0.02,
             timestamp=datetime(2021, 12, 25, 12, 27, 52, 373000), latitude_deg=3.41531,
             longitude_deg=-3.37440,
             relative_altitude_m=-2.4, absolute_altitude_m=0.401, iso=220, exposure_time_s=1 / 8000,
             fnumber=3.2, ev=0.0, focal_length_35mm_mm=24.0, color_temperature_k=5115, color_mode="default",
             gimbal_yaw_deg=None),
        dict(start_s=59.98, end_s=60.0, frame_count=3000, timestamp=datetime(2021, 12, 25, 12, 28, 52,
             350000),
             latitude_deg=3.41496, longitude_deg=-3.37405, relative_altitude_m=-3.9,
             absolute_altitude_m=-1.099,
             iso=100, exposure_time_s=1 / 1000, fnumber=2.8),
    ),
    "Mini5PRO_clip.SRT": (
        5,
        dict(start_s=0.0, end_s=0.04, timestamp=datetime(2026, 5, 27, 13, 14, 22, 911000),
             latitude_deg=53.365108, longitude_deg=6.460719, relative_altitude_m=6.0,
             absolute_altitude_m=-122.769, ev=-0.7, fnumber=1.8, color_temperature_k=5263),
        dict(start_s=0.16, end_s=0.2, frame_count=5, timestamp=datetime(2026, 5, 27, 13, 14, 23, 71000),
             latitude_deg=53.365109, longitude_deg=6.460718, color_temperature_k=5262),
    ),
    "air2s.srt": (  # SrtCnt header, ms,us date, integer-coded fnum / focal_len, bare [altitude: ..]
        17,
        dict(start_s=0.0, end_s=0.033, frame_count=1, diff_time_s=0.033,
             timestamp=datetime(2022, 8, 7, 13, 40, 40, 774808), latitude_deg=41.424724,
             longitude_deg=2.234156,
             relative_altitude_m=117.0, absolute_altitude_m=None, exposure_time_s=1 / 80, fnumber=2.8,
             focal_length_35mm_mm=24.0, color_temperature_k=5744),
        dict(start_s=0.533, end_s=0.567, frame_count=17, diff_time_s=0.034,
             timestamp=datetime(2022, 8, 7, 13, 40, 41, 308639), latitude_deg=41.424730,
             longitude_deg=2.234102,
             relative_altitude_m=117.1, color_temperature_k=5757),
    ),
    "air3S_clip.SRT": (
        5,
        dict(start_s=0.0, end_s=0.016, timestamp=datetime(2026, 5, 17, 8, 28, 30, 219000),
             latitude_deg=34.270373, longitude_deg=-84.176160, relative_altitude_m=0.0,
             absolute_altitude_m=302.208, exposure_time_s=1 / 640, color_mode="hlg", iso=180),
        dict(start_s=0.066, end_s=0.082, timestamp=datetime(2026, 5, 17, 8, 28, 30, 285000)),
    ),
    "matrice_300.srt": (  # CRLF, GPS(lat, lon, altM), BAROMETER:..M
        381,
        dict(start_s=0.0, end_s=1.0, timestamp=datetime(2022, 6, 21, 16, 6, 17), latitude_deg=36.6146,
             longitude_deg=-6.1120, relative_altitude_m=0.3, frame_count=None, iso=None),
        dict(start_s=380.0, end_s=381.0, timestamp=datetime(2022, 6, 21, 16, 12, 37), latitude_deg=36.6146,
             longitude_deg=-6.1120, relative_altitude_m=0.0),
    ),
    "mavic_air.SRT": (  # no position at all
        2,
        dict(start_s=0.0, end_s=0.039, frame_count=1, diff_time_s=0.039,
             timestamp=datetime(2018, 2, 19, 8, 4, 51, 265847), latitude_deg=None, longitude_deg=None,
             relative_altitude_m=None, iso=100, exposure_time_s=1 / 240, fnumber=2.8, ev=0.0,
             color_temperature_k=5627, focal_length_35mm_mm=None, color_mode=None),
        dict(start_s=0.039, end_s=0.079, frame_count=2, diff_time_s=0.04,
             timestamp=datetime(2018, 2, 19, 8, 4, 51, 305846), latitude_deg=None),
    ),
    "mavic_air2.srt": (
        25,
        dict(start_s=0.0, end_s=0.016, timestamp=datetime(2022, 5, 1, 15, 1, 58, 531716),
             latitude_deg=41.420684, longitude_deg=2.162162, relative_altitude_m=27.3,
             exposure_time_s=1 / 500),
        dict(start_s=0.4, end_s=0.416, frame_count=25, timestamp=datetime(2022, 5, 1, 15, 1, 58, 931885),
             latitude_deg=41.420686, longitude_deg=2.162162, relative_altitude_m=29.2),
    ),
    "mavic_mini.SRT": (  # F/, SS, ISO, EV, GPS (lon, lat, n), H
        117,
        dict(start_s=0.0, end_s=1.0, fnumber=2.8, exposure_time_s=1 / 30.15, iso=260, ev=-1.7,
             latitude_deg=48.0771, longitude_deg=-121.7458, relative_altitude_m=200.7, timestamp=None),
        dict(start_s=116.0, end_s=117.0, exposure_time_s=1 / 67.93, iso=100, ev=0.0, latitude_deg=48.0775,
             longitude_deg=-121.7476, relative_altitude_m=200.8),
    ),
    "mavic_pro.SRT": (  # HOME(lon,lat) date / GPS(lon,lat,n) BAROMETER / ISO:.. Shutter:.. EV: Fnum:..
        468,
        dict(start_s=1.0, end_s=2.0, timestamp=datetime(2017, 8, 5, 14, 11, 51), latitude_deg=-20.2533,
             longitude_deg=149.0251, home_latitude_deg=-20.2532, home_longitude_deg=149.0251,
             relative_altitude_m=1.9, iso=100, exposure_time_s=1 / 60, fnumber=2.2, ev=None),
        dict(start_s=468.0, end_s=469.0, timestamp=datetime(2017, 8, 5, 14, 19, 39), latitude_deg=-20.2532,
             longitude_deg=149.0251, relative_altitude_m=0.0),
    ),
    "mix_p4rtk_mavic2pro.srt": (  # UTF-8 BOM; P4 RTK comma style, then Mavic 2 bracket style
        12,
        dict(start_s=904.904, end_s=905.905, fnumber=5.6, exposure_time_s=1 / 400, iso=100, ev=0.7,
             latitude_deg=-34.650200, longitude_deg=-59.409424, home_latitude_deg=-34.650736,
             home_longitude_deg=-59.407880, relative_altitude_m=17.39, flight_pitch_deg=-8.9,
             flight_roll_deg=2.9, flight_yaw_deg=-75.0, gimbal_pitch_deg=-27.3, gimbal_roll_deg=0.0,
             gimbal_yaw_deg=-76.0, timestamp=None, frame_count=None),
        dict(start_s=910.242, end_s=910.276, frame_count=9, diff_time_s=0.04,
             timestamp=datetime(2020, 10, 7, 12, 0, 10, 403182), latitude_deg=-34.651180,
             longitude_deg=-59.409483, relative_altitude_m=120.140999, fnumber=2.8, focal_length_35mm_mm=28.0,
             exposure_time_s=1 / 1600, color_temperature_k=5033, gimbal_yaw_deg=None),
    ),
    "neo2_clip.SRT": (
        5,
        dict(start_s=0.0, end_s=0.033, latitude_deg=45.607181, longitude_deg=13.753860,
             relative_altitude_m=0.0,
             absolute_altitude_m=113.9, iso=400, exposure_time_s=1 / 640, fnumber=2.2,
             color_temperature_k=5631,
             focal_length_35mm_mm=None),
        dict(start_s=0.133, end_s=0.166, timestamp=datetime(2026, 5, 15, 8, 24, 18, 757000),
             longitude_deg=13.753859, relative_altitude_m=0.1, absolute_altitude_m=114.0),
    ),
    "neo2_clip_nogps.SRT": (  # 0/0 until the fix arrives at cue 4
        6,
        dict(start_s=0.0, end_s=0.033, latitude_deg=None, longitude_deg=None, relative_altitude_m=0.4,
             absolute_altitude_m=269.099, ev=0.3, timestamp=datetime(2026, 5, 31, 16, 15, 29, 797000)),
        dict(start_s=0.165, end_s=0.198, latitude_deg=32.848932, longitude_deg=-84.861966),
    ),
    "p4_rtk.SRT": (  # F.PRY / G.PRY (pitch°, roll°, yaw°)
        55,
        dict(start_s=0.0, end_s=1.0, latitude_deg=-34.237922, longitude_deg=-58.851745,
             home_latitude_deg=-34.232707, home_longitude_deg=-58.847509, relative_altitude_m=85.8,
             flight_pitch_deg=2.7, flight_roll_deg=-7.0, flight_yaw_deg=110.1, gimbal_pitch_deg=-24.4,
             gimbal_roll_deg=0.0, gimbal_yaw_deg=110.4, fnumber=5.6, exposure_time_s=1 / 400, iso=100,
             ev=0.0),
        dict(start_s=54.0, end_s=55.0, latitude_deg=-34.232349, longitude_deg=-58.849196,
             relative_altitude_m=85.8, flight_pitch_deg=8.4, flight_roll_deg=-20.1, flight_yaw_deg=109.2,
             gimbal_pitch_deg=-24.4, gimbal_roll_deg=0.0, gimbal_yaw_deg=111.9),
    ),
    "p4p_sample.SRT": (  # blank lines doubled between cues
        5,
        dict(start_s=0.0, end_s=1.0, latitude_deg=47.4692, longitude_deg=8.2090, relative_altitude_m=45.6,
             fnumber=3.2, exposure_time_s=1 / 160, iso=100),
        dict(start_s=4.0, end_s=5.0, latitude_deg=47.4692, longitude_deg=8.2090, relative_altitude_m=45.6),
    ),
}  # fmt: skip


def _check(cue: SrtCue, expected: dict[str, Any]) -> None:
    for field, value in expected.items():
        got = getattr(cue, field)
        if isinstance(value, float):
            assert got == pytest.approx(value, rel=1e-12, abs=1e-12), field
        else:
            assert got == value, field


def test_every_real_file_is_covered(fixtures_dir: Path) -> None:
    on_disk = {p.name for p in (fixtures_dir / SRT).iterdir() if p.suffix.lower() == ".srt"}
    assert on_disk == set(EXPECTED)


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_real_file(fixtures_dir: Path, name: str) -> None:
    count, first, last = EXPECTED[name]
    cues = read_srt(fixtures_dir / SRT / name)
    assert len(cues) == count
    assert [cue.index for cue in cues] == list(range(1, count + 1))
    _check(cues[0], first)
    _check(cues[-1], last)
    starts = [cue.start_s for cue in cues]
    assert starts == sorted(starts)
    assert all(cue.end_s >= cue.start_s for cue in cues)


def test_neo2_fix_arrives_mid_clip(fixtures_dir: Path) -> None:
    cues = read_srt(fixtures_dir / SRT / "neo2_clip_nogps.SRT")
    assert [cue.latitude_deg is None for cue in cues] == [True, True, True, False, False, False]


def test_matrice_300_second_sixty_timecodes(fixtures_dir: Path) -> None:
    cues = read_srt(fixtures_dir / SRT / "matrice_300.srt")
    assert (cues[59].start_s, cues[59].end_s) == (59.0, 60.0)  # written "00:00:59,000 --> 00:00:60,000"
    assert cues[378].relative_altitude_m == -0.1


def test_mix_file_switches_format_mid_file(fixtures_dir: Path) -> None:
    cues = read_srt(fixtures_dir / SRT / "mix_p4rtk_mavic2pro.srt")
    assert [cue.frame_count for cue in cues[5:]] == [None, 2, 3, 5, 6, 8, 9]
    assert all(cue.flight_yaw_deg is not None for cue in cues[:6])
    assert all(cue.flight_yaw_deg is None for cue in cues[6:])


# --- malformed input ----------------------------------------------------------------------------------

GOOD_CUE = (
    '{n}\n00:00:0{n},000 --> 00:00:0{n},033\n<font size="28">FrameCnt: {n}, DiffTime: 33ms\n'
    "2026-12-13 10:15:00.033\n[iso: 100] [shutter: 1/1000.0] [fnum: 1.7] [ev: 0] [latitude: {lat}] "
    "[longitude: 7.123456] [rel_alt: 30.000 abs_alt: 530.000] [ct: 5500] </font>\n"
)


def _srt(tmp_path: Path, text: str, encoding: str = "utf-8") -> Path:
    path = tmp_path / "clip.SRT"
    path.write_bytes(text.encode(encoding))
    return path


def _error(tmp_path: Path, text: str) -> TelemetryError:
    path = _srt(tmp_path, text)
    with pytest.raises(TelemetryError) as info:
        read_srt(path)
    assert info.value.path == path
    return info.value


def test_malformed_number_names_field_and_line(tmp_path: Path) -> None:
    text = GOOD_CUE.format(n=1, lat="46.1") + "\n" + GOOD_CUE.format(n=2, lat="46.1.2")
    error = _error(tmp_path, text)
    assert (error.field, error.line) == ("latitude", 11)
    assert "46.1.2" in str(error) and ":11:" in str(error)


def test_time_going_backwards(tmp_path: Path) -> None:
    text = GOOD_CUE.format(n=2, lat="46.1") + "\n" + GOOD_CUE.format(n=1, lat="46.1")
    error = _error(tmp_path, text)
    assert (error.field, error.line) == ("timecode", 8)
    assert "backwards" in error.reason


def test_cue_ending_before_it_starts(tmp_path: Path) -> None:
    error = _error(tmp_path, "1\n00:00:02,000 --> 00:00:01,000\nGPS (8.2, 47.4, 18), H 45.60m\n")
    assert (error.field, error.line) == ("timecode", 2)


def test_unparseable_cues(tmp_path: Path) -> None:
    assert _error(tmp_path, "one\n00:00:00,000 --> 00:00:01,000\nH 1.0m\n").line == 1
    error = _error(tmp_path, "1\n00:00:00 --> 00:00:01\nH 1.0m\n")
    assert (error.field, error.line) == ("timecode", 2)
    error = _error(tmp_path, "1\n00:00:00,000 --> 00:00:01,000\nhello world\n")
    assert (error.field, error.line) == ("cue", 3)
    assert _error(tmp_path, "\n\n").field == "cue"


@pytest.mark.parametrize(
    ("payload", "field"),
    [
        ("[latitude: 95.0] [longitude: 7.0]", "latitude"),
        ("GPS (8.2)", "GPS"),
        ("F/2.8, SS 0, ISO 100", "SS"),
        ("F.PRY (1.0°, 2.0°)", "F.PRY"),
        ("<font>FrameCnt: 1, DiffTime: 33</font>", "DiffTime"),
        ("[iso: 1e3]", "iso"),
        ("2026-13-01 10:00:00.000", "date"),
        ("[shutter: 1/0]", "shutter"),
    ],
)
def test_bad_values(tmp_path: Path, payload: str, field: str) -> None:
    error = _error(tmp_path, f"1\n00:00:00,000 --> 00:00:01,000\n{payload}\n")
    assert (error.field, error.line) == (field, 3)


def test_small_variants(tmp_path: Path) -> None:
    """n/a values, a bare bracket shutter in seconds, EV as a fraction, a latin-1 degree sign."""
    text = "1\r\n00:00:00,000 --> 00:00:01,000\r\n[iso: n/a] [shutter: 2.5] [ev: -1/3] G.PRY (-90.0°, 0.0°, 12.5°)\r\n"
    (cue,) = read_srt(_srt(tmp_path, text, encoding="latin-1"))
    assert cue.iso is None
    assert cue.exposure_time_s == 2.5
    assert cue.ev == pytest.approx(-1 / 3)
    assert (cue.gimbal_pitch_deg, cue.gimbal_roll_deg, cue.gimbal_yaw_deg) == (-90.0, 0.0, 12.5)
