"""capture.video on synthesized H.264 videos: exact frame times, decoding, motion sampling, blur, the cap."""

from __future__ import annotations

from datetime import UTC, datetime
from fractions import Fraction
from pathlib import Path

import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pivot_testbed.capture import CapturedFrame
from pivot_testbed.capture.video import (
    cap_evenly,
    decode_frames,
    frame_sharpness,
    laplacian_variance,
    probe_video,
    reject_blurry,
    sample_by_motion,
    select_video_frames,
)
from pivot_testbed.geometry.dji import enu_from_cam_rotation
from pivot_testbed.scene.model import RawReadings

from .builders import write_video

NTSC = Fraction(30000, 1001)


def test_probe_gives_exact_pts_count_size_and_creation_time(tmp_path: Path) -> None:
    created = datetime(2026, 12, 13, 9, 15, 0, tzinfo=UTC)  # MP4 stores whole seconds
    path = write_video(tmp_path / "DJI_0001.MP4", 25, NTSC, creation_time=created)
    info = probe_video(path)
    assert info.frame_count == 25
    assert info.fps == pytest.approx(30000 / 1001, rel=1e-12)
    assert (info.width, info.height) == (64, 48)
    assert info.creation_time == created
    np.testing.assert_array_equal(info.frame_times_s, np.arange(25) * 1001 / 30000)  # exact: ticks of 1/30000 s
    assert info.duration_s == pytest.approx(25 * 1001 / 30000)
    assert not info.frame_times_s.flags.writeable


def test_probe_without_creation_time_and_at_50_fps(tmp_path: Path) -> None:
    info = probe_video(write_video(tmp_path / "v.mp4", 10, Fraction(50)))
    assert info.creation_time is None
    np.testing.assert_allclose(info.frame_times_s, np.arange(10) * 0.02, rtol=0, atol=1e-12)


def test_probe_refuses_a_file_that_is_not_a_video(tmp_path: Path) -> None:
    path = tmp_path / "broken.MP4"
    path.write_bytes(b"not a video at all" * 10)
    with pytest.raises(ValueError, match=r"broken\.MP4: cannot read the video"):
        probe_video(path)


def test_decode_frames_yields_the_asked_frames_in_one_pass(tmp_path: Path) -> None:
    path = write_video(tmp_path / "v.mp4", 20, NTSC)
    got = list(decode_frames(path, [0, 3, 4, 17]))
    assert [index for index, _ in got] == [0, 3, 4, 17]
    for index, rgb in got:
        assert rgb.shape == (48, 64, 3) and rgb.dtype == np.uint8
        assert abs(float(rgb.mean()) - 8 * index) < 2.0  # the grey level the builder wrote into frame `index`
    assert list(decode_frames(path, [])) == []


def test_decode_frames_checks_indices_and_the_end_of_the_video(tmp_path: Path) -> None:
    path = write_video(tmp_path / "v.mp4", 5, NTSC)
    with pytest.raises(ValueError, match="strictly increasing"):
        list(decode_frames(path, [2, 2]))
    with pytest.raises(ValueError, match=r"v\.mp4: frame 7 asked for, but the video decodes to fewer frames"):
        list(decode_frames(path, [1, 7]))


def _dji(yaw: float, pitch: float, roll: float = 0.0) -> np.ndarray:
    return enu_from_cam_rotation(yaw, pitch, roll)[0]


def test_sampling_keeps_the_first_frame_and_measures_from_the_last_kept_one() -> None:
    positions = np.zeros((6, 3))
    positions[:, 0] = [0.0, 0.1, 0.2, 0.31, 0.35, 0.7]  # 0.31 m from frame 0 only after three small steps
    rotations = np.repeat(_dji(0.0, -45.0)[None], 6, axis=0)
    np.testing.assert_array_equal(sample_by_motion(positions, rotations), [0, 3, 5])
    np.testing.assert_array_equal(sample_by_motion(positions, rotations, min_distance_m=1.0), [0])
    assert sample_by_motion(np.zeros((0, 3)), np.zeros((0, 3, 3))).tolist() == []


@pytest.mark.parametrize("pitch_change_deg", [-12.0, 12.0])
def test_a_pure_pitch_of_12_degrees_either_way_triggers_a_keep(pitch_change_deg: float) -> None:
    rotations = np.stack([_dji(30.0, -45.0), _dji(30.0, -45.0 + pitch_change_deg)])
    np.testing.assert_array_equal(sample_by_motion(np.zeros((2, 3)), rotations), [0, 1])


def test_rotation_is_the_geodesic_angle_not_per_axis() -> None:
    # 7 deg of pitch and 7 deg of roll: no Euler angle reaches 10 deg, the rotation between them does (9.9 -> keep
    # at a 9.5 deg threshold, not at 10.5)
    rotations = np.stack([_dji(0.0, -30.0, 0.0), _dji(0.0, -37.0, 7.0)])
    angle = np.degrees((Rotation.from_matrix(rotations[0]).inv() * Rotation.from_matrix(rotations[1])).magnitude())
    assert 9.5 < angle < 10.5
    assert sample_by_motion(np.zeros((2, 3)), rotations, min_rotation_deg=9.5).tolist() == [0, 1]
    assert sample_by_motion(np.zeros((2, 3)), rotations, min_rotation_deg=10.5).tolist() == [0]
    small = np.stack([_dji(0.0, -30.0), _dji(0.0, -39.0)])
    assert sample_by_motion(np.zeros((2, 3)), small).tolist() == [0]


def test_sampling_refuses_mismatched_shapes() -> None:
    with pytest.raises(ValueError, match="expected"):
        sample_by_motion(np.zeros((3, 3)), np.zeros((2, 3, 3)))


def _textured(index: int) -> np.ndarray:
    rng = np.random.default_rng(1234)  # the same texture in every frame
    texture = rng.integers(0, 256, size=(96, 128, 3), dtype=np.uint8)
    return cv2.GaussianBlur(texture, (0, 0), 3.0) if index in (2, 5) else texture


def test_blurry_frames_are_rejected_relative_to_the_median(tmp_path: Path) -> None:
    path = write_video(tmp_path / "v.mp4", 8, NTSC, image=_textured)
    sharpness = frame_sharpness(path, range(8))
    assert sharpness.shape == (8,)
    keep = reject_blurry(sharpness)
    assert np.flatnonzero(~keep).tolist() == [2, 5]
    assert reject_blurry(sharpness, min_ratio_to_median=0.0).all()
    assert laplacian_variance(_textured(0)) > 10 * laplacian_variance(_textured(2))


def test_reject_blurry_checks_its_input() -> None:
    with pytest.raises(ValueError, match="min_ratio_to_median"):
        reject_blurry(np.ones(3), min_ratio_to_median=2.0)
    assert reject_blurry(np.zeros(0)).tolist() == []


def test_the_cap_spreads_the_kept_frames_evenly() -> None:
    kept = np.array([0, 4, 9, 13, 20, 31, 40, 52, 60, 77])
    assert cap_evenly(kept, 4).tolist() == [0, 13, 40, 77]
    assert cap_evenly(kept, 1).tolist() == [0]
    assert cap_evenly(kept, 20).tolist() == kept.tolist()
    with pytest.raises(ValueError, match="max_frames"):
        cap_evenly(kept, 0)


def _captured(video: Path, count: int) -> list[CapturedFrame]:
    return [
        CapturedFrame(source=video, raw=RawReadings(), video_frame_index=i, video_time_s=i / 30) for i in range(count)
    ]


def test_select_video_frames_chains_motion_blur_and_cap_across_videos(tmp_path: Path) -> None:
    first = write_video(tmp_path / "a.mp4", 8, NTSC, image=_textured)  # frames 2 and 5 blurred
    second = write_video(tmp_path / "b.mp4", 8, NTSC, image=_textured)
    frames = _captured(first, 8) + _captured(second, 8)
    poses = np.repeat(np.eye(4)[None], 16, axis=0)
    poses[:, 0, 3] = np.arange(16) * 0.2  # 0.2 m a frame: motion keeps every other frame (0, 2, 4, ...)
    by_motion = select_video_frames(frames, poses)
    np.testing.assert_array_equal(by_motion, np.arange(0, 16, 2))
    relative = select_video_frames(frames, poses, blur_ratio_to_median=0.5)
    np.testing.assert_array_equal(relative, [0, 4, 6, 8, 12, 14])  # a.mp4 frame 2, b.mp4 frame 2 (index 10) out
    sharp = laplacian_variance(_textured(0))
    absolute = select_video_frames(frames, poses, blur_threshold=sharp / 2, max_frames=3)
    np.testing.assert_array_equal(absolute, [0, 6, 14])  # 3 of the 6 sharp ones, evenly spaced
    with pytest.raises(ValueError, match=r"a\.mp4: all 8 frames kept by motion are too blurry"):
        select_video_frames(frames, poses, blur_threshold=sharp * 10)
