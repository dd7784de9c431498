"""The DJI adapter on video trajectories: synthesized MP4s with SRTs, flight logs, an embedded track, real SRTs."""

from __future__ import annotations

import json
from datetime import UTC, datetime, timedelta, timezone
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from pivot_testbed.capture import AdapterOptions, TrajectoryFiles, adapter_for
from pivot_testbed.capture.dji import TelemetryError, read_srt
from pivot_testbed.capture.dji.exiftool import EXIFTOOL_ENV
from pivot_testbed.scene.enums import CaptureMode, YawSource
from pivot_testbed.synth.formats import write_flight_log, write_srt

from ..builders import (
    LOCAL_START,
    UTC_OFFSET_H,
    flight_log_rows,
    gimbal_yaw,
    srt_frames,
    track_position,
    write_video,
)
from ..fake_exiftool import mini4pro_json, write_fake_exiftool
from .test_dji_photos import metadata

NTSC = Fraction(30000, 1001)
LOCAL = timezone(timedelta(hours=UTC_OFFSET_H))
SRT_DIR = Path("real") / "dji_srt"


@pytest.fixture(autouse=True)
def _no_exiftool(monkeypatch: pytest.MonkeyPatch) -> None:
    """Tests run the same with or without an ExifTool installed: none, unless a test provides a fake one."""
    monkeypatch.delenv(EXIFTOOL_ENV, raising=False)
    monkeypatch.setenv("PATH", "")


def _video_with_srt(folder: Path, stem: str, frames: int, cues: int, start: datetime = LOCAL_START) -> Path:
    created = (start - timedelta(hours=UTC_OFFSET_H)).replace(tzinfo=UTC)
    video = write_video(folder / f"{stem}.MP4", frames, NTSC, creation_time=created)
    write_srt(folder / f"{stem}.SRT", srt_frames(cues, float(NTSC), start), frame_duration_s=1001 / 30000)
    return video


def _log(folder: Path, first: datetime, seconds: float, recording: tuple[datetime, datetime] | None) -> Path:
    path = folder / "logs" / "DJIFlightRecord.csv"
    write_flight_log(path, flight_log_rows(first, seconds, recording))
    return path


def _read(folder: Path, **options: Any) -> TrajectoryFiles:
    settings = {"utc_offset_hours": UTC_OFFSET_H, **options}
    trajectory = metadata(CaptureMode.VIDEO_FRAMES)
    return adapter_for("dji_drone_mini_4_pro").read_trajectory(
        folder, "orbit_inward_low", trajectory, AdapterOptions(**settings)
    )


RECORDING = (LOCAL_START, LOCAL_START + timedelta(seconds=1))


def test_srt_positions_and_flight_log_attitude_matched_by_time(tmp_path: Path) -> None:
    folder = tmp_path / "orbit"
    video = _video_with_srt(folder, "DJI_0001", 30, 30)
    for name in ("DJI_0001.LRF", "DJI_0001.THM", "DJI_0001.JPG", ".DS_Store", "DJI_0099.SRT", "notes.txt"):
        (folder / name).write_bytes(b"x")
    log = _log(tmp_path, LOCAL_START - timedelta(seconds=5), 15.0, RECORDING)
    files = _read(folder, flight_logs=(log,))
    assert len(files.frames) == 30
    assert files.used == [video, folder / "DJI_0001.SRT", log]
    assert sorted(p.name for p in files.recognised) == [".DS_Store", "DJI_0001.JPG", "DJI_0001.LRF", "DJI_0001.THM"]
    assert sorted(p.name for p in files.unrecognised) == ["DJI_0099.SRT", "notes.txt"]
    for index, frame in enumerate(files.frames):
        t = index * 1001 / 30000
        assert (frame.source, frame.video_frame_index, frame.video_time_s) == (video, index, pytest.approx(t))
        assert frame.timestamp == pytest.approx(
            (LOCAL_START + timedelta(seconds=t)).replace(tzinfo=LOCAL), abs=timedelta(milliseconds=1)
        )
        assert frame.timestamp is not None and frame.timestamp.utcoffset() == timedelta(hours=UTC_OFFSET_H)
        latitude, longitude, relative, absolute = track_position(t)
        raw = frame.raw
        assert raw.latitude_deg == pytest.approx(latitude, abs=1e-6)  # the SRT writes 6 decimals
        assert raw.longitude_deg == pytest.approx(longitude, abs=1e-6)
        assert raw.relative_altitude_m == pytest.approx(relative, abs=1e-3)
        assert raw.absolute_altitude_m == pytest.approx(absolute, abs=1e-3)
        assert raw.gimbal_yaw_deg is not None
        yaw_error = (raw.gimbal_yaw_deg - gimbal_yaw(t) + 180.0) % 360.0 - 180.0
        assert abs(yaw_error) < 0.06  # the log writes 0.1 deg; crosses +-180 at t = 0.5 s
        assert raw.gimbal_pitch_deg == pytest.approx(-30.0) and raw.flight_pitch_deg == pytest.approx(-2.0)
        assert (raw.position_source, raw.attitude_source) == ("srt", "flight_log:gimbal")
    flight = _read(folder, flight_logs=(log,), yaw_source=YawSource.FLIGHT)
    assert {frame.raw.attitude_source for frame in flight.frames} == {"flight_log:flight"}


def test_videos_are_ordered_by_their_clock(tmp_path: Path) -> None:
    _video_with_srt(tmp_path, "DJI_0001", 3, 3, LOCAL_START + timedelta(seconds=20))
    _video_with_srt(tmp_path, "DJI_0002", 3, 3)
    log = _log(tmp_path, LOCAL_START - timedelta(seconds=1), 25.0, None)
    files = _read(tmp_path, flight_logs=(log,))
    assert [(frame.source.name, frame.video_frame_index) for frame in files.frames] == [
        ("DJI_0002.MP4", 0),
        ("DJI_0002.MP4", 1),
        ("DJI_0002.MP4", 2),
        ("DJI_0001.MP4", 0),
        ("DJI_0001.MP4", 1),
        ("DJI_0001.MP4", 2),
    ]
    assert files.used.count(log) == 1  # used by both videos, listed once


def test_the_embedded_track_comes_first_and_needs_no_flight_log(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    _video_with_srt(tmp_path / "t", "DJI_0001", 4, 4)
    fake = write_fake_exiftool(tmp_path / "bin", "13.59", json.dumps([mini4pro_json()]))
    monkeypatch.setenv(EXIFTOOL_ENV, str(fake))
    raw = [frame.raw for frame in _read(tmp_path / "t").frames]
    assert [r.position_source for r in raw] == ["embedded", "srt", "embedded", "embedded"]  # sample 2: no GPS fix
    assert raw[0].latitude_deg == pytest.approx(46.5001) and raw[1].latitude_deg == pytest.approx(
        track_position(1001 / 30000)[0], abs=1e-6
    )
    assert [r.attitude_source for r in raw] == ["embedded:gimbal"] * 4
    assert [r.gimbal_pitch_deg for r in raw] == pytest.approx([-30.0, -30.5, 0.0, -31.0])
    assert [r.gimbal_yaw_deg for r in raw] == pytest.approx([179.0, 179.5, 180.0, -179.0])
    assert [r.flight_yaw_deg for r in raw] == pytest.approx([-179.5, -179.8, 179.9, -178.0])


def test_an_srt_with_fewer_cues_than_frames_is_an_error(tmp_path: Path) -> None:
    _video_with_srt(tmp_path, "DJI_0001", 40, 30)
    with pytest.raises(TelemetryError) as caught:
        _read(tmp_path)
    assert str(caught.value) == (
        f"{tmp_path / 'DJI_0001.SRT'}: coverage: 30 cues for the 40 frames of DJI_0001.MP4: 10 frames (0.334 s, "
        "first frame 30 at 1.001 s) lie outside the telemetry, which covers 0.000-1.001 s of the 1.335 s video"
    )


def test_an_srt_going_back_in_time_is_an_error_naming_it(tmp_path: Path) -> None:
    _video_with_srt(tmp_path, "DJI_0001", 3, 3)
    srt = tmp_path / "DJI_0001.SRT"
    srt.write_text(srt.read_text().replace("00:00:00,067 -->", "00:00:00,010 -->"))
    with pytest.raises(TelemetryError, match=rf"^{srt}:\d+: timecode: time goes backwards"):
        _read(tmp_path)


def test_a_video_no_flight_log_covers_is_an_error(tmp_path: Path) -> None:
    _video_with_srt(tmp_path, "DJI_0001", 30, 30)
    log = _log(tmp_path, LOCAL_START - timedelta(seconds=5), 5.5, None)  # ends 0.5 s into the video
    message = (
        r"DJI_0001\.MP4: flight log: no flight log covers the video \(2026-12-13T09:1[45]:\d\d\.\d{3}Z to "
        r"2026-12-13T09:15:00.967Z\): the closest, DJIFlightRecord\.csv, misses 0\.000 s before and 0\.46\d s after it"
    )
    with pytest.raises(TelemetryError, match=message):
        _read(tmp_path, flight_logs=(log,))


def test_a_flight_log_recording_at_another_time_is_a_clock_error(tmp_path: Path) -> None:
    _video_with_srt(tmp_path, "DJI_0001", 30, 30)
    later = (LOCAL_START + timedelta(seconds=5), LOCAL_START + timedelta(seconds=6))
    log = _log(tmp_path, LOCAL_START - timedelta(seconds=5), 15.0, later)
    message = r"DJI_0001\.MP4: clock: DJIFlightRecord\.csv records video from .* the clocks disagree by 5\.000 s"
    with pytest.raises(TelemetryError, match=message + r", more than max_clock_offset_s = 2\.0"):
        _read(tmp_path, flight_logs=(log,))
    assert len(_read(tmp_path, flight_logs=(log,), max_clock_offset_s=6.0).frames) == 30


def test_an_mp4_clock_off_the_srt_is_an_error(tmp_path: Path) -> None:
    video = _video_with_srt(tmp_path, "DJI_0001", 3, 3)
    write_video(video, 3, NTSC, creation_time=datetime(2026, 12, 13, 9, 15, 30, tzinfo=UTC))
    with pytest.raises(TelemetryError, match=r"DJI_0001\.MP4: clock: .*disagree by 29\.9\d\d s"):
        _read(tmp_path)


def test_without_any_attitude_the_error_says_where_it_looked(tmp_path: Path) -> None:
    _video_with_srt(tmp_path, "DJI_0001", 3, 3)
    with pytest.raises(
        TelemetryError,
        match=r"DJI_0001\.MP4: gimbal: 3 of 3 frames have no gimbal attitude "
        r"\(yaw, pitch, roll\) \(first frame 0 at 0\.000 s\); sources: "
        r"DJI_0001\.SRT \(srt\), no flight log",
    ):
        _read(tmp_path)


def test_no_video_in_a_video_trajectory_is_an_error(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match=r"trajectory 'orbit_inward_low': no MP4/MOV video"):
        _read(tmp_path)


def test_real_p4_rtk_srt_gives_positions_and_attitude(tmp_path: Path, fixtures_dir: Path) -> None:
    """The Phantom 4 RTK SRT: 55 one-second cues with F.PRY / G.PRY and no dates; a 2 fps video of 55 s."""
    cues = read_srt(fixtures_dir / SRT_DIR / "p4_rtk.SRT")
    end = datetime(2026, 12, 13, 9, 0, 55, tzinfo=UTC)  # this generation stamps the MP4 at the end
    write_video(tmp_path / "p4_rtk.MP4", 110, Fraction(2), creation_time=end)
    (tmp_path / "p4_rtk.SRT").write_bytes((fixtures_dir / SRT_DIR / "p4_rtk.SRT").read_bytes())
    frames = _read(tmp_path, utc_offset_hours=0.0).frames
    assert len(frames) == 110
    assert frames[0].timestamp == datetime(2026, 12, 13, 9, 0, 0, tzinfo=UTC)
    for k in (0, 17, 54):
        raw = frames[2 * k].raw
        assert (raw.latitude_deg, raw.longitude_deg) == (cues[k].latitude_deg, cues[k].longitude_deg)
        assert (raw.gimbal_yaw_deg, raw.gimbal_pitch_deg, raw.flight_yaw_deg) == (
            cues[k].gimbal_yaw_deg,
            cues[k].gimbal_pitch_deg,
            cues[k].flight_yaw_deg,
        )
        assert (raw.position_source, raw.attitude_source) == ("srt", "srt:gimbal")
    middle = frames[2 * 17 + 1].raw  # t = 17.5 s: half way between cues 17 and 18
    halfway = (cues[17].latitude_deg or 0.0) / 2 + (cues[18].latitude_deg or 0.0) / 2
    assert middle.latitude_deg == pytest.approx(halfway)
    assert frames[-1].raw.latitude_deg == cues[54].latitude_deg  # the last cue holds over its second


def test_real_mavic3_srt_cues_with_a_flight_log(tmp_path: Path, fixtures_dir: Path) -> None:
    """The first 50 cues (1 s at 50 fps) of the real Mavic 3 SRT against a 50 fps video; attitude from a log."""
    text = (fixtures_dir / SRT_DIR / "MAVIC3_first3000.srt").read_text(encoding="utf-8")
    (tmp_path / "DJI_0001.SRT").write_text("\n\n".join(text.split("\n\n")[:50]) + "\n", encoding="utf-8")
    cues = read_srt(tmp_path / "DJI_0001.SRT")
    write_video(tmp_path / "DJI_0001.MP4", 50, Fraction(50))
    start = datetime(2021, 12, 25, 12, 27, 50)  # the SRT's dates are local; UTC+1 here
    write_flight_log(log := tmp_path / "log" / "flight.csv", flight_log_rows(start, 5.0, None))
    frames = _read(tmp_path, flight_logs=(log,)).frames
    assert len(frames) == 50 == len(cues)
    for frame, cue in zip(frames, cues, strict=True):
        raw = frame.raw
        assert (raw.latitude_deg, raw.longitude_deg, raw.relative_altitude_m, raw.absolute_altitude_m) == (
            cue.latitude_deg,
            cue.longitude_deg,
            cue.relative_altitude_m,
            cue.absolute_altitude_m,
        )
        assert raw.gimbal_pitch_deg == pytest.approx(-30.0)
    first_date = datetime(2021, 12, 25, 12, 27, 52, 373000, tzinfo=LOCAL)
    assert frames[0].timestamp == pytest.approx(first_date, abs=timedelta(milliseconds=5))  # median of date - cue start
    assert np.allclose([frame.video_time_s for frame in frames], [cue.start_s for cue in cues])
