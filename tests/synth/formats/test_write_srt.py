"""write_srt: the Mini 4 Pro layout, per-frame timecodes, and a round trip through read_srt."""

from __future__ import annotations

import re
from dataclasses import replace
from datetime import datetime, timedelta
from pathlib import Path

import pytest

from pivot_testbed.capture.dji import read_srt
from pivot_testbed.synth.formats import SrtFrame, write_srt

START = datetime(2026, 12, 13, 10, 15, 0, 33000)
FPS = 30.0


def _frames(n: int) -> list[SrtFrame]:
    return [
        SrtFrame(
            time_s=i / FPS,
            timestamp=START + timedelta(seconds=i / FPS),
            latitude_deg=46.123456 + i * 1e-6,
            longitude_deg=7.123456 - i * 2e-6,
            relative_altitude_m=30.0 + i * 0.02,
            absolute_altitude_m=530.0 + i * 0.02,
            ev=-0.7 if i % 2 else 0.0,
        )
        for i in range(n)
    ]


def test_first_cue_is_byte_for_byte_the_mini4pro_layout(tmp_path: Path) -> None:
    path = tmp_path / "DJI_20261213101500_0001_D.SRT"
    write_srt(path, _frames(2), frame_duration_s=1 / FPS)
    text = path.read_bytes().decode("utf-8")
    assert text == (
        "1\n00:00:00,000 --> 00:00:00,033\n"
        '<font size="28">FrameCnt: 1, DiffTime: 33ms\n'
        "2026-12-13 10:15:00.033\n"
        "[iso: 100] [shutter: 1/1000.0] [fnum: 1.7] [ev: 0] [color_md: default] [focal_len: 24.00] "
        "[latitude: 46.123456] [longitude: 7.123456] [rel_alt: 30.000 abs_alt: 530.000] [ct: 5500] </font>\n"
        "\n"
        "2\n00:00:00,033 --> 00:00:00,066\n"
        '<font size="28">FrameCnt: 2, DiffTime: 33ms\n'
        "2026-12-13 10:15:00.066\n"
        "[iso: 100] [shutter: 1/1000.0] [fnum: 1.7] [ev: -0.7] [color_md: default] [focal_len: 24.00] "
        "[latitude: 46.123457] [longitude: 7.123454] [rel_alt: 30.020 abs_alt: 530.020] [ct: 5500] </font>\n"
    )


def test_field_order_matches_a_real_recent_dji_file(fixtures_dir: Path, tmp_path: Path) -> None:
    real = (fixtures_dir / "real" / "dji_srt" / "Mini5PRO_clip.SRT").read_text()
    path = tmp_path / "clip.SRT"
    write_srt(path, _frames(3), frame_duration_s=1 / FPS)
    ours = path.read_text()

    def layout(text: str) -> list[str]:
        first_cue = text.split("\n\n")[0]
        return re.sub(r"-?\d+(\.\d+)?", "N", first_cue).splitlines()[1:]  # the cue number differs in kind

    real_layout, our_layout = layout(real), layout(ours)
    assert real_layout[0] == our_layout[0]  # N:N:N,N --> N:N:N,N
    assert real_layout[1] == our_layout[1]  # <font size="N">FrameCnt: N, DiffTime: Nms
    assert real_layout[3].replace("dlog_m", "default") == our_layout[3]
    assert "\r" not in ours and ours.endswith("</font>\n") and not ours.endswith("\n\n")


def test_round_trip_through_the_reader(tmp_path: Path) -> None:
    frames = _frames(95)
    path = tmp_path / "clip.SRT"
    write_srt(path, frames, frame_duration_s=1 / FPS)
    cues = read_srt(path)
    assert len(cues) == len(frames)
    for i, (frame, cue) in enumerate(zip(frames, cues, strict=True)):
        assert cue.index == cue.frame_count == i + 1
        assert cue.start_s == round(frame.time_s * 1000) / 1000
        assert cue.end_s == (round(frames[i + 1].time_s * 1000) / 1000 if i + 1 < len(frames) else cue.start_s + 0.033)
        assert cue.diff_time_s == (0.033 if i == 0 else round(cue.start_s - cues[i - 1].start_s, 3))
        assert cue.timestamp == frame.timestamp.replace(microsecond=frame.timestamp.microsecond // 1000 * 1000)
        assert cue.latitude_deg == pytest.approx(frame.latitude_deg, abs=5e-7)
        assert cue.longitude_deg == pytest.approx(frame.longitude_deg, abs=5e-7)
        assert cue.relative_altitude_m == pytest.approx(frame.relative_altitude_m, abs=5e-4)
        assert cue.absolute_altitude_m == pytest.approx(frame.absolute_altitude_m, abs=5e-4)
        assert (cue.iso, cue.fnumber, cue.ev, cue.color_mode) == (100, 1.7, frame.ev, "default")
        assert cue.exposure_time_s == pytest.approx(1 / 1000)
        assert (cue.focal_length_35mm_mm, cue.color_temperature_k) == (24.0, 5500)
    assert cues[-1].start_s == 3.133  # 94 / 30 s, rounded to the millisecond
    assert [round((c.diff_time_s or 0) * 1000) for c in cues[:4]] == [33, 33, 34, 33]  # as real 30 fps


def test_long_videos_and_camera_settings(tmp_path: Path) -> None:
    frame = replace(_frames(1)[0], time_s=3723.5, iso=800, exposure_time_s=1 / 60, fnumber=2.8, ev=1.3,
                    color_mode="dlog_m", focal_length_35mm_mm=70.0, color_temperature_k=4100)  # fmt: skip
    path = tmp_path / "clip.SRT"
    write_srt(path, [frame], frame_duration_s=0.04)
    assert "01:02:03,500 --> 01:02:03,540" in path.read_text()
    (cue,) = read_srt(path)
    assert (cue.start_s, cue.end_s, cue.diff_time_s) == (3723.5, 3723.54, 0.04)
    assert (cue.iso, cue.fnumber, cue.ev, cue.color_mode) == (800, 2.8, 1.3, "dlog_m")
    assert cue.exposure_time_s == pytest.approx(1 / 60, rel=1e-3)
    assert (cue.focal_length_35mm_mm, cue.color_temperature_k) == (70.0, 4100)


def test_invalid_input_is_refused(tmp_path: Path) -> None:
    frames = _frames(3)
    path = tmp_path / "clip.SRT"
    with pytest.raises(ValueError, match="no frames"):
        write_srt(path, [], frame_duration_s=0.033)
    with pytest.raises(ValueError, match="increase"):
        write_srt(path, [frames[1], frames[0]], frame_duration_s=0.033)
    with pytest.raises(ValueError, match="increase"):
        write_srt(path, [frames[0], replace(frames[1], time_s=0.0004)], frame_duration_s=0.033)
    with pytest.raises(ValueError, match="duration"):
        write_srt(path, frames, frame_duration_s=0.0)
    for bad in (dict(exposure_time_s=2.0), dict(latitude_deg=float("nan")), dict(time_s=-1.0),
                dict(longitude_deg=200.0), dict(color_mode="d log")):  # fmt: skip
        with pytest.raises(ValueError):
            replace(frames[0], **bad)
    assert not path.exists()
