"""The tiny capture's files read back, with the project's readers, Pillow, PyAV (and ExifTool where
installed), to the values the ground truth says the device wrote; clocks of video, SRT and log agree."""

from __future__ import annotations

import json
import subprocess
from datetime import datetime, timedelta
from pathlib import Path

import av
import numpy as np
import pytest
from PIL import ExifTags, Image

from pivot_testbed.capture.dji import read_flight_log, read_photo_metadata, read_srt
from pivot_testbed.compat.v1_calibration import read_v1_calibration
from pivot_testbed.geometry import enu_from_geodetic
from pivot_testbed.synth.capture import CaptureResult
from pivot_testbed.synth.ground_truth import GroundTruth, GroundTruthTrajectory
from tests.system import require_executable

EPOCH = datetime(1970, 1, 1)
ATTITUDE = ("gimbal_yaw_deg", "gimbal_pitch_deg", "gimbal_roll_deg", "flight_yaw_deg", "flight_pitch_deg",
            "flight_roll_deg")  # fmt: skip


def _videos(truth: GroundTruth) -> list[GroundTruthTrajectory]:
    return [t for t in truth.trajectories if t.video is not None]


def _photos(truth: GroundTruth) -> list[GroundTruthTrajectory]:
    return [t for t in truth.trajectories if t.video is None]


def _angle_difference(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return (np.asarray(a) - np.asarray(b) + 180.0) % 360.0 - 180.0


def test_layout(tiny_capture: CaptureResult, tiny_truth: GroundTruth) -> None:
    out = tiny_capture.out_dir
    names = {p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file()}
    expected = {"trajectories_metadata.json", "ground_truth.json", *tiny_truth.document.cameras}
    for trajectory in tiny_truth.trajectories:
        if trajectory.video is not None:
            expected |= {trajectory.video["file"], trajectory.video["srt"], trajectory.video["flight_log"]}
        else:
            expected |= {frame.file for frame in trajectory.frames}
    assert names == expected
    assert all(len(list(out.glob(f"{t.name}/*"))) for t in tiny_truth.trajectories)
    assert [p.name for p in out.parent.iterdir()] == [out.name]  # no staging folder left beside it
    logs = sorted((out / "flight_logs").iterdir())
    assert len(logs) == len(_videos(tiny_truth))
    assert all(p.name.startswith("DJIFlightRecord_2026-06-15_[") and p.suffix == ".csv" for p in logs)
    for trajectory in tiny_truth.trajectories:
        for frame in trajectory.frames:
            stem = Path(frame.file).name
            assert stem.startswith("DJI_") and stem.endswith(("_D.JPG", "_D.MP4")), stem
    assert tiny_capture.frame_count == sum(len(t.frames) for t in tiny_truth.trajectories) == 60


def test_metadata_and_calibrations(tiny_dir: Path, tiny_truth: GroundTruth) -> None:
    metadata = json.loads((tiny_dir / "trajectories_metadata.json").read_text())
    assert list(metadata) == [t.name for t in tiny_truth.trajectories]
    for trajectory in tiny_truth.trajectories:
        entry = metadata[trajectory.name]
        assert entry == trajectory.metadata
        assert entry["capture_device"] == "dji_drone_mini_4_pro"
        assert tuple(entry["res"]) == (320, 240 if entry["aspect_ratio"] == "4:3" else 180)
        calibrated = read_v1_calibration(tiny_dir / trajectory.camera)
        assert calibrated.model == trajectory.calibrated_intrinsics.model
        np.testing.assert_allclose(calibrated.params, trajectory.calibrated_intrinsics.params, rtol=0, atol=1e-12)
        assert calibrated.params != trajectory.true_intrinsics.params
        assert 0.2 < calibrated.rms_px < 0.7  # v1's 4-6 px at 3840 wide, at 320 wide
    cameras = set(tiny_truth.document.cameras)
    assert cameras == {"video_camera_16_9_calibration.json", "video_camera_16_9_WFOV_calibration.json",
                       "images_camera_16_9_calibration.json"}  # fmt: skip


def test_photos_carry_the_measured_values(tiny_dir: Path, tiny_truth: GroundTruth) -> None:
    for trajectory in _photos(tiny_truth):
        for frame in trajectory.frames:
            m = frame.measured
            meta = read_photo_metadata(tiny_dir / frame.file)
            assert meta.position_source == "xmp"
            assert meta.latitude_deg == pytest.approx(m["latitude_deg"], abs=1e-9)
            assert meta.longitude_deg == pytest.approx(m["longitude_deg"], abs=1e-9)
            assert meta.absolute_altitude_m == pytest.approx(m["absolute_altitude_m"], abs=0.006)
            assert meta.gps_altitude_m == pytest.approx(m["absolute_altitude_m"], abs=0.001)
            assert meta.relative_altitude_m == pytest.approx(m["relative_altitude_m"], abs=0.006)
            for name in ATTITUDE:
                assert getattr(meta, name) == pytest.approx(m[name], abs=0.006), name
            assert meta.timestamp == frame.timestamp_local
            assert (meta.width, meta.height) == tuple(trajectory.metadata["res"])
            assert meta.make == "DJI" and meta.focal_length_35mm_mm is not None
            # EXIF GPS as Pillow reads it, independently of the project's reader
            with Image.open(tiny_dir / frame.file) as image:
                gps = image.getexif().get_ifd(ExifTags.IFD.GPSInfo)
            dms = gps[ExifTags.GPS.GPSLatitude]
            latitude = float(dms[0]) + float(dms[1]) / 60 + float(dms[2]) / 3600
            assert latitude * (1 if gps[ExifTags.GPS.GPSLatitudeRef] == "N" else -1) == pytest.approx(
                m["latitude_deg"], abs=1e-9
            )


def test_exiftool_reads_the_photos(tiny_dir: Path, tiny_truth: GroundTruth) -> None:
    require_executable("exiftool", "libimage-exiftool-perl")
    frame = _photos(tiny_truth)[0].frames[0]
    result = subprocess.run(
        ["exiftool", "-json", "-n", "-GPSLatitude", "-GPSLongitude", "-XMP-drone-dji:all", str(tiny_dir / frame.file)],
        check=True, capture_output=True, text=True,
    )  # fmt: skip
    tags = json.loads(result.stdout)[0]
    assert tags["GPSLatitude"] == pytest.approx(frame.measured["latitude_deg"], abs=1e-8)
    # ExifTool passes the XMP text through as written: a signed decimal, as a DJI camera writes it.
    assert float(tags["GimbalYawDegree"]) == pytest.approx(frame.measured["gimbal_yaw_deg"], abs=0.006)


def test_videos_and_srt_agree_frame_by_frame(tiny_dir: Path, tiny_truth: GroundTruth) -> None:
    offset = timedelta(minutes=tiny_truth.document.clock.utc_offset_minutes)
    for trajectory in _videos(tiny_truth):
        video = trajectory.video
        assert video is not None
        with av.open(str(tiny_dir / video["file"])) as container:
            stream = container.streams.video[0]
            assert (stream.codec_context.name, stream.width, stream.height) == ("h264", *trajectory.metadata["res"])
            first = datetime.fromisoformat(video["start_local"])
            assert container.metadata["creation_time"] == f"{first - offset:%Y-%m-%dT%H:%M:%S.%f}Z"
            times = [float(frame.time) for frame in container.decode(video=0)]
        cues = read_srt(tiny_dir / video["srt"])
        assert len(times) == len(cues) == len(trajectory.frames) == video["frame_count"]
        for frame, time_s, cue in zip(trajectory.frames, times, cues, strict=True):
            assert time_s == pytest.approx(frame.time_s, abs=1e-6)
            assert cue.start_s == pytest.approx(frame.time_s, abs=5e-4)
            assert cue.frame_count == frame.frame_index + 1
            assert cue.timestamp == frame.timestamp_local == first + timedelta(seconds=frame.time_s)
            assert cue.latitude_deg == pytest.approx(frame.measured["latitude_deg"], abs=5e-7)
            assert cue.longitude_deg == pytest.approx(frame.measured["longitude_deg"], abs=5e-7)
            assert cue.relative_altitude_m == pytest.approx(frame.measured["relative_altitude_m"], abs=5e-4)
            assert cue.absolute_altitude_m == pytest.approx(frame.measured["absolute_altitude_m"], abs=5e-4)
            assert cue.gimbal_yaw_deg is None  # consumer SRTs carry no attitude


def test_flight_log_covers_each_video_on_the_same_clock(tiny_dir: Path, tiny_truth: GroundTruth) -> None:
    for trajectory in _videos(tiny_truth):
        video = trajectory.video
        assert video is not None
        log = read_flight_log(tiny_dir / video["flight_log"])
        cues = read_srt(tiny_dir / video["srt"])
        srt_epoch = np.array([(cue.timestamp - EPOCH).total_seconds() for cue in cues])
        times = log.samples.time_s
        assert np.allclose(np.diff(times), 0.1, atol=1e-3)  # 10 Hz
        assert times[0] <= srt_epoch[0] - 4.9 and times[-1] >= srt_epoch[-1] + 1.0 / video["fps"] + 4.9
        ((start, end),) = log.recording_segments()
        assert start == pytest.approx(srt_epoch[0], abs=1e-6)
        assert srt_epoch[-1] <= end < srt_epoch[-1] + 1.0 / video["fps"]
        at_frames = log.interpolate(srt_epoch)
        for name in ATTITUDE:
            expected = [frame.measured[name] for frame in trajectory.frames]
            assert np.abs(_angle_difference(getattr(at_frames, name), expected)).max() <= 0.051, name
        np.testing.assert_allclose(at_frames.latitude_deg, [c.latitude_deg for c in cues], atol=1e-6)
        np.testing.assert_allclose(at_frames.height_m, [c.relative_altitude_m for c in cues], atol=0.051)
        # the aircraft body is not the camera: its yaw is off the gimbal's by the flight's body offset
        body_minus_gimbal = _angle_difference(at_frames.flight_yaw_deg, at_frames.gimbal_yaw_deg)
        assert np.mean(body_minus_gimbal) == pytest.approx(trajectory.biases["body_yaw_offset_deg"], abs=0.5)


def test_measured_values_are_truth_plus_the_recorded_noise(tiny_truth: GroundTruth) -> None:
    origin = tiny_truth.origin
    for trajectory in tiny_truth.trajectories:
        biases = trajectory.biases
        gimbal_yaw_error = []
        for frame in trajectory.frames:
            m = frame.measured
            enu = enu_from_geodetic(m["latitude_deg"], m["longitude_deg"], m["absolute_altitude_m"], origin)[0]
            np.testing.assert_allclose(enu - frame.position_enu_m, m["position_error_enu_m"], atol=1e-6)
            truth_relative = frame.position_enu_m[2] - trajectory.take_off_enu_m[2]
            assert m["relative_altitude_m"] - truth_relative == pytest.approx(biases["baro_offset_m"], abs=0.3)
            gimbal_yaw_error.append(_angle_difference(m["gimbal_yaw_deg"], frame.gimbal_yaw_deg))
        assert np.mean(gimbal_yaw_error) == pytest.approx(biases["yaw_bias_deg"], abs=0.35)
        errors = np.array([f.measured["position_error_enu_m"] for f in trajectory.frames])
        assert 0.0 < np.abs(errors[:, :2]).max() < 6.0 * tiny_truth.noise.gps_horizontal_total_sigma_m


def test_ground_truth_lookup(tiny_truth: GroundTruth) -> None:
    video = _videos(tiny_truth)[0]
    assert video.video is not None
    frame = tiny_truth.frame(video.video["file"], 3)
    assert frame.trajectory == video.name and frame.index == 3 and frame.time_s == pytest.approx(3.0)
    photo = _photos(tiny_truth)[0].frames[2]
    assert tiny_truth.frame(photo.file) is photo
    with pytest.raises(KeyError, match="no ground-truth frame"):
        tiny_truth.frame(video.video["file"], 999)
    rotation = frame.world_from_cam[:3, :3]
    np.testing.assert_allclose(rotation.T @ rotation, np.eye(3), atol=1e-12)
