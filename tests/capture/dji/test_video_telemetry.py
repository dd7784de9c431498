"""match_video_telemetry on hand-made tracks: interpolation, coverage, per-frame fallback, clocks."""

from __future__ import annotations

from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import pytest

from pivot_testbed.capture import AdapterOptions
from pivot_testbed.capture.dji import TelemetryError
from pivot_testbed.capture.dji.video_telemetry import FIELDS, TelemetryTrack, match_video_telemetry
from pivot_testbed.capture.video import VideoInfo
from pivot_testbed.scene.enums import YawSource

T0 = datetime(2026, 12, 13, 9, 15, 0, tzinfo=UTC)


def video(times: list[float], fps: float, creation_time: datetime | None = None) -> VideoInfo:
    return VideoInfo(Path("DJI_0001.MP4"), np.array(times), fps, 64, 48, creation_time)


def track(
    starts: list[float], duration: float, first_utc: datetime | None = T0, source: str = "srt", **values: list[float]
) -> TelemetryTrack:
    n = len(starts)
    full = {field: np.array(values.get(field, [np.nan] * n), dtype=np.float64) for field in FIELDS}
    begin = np.array(starts)
    return TelemetryTrack(
        source,
        Path("DJI_0001.SRT"),
        "cues",
        begin,
        begin + duration,
        full,
        None if first_utc is None else first_utc.timestamp(),
    )


COMPLETE = dict(
    latitude_deg=[46.0, 46.001, 46.002],
    longitude_deg=[7.0, 7.0, 7.0],
    gimbal_yaw_deg=[170.0, -170.0, -160.0],
    gimbal_pitch_deg=[-30.0, -40.0, -50.0],
    gimbal_roll_deg=[0.0, 0.0, 0.0],
)


def test_positions_are_linear_and_angles_interpolate_on_the_circle() -> None:
    result = match_video_telemetry(
        video([0.0, 0.5, 1.0, 2.4], 2.0), None, track([0.0, 1.0, 2.0], 1.0, **COMPLETE), (), AdapterOptions()
    )
    raw = result.readings
    assert [r.latitude_deg for r in raw] == pytest.approx([46.0, 46.0005, 46.001, 46.002])  # the last span holds
    assert [r.gimbal_yaw_deg for r in raw] == pytest.approx([170.0, -180.0, -170.0, -160.0])  # through +-180
    assert [r.gimbal_pitch_deg for r in raw] == pytest.approx([-30.0, -35.0, -40.0, -50.0])
    assert raw[0].absolute_altitude_m is None and raw[0].flight_yaw_deg is None
    assert {(r.position_source, r.attitude_source) for r in raw} == {("srt", "srt:gimbal")}
    assert result.first_frame_utc == T0 and result.flight_log is None


def test_half_millisecond_rounding_of_cue_times_assigns_frames_to_their_cue() -> None:
    # frames at 1001/30000 s steps, cues rounded to whole ms (0, 33, 67): frame 2 at 66.73 ms is cue 3's frame
    times = [0.0, 1001 / 30000, 2002 / 30000]
    result = match_video_telemetry(
        video(times, 30000 / 1001), None, track([0.0, 0.033, 0.067], 0.0334, **COMPLETE), (), AdapterOptions()
    )
    assert result.readings[2].latitude_deg == pytest.approx(46.002)


def test_frames_before_the_first_cue_within_one_cue_are_covered() -> None:
    # the Mavic Pro's SRT starts at 1 s: the first second takes the first cue
    result = match_video_telemetry(
        video([0.0, 1.0, 2.0, 3.0], 1.0), None, track([1.0, 2.0, 3.0], 1.0, **COMPLETE), (), AdapterOptions()
    )
    assert result.readings[0].latitude_deg == pytest.approx(46.0)
    with pytest.raises(TelemetryError, match=r"1 frames \(1\.000 s, first frame 0 at 0\.000 s\) lie outside"):
        match_video_telemetry(
            video([0.0, 1.0, 2.0, 3.0], 1.0), None, track([2.0, 3.0, 4.0], 1.0, **COMPLETE), (), AdapterOptions()
        )


def test_a_gap_between_cues_is_not_covered() -> None:
    with pytest.raises(TelemetryError, match=r"DJI_0001\.SRT: coverage: 3 cues for the 3 frames of DJI_0001\.MP4"):
        match_video_telemetry(
            video([0.0, 1.5, 2.0], 1.0), None, track([0.0, 1.0, 2.0], 0.5, **COMPLETE), (), AdapterOptions()
        )


def test_the_embedded_track_is_preferred_and_the_srt_fills_its_gaps_frame_by_frame() -> None:
    embedded = track(
        [0.0, 1.0, 2.0],
        1.0,
        None,
        "embedded",
        latitude_deg=[50.0, np.nan, 50.002],
        longitude_deg=[8.0, np.nan, 8.0],
        gimbal_yaw_deg=[1.0, 2.0, 3.0],
        gimbal_pitch_deg=[-90.0, -90.0, -90.0],
        gimbal_roll_deg=[0.0, 0.0, 0.0],
    )
    result = match_video_telemetry(
        video([0.0, 1.0, 2.0], 1.0), embedded, track([0.0, 1.0, 2.0], 1.0, **COMPLETE), (), AdapterOptions()
    )
    raw = result.readings
    assert [r.position_source for r in raw] == ["embedded", "srt", "embedded"]
    assert [r.latitude_deg for r in raw] == pytest.approx([50.0, 46.001, 50.002])
    assert [r.attitude_source for r in raw] == ["embedded:gimbal"] * 3


def test_missing_attitude_for_the_yaw_source_names_the_sources_tried() -> None:
    srt = track([0.0, 1.0, 2.0], 1.0, **COMPLETE)
    with pytest.raises(
        TelemetryError,
        match=r"DJI_0001\.MP4: flight: 3 of 3 frames have no aircraft attitude .*"
        r"sources: DJI_0001\.SRT \(srt\), no flight log",
    ):
        match_video_telemetry(video([0.0, 1.0, 2.0], 1.0), None, srt, (), AdapterOptions(yaw_source=YawSource.FLIGHT))


def test_creation_time_may_be_the_start_or_the_end_but_not_elsewhere() -> None:
    srt = track([0.0, 1.0, 2.0], 1.0, **COMPLETE)
    frames = [0.0, 1.0, 2.0]
    for created in (T0, datetime(2026, 12, 13, 9, 15, 3, tzinfo=UTC)):  # the start, the end (3 s video)
        match_video_telemetry(video(frames, 1.0, created), None, srt, (), AdapterOptions())
    late = datetime(2026, 12, 13, 9, 15, 13, tzinfo=UTC)
    with pytest.raises(
        TelemetryError,
        match=r"DJI_0001\.MP4: clock: .*the clocks disagree by 10\.000 s, more than "
        r"max_clock_offset_s = 2\.0$",
    ):
        match_video_telemetry(video(frames, 1.0, late), None, srt, (), AdapterOptions())
    an_hour_off = datetime(2026, 12, 13, 10, 15, 0, tzinfo=UTC)
    with pytest.raises(TelemetryError, match=r"disagree by 3597\.000 s.*whole hours: check utc_offset_hours"):
        match_video_telemetry(video(frames, 1.0, an_hour_off), None, srt, (), AdapterOptions())


def test_without_srt_dates_creation_time_marks_the_end_of_an_srt_video() -> None:
    srt = track([0.0, 1.0, 2.0], 1.0, None, **COMPLETE)
    end = datetime(2026, 12, 13, 9, 15, 3, tzinfo=UTC)
    assert (
        match_video_telemetry(video([0.0, 1.0, 2.0], 1.0, end), None, srt, (), AdapterOptions()).first_frame_utc == T0
    )
    embedded = track([0.0, 1.0, 2.0], 1.0, None, "embedded", **COMPLETE)
    result = match_video_telemetry(video([0.0, 1.0, 2.0], 1.0, T0), embedded, None, (), AdapterOptions())
    assert result.first_frame_utc == T0  # no SRT: creation_time is the start
    assert (
        match_video_telemetry(video([0.0, 1.0, 2.0], 1.0), embedded, None, (), AdapterOptions()).first_frame_utc is None
    )
