"""The raw capture folder: its catalogue, its folders and its calibrations, and the errors for each."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from pivot_testbed.process.raw_capture import load_calibration, read_raw_capture
from pivot_testbed.scene.enums import CalibrationSource

ENTRY = {
    "mandatory_level": "core",
    "motion_type": "orbit",
    "altitude_band": "low",
    "path_closed": True,
    "camera_direction": "scene_inward",
    "lens_type": "standard_fov",
    "res": [4032, 3024],
    "aspect_ratio": "4:3",
    "capture_mode": "photos",
    "capture_device": "dji_drone_mini_4_pro",
}


@pytest.fixture()
def raw(tmp_path: Path, fixtures_dir: Path) -> Path:
    root = tmp_path / "raw"
    (root / "orbit_inward_low").mkdir(parents=True)
    (root / "trajectories_metadata.json").write_text(json.dumps({"orbit_inward_low": ENTRY}))
    shutil.copy(fixtures_dir / "pivot_v1" / "images_camera_4_3_calibration.json", root)
    return root


def test_reads_catalogue_and_picks_calibration(raw: Path) -> None:
    capture = read_raw_capture(raw)
    (trajectory,) = capture.trajectories
    assert trajectory.name == "orbit_inward_low"
    assert trajectory.metadata.capture_device == "dji_drone_mini_4_pro"
    assert trajectory.calibration_file is not None
    assert trajectory.calibration_file.name == "images_camera_4_3_calibration.json"
    intrinsics, camera = load_calibration(trajectory, (4032, 3024))
    assert intrinsics.fx == pytest.approx(2969.2557228036667)
    assert camera.calibration_source is CalibrationSource.FILE
    assert camera.calibration_file == "images_camera_4_3_calibration.json"
    assert camera.calibration_size is None


def test_calibration_of_another_aspect_ratio(raw: Path) -> None:
    (trajectory,) = read_raw_capture(raw).trajectories
    with pytest.raises(
        ValueError,
        match=r"images_camera_4_3_calibration\.json \(trajectory 'orbit_inward_low'\): calibration is 4032x3024 but "
        r"the images are 640x360, another aspect ratio",
    ):
        load_calibration(trajectory, (640, 360))


def test_calibration_of_another_size_is_rescaled(raw: Path) -> None:
    (trajectory,) = read_raw_capture(raw).trajectories
    full, _ = load_calibration(trajectory, (4032, 3024))
    small, camera = load_calibration(trajectory, (1008, 756))
    assert (small.width, small.height) == (1008, 756)
    assert small.params[:4] == pytest.approx([v / 4 for v in full.params[:4]], rel=1e-12)
    assert small.params[4:] == full.params[4:]
    assert camera.calibration_size == (4032, 3024)


def test_missing_and_malformed_catalogue(raw: Path) -> None:
    (raw / "trajectories_metadata.json").write_text("{ broken")
    with pytest.raises(ValueError, match=r"trajectories_metadata.json: not valid JSON"):
        read_raw_capture(raw)
    (raw / "trajectories_metadata.json").unlink()
    with pytest.raises(FileNotFoundError, match=r"trajectories_metadata.json: missing"):
        read_raw_capture(raw)


def test_unknown_field_value_names_trajectory_and_field(raw: Path) -> None:
    (raw / "trajectories_metadata.json").write_text(json.dumps({"orbit_inward_low": {**ENTRY, "lens_type": "zoom"}}))
    with pytest.raises(ValueError, match=r"trajectory 'orbit_inward_low': \$\.lens_type: Input should be"):
        read_raw_capture(raw)


def test_folder_without_entry_and_entry_without_folder(raw: Path) -> None:
    (raw / "stray_folder").mkdir()
    with pytest.raises(ValueError, match=r"folders without an entry in trajectories_metadata\.json: stray_folder"):
        read_raw_capture(raw)
    (raw / "stray_folder").rmdir()
    shutil.rmtree(raw / "orbit_inward_low")
    with pytest.raises(ValueError, match=r"trajectories in trajectories_metadata\.json without a folder: orbit_inward"):
        read_raw_capture(raw)


def test_missing_calibration_lists_what_is_there_and_how_to_give_one(raw: Path) -> None:
    (raw / "images_camera_4_3_calibration.json").unlink()
    (trajectory,) = read_raw_capture(raw).trajectories
    assert trajectory.calibration_file is None
    with pytest.raises(FileNotFoundError) as error:
        load_calibration(trajectory, (4032, 3024))
    message = str(error.value)
    assert "trajectory 'orbit_inward_low': no images_camera_4_3_calibration.json in" in message
    assert "--calibration TRAJECTORY=FILE" in message
    assert "OPENCV: w h fx fy cx cy k1 k2 p1 p2 k3 RMS" in message
    assert "PINHOLE: w h fx fy cx cy [RMS]" in message
    assert "carry no intrinsics either" in message


def test_not_a_folder(tmp_path: Path) -> None:
    with pytest.raises(NotADirectoryError, match="not a folder"):
        read_raw_capture(tmp_path / "nothing")


def test_unrecognised_top_level_files_are_listed(raw: Path) -> None:
    (raw / "notes.txt").write_text("hello")
    assert [p.name for p in read_raw_capture(raw).unrecognised] == ["notes.txt"]
