"""The generic adapter for real users: a local ENU origin kept as the scene's, accuracies of 0 refused, position-only
rows, attitude accuracies reaching the geo-registration (and position-only frames leaving it)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import piexif
import pytest
from PIL import Image
from scipy.spatial.transform import Rotation

from pivot_testbed.capture import AdapterOptions, adapter_for
from pivot_testbed.geometry.alignment import Similarity
from pivot_testbed.geometry.rotations import geodesic_angle_deg
from pivot_testbed.process.config import ProcessConfig
from pivot_testbed.process.frames_stage import run_frames_stage
from pivot_testbed.process.measured import MIN_ACCURACY_M, measured_poses
from pivot_testbed.process.raw_capture import read_raw_capture
from pivot_testbed.scene.enums import CalibrationSource, IntrinsicsSource, YawSource
from pivot_testbed.scene.model import GeodeticOrigin, RawReadings
from pivot_testbed.sfm.georegister import georegister

from .dji.test_dji_photos import metadata

HEADER = "image,east_m,north_m,up_m,yaw_deg,pitch_deg,roll_deg,horizontal_accuracy_m,yaw_accuracy_deg,tilt_accuracy_deg"
ORIGIN_LINE = "# origin: 46.5, 7.25, 500.0"


def _images(folder: Path, count: int) -> list[str]:
    folder.mkdir(parents=True, exist_ok=True)
    names = [f"IMG_{i:04d}.png" for i in range(count)]
    for i, name in enumerate(names):
        Image.new("RGB", (32, 24), (10 * i, 200, 90)).save(folder / name)
    return names


def _read(folder: Path) -> list[RawReadings]:
    files = adapter_for("generic").read_trajectory(folder, "t", metadata(device="generic"), AdapterOptions())
    return [frame.raw for frame in files.frames]


def test_enu_origin_is_the_scene_origin_and_positions_are_the_csv_own(tmp_path: Path) -> None:
    raw = tmp_path / "raw"
    names = _images(raw / "survey", 3)
    rows = [f"{names[0]},3.0,4.0,30.0,0,-90,0,0.02,1.5,0.8", f"{names[1]},13.0,4.0,30.5,90,-90,0,0.02,,",
            f"{names[2]},23.0,-6.0,31.0,,,,0.03,,"]  # fmt: skip
    (raw / "survey" / "poses.csv").write_text("\n".join([ORIGIN_LINE, HEADER, *rows]) + "\n")
    entry = {"mandatory_level": "core", "motion_type": "scattered", "altitude_band": "low", "path_closed": False,
             "camera_direction": "nadir", "lens_type": "standard_fov", "res": [32, 24], "aspect_ratio": "4:3",
             "capture_mode": "photos"}  # fmt: skip
    (raw / "trajectories_metadata.json").write_text(json.dumps({"survey": entry}))  # device left out: poses.csv
    calibration = {"camera_type": "PINHOLE", "w": 64, "h": 48, "fx": 40.0, "fy": 40.0, "cx": 31.5, "cy": 23.5}
    (raw / "images_camera_4_3_calibration.json").write_text(json.dumps(calibration))

    scene, _ = run_frames_stage(read_raw_capture(raw), tmp_path / "scene", "s", ProcessConfig())
    assert scene.origin == GeodeticOrigin(latitude_deg=46.5, longitude_deg=7.25, height_m=500.0)
    (trajectory,) = scene.trajectories
    assert trajectory.metadata.capture_device == "generic"
    assert trajectory.camera is not None and trajectory.camera.calibration_source is CalibrationSource.FILE
    assert trajectory.camera.calibration_size == (64, 48)  # the 64x48 file, rescaled to the 32x24 images
    assert trajectory.intrinsics[IntrinsicsSource.CALIBRATED].params == [20.0, 20.0, 16.0, 12.0]
    readings = [frame.raw for frame in trajectory.frames]
    assert all(r is not None for r in readings)
    poses = measured_poses(
        [r for r in readings if r is not None], ["a", "b", "c"], scene.origin, YawSource.GIMBAL, 1.5, 3.0
    )
    positions = np.array([pose.position_m for pose in poses])
    assert positions == pytest.approx(np.array([[3.0, 4.0, 30.0], [13.0, 4.0, 30.5], [23.0, -6.0, 31.0]]), abs=1e-6)
    assert [pose.rotation_unknown for pose in poses] == [None, None, True]
    first, second, third = readings
    assert first is not None and (first.yaw_accuracy_deg, first.tilt_accuracy_deg) == (1.5, 0.8)
    assert second is not None and second.yaw_accuracy_deg is None and second.attitude_source == "csv:gimbal"
    assert third is not None and third.attitude_source is None and third.gimbal_yaw_deg is None
    assert poses[0].position_covariance_m2 is not None and poses[0].position_covariance_m2[0][0] == pytest.approx(4e-4)


def test_a_csv_without_attitude_columns_is_all_position_only(tmp_path: Path) -> None:
    names = _images(tmp_path, 2)
    rows = [f"{name},46.5,7.25,{500 + i}" for i, name in enumerate(names)]
    (tmp_path / "poses.csv").write_text("\n".join(["image,latitude_deg,longitude_deg,height_m", *rows]) + "\n")
    assert [r.attitude_source for r in _read(tmp_path)] == [None, None]


@pytest.mark.parametrize(
    ("row", "message"),
    [
        ("0,0,30,0,-90,0,0,,", r"poses\.csv:3: column 'horizontal_accuracy_m': an accuracy must be > 0 .* got 0\.0"),
        ("0,0,30,0,-90,0,0.1,0,", r"poses\.csv:3: column 'yaw_accuracy_deg': an accuracy must be > 0"),
        ("0,0,30,0,-90,0,0.1,,-1", r"poses\.csv:3: column 'tilt_accuracy_deg': an accuracy must be > 0"),
        ("0,0,30,0,,0,0.1,,", r"poses\.csv:3: column 'pitch_deg': empty, but \['yaw_deg', 'roll_deg'\] are not"),
    ],
)
def test_bad_rows_name_the_line_and_column(tmp_path: Path, row: str, message: str) -> None:
    (name,) = _images(tmp_path, 1)
    (tmp_path / "poses.csv").write_text(f"{ORIGIN_LINE}\n{HEADER}\n{name},{row}\n")
    with pytest.raises(ValueError, match=message):
        _read(tmp_path)


def test_a_stated_zero_accuracy_is_floored_not_replaced_by_the_default() -> None:
    reading = RawReadings(latitude_deg=46.5, longitude_deg=7.25, absolute_altitude_m=500.0, gimbal_yaw_deg=0.0,
                          gimbal_pitch_deg=-90.0, gimbal_roll_deg=0.0, horizontal_accuracy_m=0.0,
                          vertical_accuracy_m=0.0, attitude_source="xmp:gimbal")  # fmt: skip
    origin = GeodeticOrigin(latitude_deg=46.5, longitude_deg=7.25, height_m=500.0)
    (pose,) = measured_poses([reading], ["a"], origin, YawSource.GIMBAL, 1.5, 3.0)
    assert pose.position_covariance_m2 is not None
    assert np.diag(pose.position_covariance_m2) == pytest.approx([MIN_ACCURACY_M**2] * 3)


# --- the geo-registration's attitude terms ------------------------------------------------------------------

TRUTH = Similarity(Rotation.from_euler("z", 30.0, degrees=True).as_matrix(), np.array([5.0, -3.0, 2.0]), 1.2)


def _survey(seed: int, frames: int = 40) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A nadir grid: model centres and rotations, measured centres (5 cm noise) and exact measured rotations."""
    rng = np.random.default_rng(seed)
    x = np.stack([rng.uniform(-30, 30, frames), rng.uniform(-30, 30, frames), 40 + rng.uniform(-1, 1, frames)], 1)
    q = Rotation.from_euler("xz", np.stack([np.full(frames, 180.0), rng.uniform(0, 360, frames)], 1), degrees=True)
    y = TRUTH.apply_points(x) + 0.05 * rng.standard_normal((frames, 3))
    return x, q.as_matrix(), y, TRUTH.rotation @ q.as_matrix()


def _georegister(x, q, y, m, **kwargs):  # type: ignore[no-untyped-def]
    covariances = np.broadcast_to(np.eye(3) * 0.05**2, (len(x), 3, 3))
    return georegister(x, y, covariances, ["survey"] * len(x), np.arange(len(x), dtype=float), q, m, **kwargs)


def test_stated_attitude_accuracies_keep_noisy_attitudes_as_measurements() -> None:
    """A survey camera whose attitudes are good to 2 degrees: at the DJI default of 0.5 most are outliers."""
    x, q, y, m = _survey(1)
    noise = Rotation.from_rotvec(np.radians(2.0) * np.random.default_rng(2).standard_normal((len(x), 3)))
    noisy = noise.as_matrix() @ m
    default = _georegister(x, q, y, noisy)
    stated = _georegister(x, q, y, noisy, attitude_sigmas_deg=np.full((len(x), 2), 2.0))
    assert default.attitude_inliers.sum() < 0.8 * len(x)
    assert stated.attitude_inliers.all()
    assert geodesic_angle_deg(stated.transform.rotation, TRUTH.rotation) < 0.5


def test_position_only_frames_enter_by_their_position_alone() -> None:
    x, q, y, m = _survey(3)
    wrong = m.copy()
    wrong[:20] = np.eye(3)  # placeholders, as position-only frames carry: far from any truth
    known = np.arange(len(x)) >= 20
    result = _georegister(x, q, y, wrong, attitude_known=known)
    assert np.array_equal(result.attitude_inliers, known)
    assert result.position_inliers.all()
    assert geodesic_angle_deg(result.transform.rotation, TRUTH.rotation) < 0.05
    alone = _georegister(x, q, y, wrong, attitude_known=np.zeros(len(x), dtype=bool))
    positions_only = _georegister(x, q, y, None)
    assert not alone.attitude_inliers.any()
    assert np.allclose(alone.transform.matrix, positions_only.transform.matrix, atol=1e-9)


def test_attitude_inputs_are_checked() -> None:
    x, q, y, m = _survey(4, frames=5)
    with pytest.raises(ValueError, match="attitude_known must be"):
        _georegister(x, q, y, m, attitude_known=np.ones(4, dtype=bool))
    with pytest.raises(ValueError, match="attitude_sigmas_deg must be > 0"):
        _georegister(x, q, y, m, attitude_sigmas_deg=np.zeros((5, 2)))


def test_a_generic_camera_without_calibration_file_uses_its_exif(tmp_path: Path) -> None:
    """A non-DJI drone's JPEG (piexif-written EXIF: make, model, 35 mm focal length) needs no calibration file."""
    raw = tmp_path / "raw"
    (raw / "anafi").mkdir(parents=True)
    zeroth = {piexif.ImageIFD.Make: b"Parrot", piexif.ImageIFD.Model: b"ANAFI"}
    lens = {piexif.ExifIFD.FocalLength: (4000, 1000), piexif.ExifIFD.FocalLengthIn35mmFilm: 23}
    exif = piexif.dump({"0th": zeroth, "Exif": lens})
    for i in range(2):
        Image.new("RGB", (60, 45), (10 * i, 100, 90)).save(raw / "anafi" / f"P{i}.JPG", exif=exif)
    rows = [f"P{i}.JPG,46.5,7.25,{500 + i}" for i in range(2)]
    (raw / "anafi" / "poses.csv").write_text("\n".join(["image,latitude_deg,longitude_deg,height_m", *rows]) + "\n")
    entry = {"mandatory_level": "core", "motion_type": "scattered", "altitude_band": "low", "path_closed": False,
             "camera_direction": "nadir", "lens_type": "standard_fov", "res": [60, 45], "aspect_ratio": "4:3",
             "capture_mode": "photos", "capture_device": "generic"}  # fmt: skip
    (raw / "trajectories_metadata.json").write_text(json.dumps({"anafi": entry}))
    scene, _ = run_frames_stage(read_raw_capture(raw), tmp_path / "scene", "s", ProcessConfig())
    (trajectory,) = scene.trajectories
    assert trajectory.camera is not None and (trajectory.camera.make, trajectory.camera.model) == ("Parrot", "ANAFI")
    assert trajectory.camera.calibration_source is CalibrationSource.EXIF_FOCAL_LENGTH_35MM
    intrinsics = trajectory.intrinsics[IntrinsicsSource.CALIBRATED]
    assert intrinsics.params == pytest.approx([23 / math.hypot(36, 24) * 75.0, 30.0, 22.5, 0.0])
