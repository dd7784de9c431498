"""A fallback from one source of readings to another is said once (issue 21), and still recorded per frame.

A video whose SRT is missing takes its positions from the flight log; a consumer SRT without attitude
takes it from the log too; a photo without the drone-dji position tags takes EXIF GPS. Each is one part
of a single warning line of the frames stage, naming the trajectory and the file, and each frame keeps
its `position_source` / `attitude_source`.
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import TYPE_CHECKING

import pytest

from pivot_testbed.capture.adapter import AdapterOptions, Fallback, adapter_for, describe_fallbacks
from pivot_testbed.process.config import ProcessConfig
from pivot_testbed.process.frames_stage import run_frames_stage
from pivot_testbed.process.raw_capture import read_raw_capture

from ..process.real_capture import TRAJECTORY, brighton_capture

if TYPE_CHECKING:
    from pivot_testbed.synth.capture import CaptureResult

HEADLINE = "readings from a fallback source (recorded per frame as position_source / attitude_source)"


@pytest.fixture
def tiny_copy(tiny_capture: CaptureResult, tmp_path: Path) -> Path:
    return Path(shutil.copytree(tiny_capture.out_dir, tmp_path / "raw"))


def _read(raw_dir: Path, name: str) -> tuple[list[Fallback], list[str | None]]:
    raw = read_raw_capture(raw_dir, {})
    trajectory = next(t for t in raw.trajectories if t.name == name)
    options = AdapterOptions(flight_logs=raw.flight_logs)
    files = adapter_for(trajectory.metadata.capture_device).read_trajectory(
        trajectory.folder, trajectory.name, trajectory.metadata, options
    )
    return files.fallbacks, [f.raw.position_source for f in files.frames]


def test_missing_srt_positions_from_the_flight_log_are_said(tiny_copy: Path) -> None:
    for srt in (tiny_copy / "orbit_inward_mid").glob("*.SRT"):
        srt.unlink()
    fallbacks, sources = _read(tiny_copy, "orbit_inward_mid")
    position = [f for f in fallbacks if f.readings == "position"]
    assert len(position) == 1 and position[0].source == "the flight log"
    assert position[0].reason == "no SRT beside the video" and position[0].frames == len(sources)
    assert set(sources) == {"flight_log"}  # and recorded per frame, as before


def test_frames_stage_says_every_fallback_in_one_line(tiny_copy: Path, tmp_path: Path) -> None:
    for srt in (tiny_copy / "orbit_inward_mid").glob("*.SRT"):
        srt.unlink()
    config = ProcessConfig(takeoff_height_m=0.0)  # the flight log has relative heights only
    scene, warnings = run_frames_stage(read_raw_capture(tiny_copy, {}), tmp_path / "scene", "s", config)
    said = [w for w in warnings if w.startswith(HEADLINE)]
    assert len(said) == 1, warnings
    assert "position from the flight log (no SRT beside the video) for" in said[0]
    assert "of 1 file(s): orbit_inward_mid/DJI_20260615100005_0001_D.MP4" in said[0]
    assert "gimbal attitude from the flight log (the SRT has none)" in said[0]
    frames = scene.trajectory("orbit_inward_mid").frames
    assert {f.raw.position_source for f in frames if f.raw} == {"flight_log"}


def test_consumer_srt_attitude_from_the_flight_log_is_said(tiny_copy: Path) -> None:
    fallbacks, sources = _read(tiny_copy, "orbit_inward_high")
    assert [(f.readings, f.source, f.reason) for f in fallbacks] == [
        ("gimbal attitude", "the flight log", "the SRT has none")
    ]
    assert set(sources) == {"srt"}


def test_synthetic_photos_with_xmp_positions_have_no_fallback(tiny_copy: Path) -> None:
    fallbacks, sources = _read(tiny_copy, "scattered_mid")
    assert fallbacks == [] and set(sources) == {"xmp"}


def test_photos_without_xmp_position_take_exif_gps_said(fixtures_dir: Path, tmp_path: Path) -> None:
    raw_dir = brighton_capture(fixtures_dir, tmp_path / "raw")
    _, warnings = run_frames_stage(read_raw_capture(raw_dir, {}), tmp_path / "scene", "s", ProcessConfig())
    said = [w for w in warnings if w.startswith(HEADLINE)]
    assert len(said) == 1
    assert (
        "position from EXIF GPS (no drone-dji GpsLatitude / GpsLongitude in the XMP) for 18 frame(s) of 18 file(s): "
        f"{TRAJECTORY}/DJI_0018.JPG, {TRAJECTORY}/DJI_0019.JPG, {TRAJECTORY}/DJI_0020.JPG ..." in said[0]
    )
    assert "absolute altitude" not in said[0]


def test_photo_without_xmp_altitude_takes_exif_altitude_said(fixtures_dir: Path, tmp_path: Path) -> None:
    raw_dir = brighton_capture(fixtures_dir, tmp_path / "raw")
    photo = raw_dir / TRAJECTORY / "DJI_0023.JPG"
    photo.write_bytes(photo.read_bytes().replace(b"drone-dji:AbsoluteAltitude=", b"drone-dji:AbsoluteAltitudX="))
    fallbacks, _ = _read(raw_dir, TRAJECTORY)
    altitude = [f for f in fallbacks if f.readings == "absolute altitude"]
    assert [(f.source, f.file.name) for f in altitude] == [("EXIF GPSAltitude", "DJI_0023.JPG")]


@pytest.mark.parametrize(
    ("fallbacks", "expected"),
    [
        ([], None),
        (
            [("a", Fallback("position", "the flight log", "no SRT beside the video", Path("x/V1.MP4"), 10))],
            f"{HEADLINE}: position from the flight log (no SRT beside the video) for 10 frame(s) of 1 file(s): "
            "a/V1.MP4",
        ),
        (
            [
                (t, Fallback("position", "EXIF GPS", "no tags", Path(f"{name}.JPG"), 1))
                for t, name in (("a", "P1"), ("a", "P2"), ("b", "P3"), ("b", "P4"))
            ],
            f"{HEADLINE}: position from EXIF GPS (no tags) for 4 frame(s) of 4 file(s): "
            "a/P1.JPG, a/P2.JPG, b/P3.JPG ...",
        ),
    ],
    ids=["none", "one", "grouped"],
)
def test_describe_fallbacks(fallbacks: list[tuple[str, Fallback]], expected: str | None) -> None:
    assert describe_fallbacks(fallbacks) == expected
