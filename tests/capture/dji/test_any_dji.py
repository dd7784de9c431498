"""Any DJI aircraft: open `dji_*` keys, the device recognised when the catalogue leaves it out, position-only photos,
upside-down mounts, the XMP time zone, and every raw-folder problem in one error (real JPEGs with EXIF and XMP)."""

from __future__ import annotations

import json
import shutil
from datetime import UTC, datetime, timedelta, timezone
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from typer.testing import CliRunner

from pivot_testbed.capture import AdapterOptions, adapter_for
from pivot_testbed.capture.dji import TelemetryError
from pivot_testbed.cli.main import app
from pivot_testbed.geometry.dji import measured_world_from_cam
from pivot_testbed.process.config import ProcessConfig
from pivot_testbed.process.frames_stage import run_frames_stage
from pivot_testbed.process.measured import measured_poses
from pivot_testbed.process.raw_capture import read_raw_capture
from pivot_testbed.scene.enums import CalibrationSource, CaptureMode, IntrinsicsSource, YawSource
from pivot_testbed.scene.model import GeodeticOrigin
from pivot_testbed.synth.formats import write_dji_jpeg

from ..builders import patch_xmp, photo_tags
from .test_dji_photos import metadata

ENTRY = {
    "mandatory_level": "core",
    "motion_type": "scattered",
    "altitude_band": "low",
    "path_closed": False,
    "camera_direction": "nadir",
    "lens_type": "standard_fov",
    "res": [32, 24],
    "aspect_ratio": "4:3",
    "capture_mode": "photos",
}
T0 = datetime(2026, 12, 13, 10, 0, 0)
GIMBAL_TAGS = (b'drone-dji:GimbalRollDegree="+0.00"', b'drone-dji:GimbalYawDegree="+%.2f"', b"GimbalPitchDegree")


def _photos(folder: Path, count: int = 3, model: str = "FC6310R") -> list[Path]:
    folder.mkdir(parents=True, exist_ok=True)
    rgb = np.random.default_rng(7).integers(0, 256, size=(24, 32, 3), dtype=np.uint8)
    paths = []
    for index in range(count):
        tags = photo_tags(index, T0 + timedelta(seconds=index))
        tags = type(tags)(**{**tags.__dict__, "model": model})
        write_dji_jpeg(folder / f"DJI_{index + 1:04d}.JPG", rgb, tags)
        paths.append(folder / f"DJI_{index + 1:04d}.JPG")
    return paths


def _drop_gimbal_angles(path: Path, index: int) -> None:
    """Remove the three XMP gimbal angles, as a Phantom 3 Professional / Inspire 1 writes none."""
    patch_xmp(path, b'drone-dji:GimbalRollDegree="+0.00"', b"")
    patch_xmp(path, f'drone-dji:GimbalYawDegree="+{10.0 * index:.2f}"'.encode(), b"")
    patch_xmp(path, b'drone-dji:GimbalPitchDegree="-90.00"', b"")


@pytest.mark.parametrize("device", ["dji_matrice_300", "dji_p4_rtk", "dji_mini_2", "dji"])
def test_any_dji_key_reads_and_hands_on_the_exif_model(tmp_path: Path, device: str) -> None:
    _photos(tmp_path, model="FC6310R")
    files = adapter_for(device).read_trajectory(tmp_path, "t", metadata(device=device), AdapterOptions())
    assert len(files.frames) == 3
    assert files.camera is not None and (files.camera.make, files.camera.model) == ("DJI", "FC6310R")
    assert (files.camera.width, files.camera.height) == (32, 24)


def test_photos_without_attitude_are_position_only(tmp_path: Path) -> None:
    paths = _photos(tmp_path)
    _drop_gimbal_angles(paths[1], 1)
    files = adapter_for("dji_phantom_3").read_trajectory(tmp_path, "t", metadata(), AdapterOptions())
    readings = [frame.raw for frame in files.frames]
    assert readings[1].attitude_source is None and readings[1].gimbal_pitch_deg is None
    assert readings[0].attitude_source == readings[2].attitude_source == "xmp:gimbal"
    origin = GeodeticOrigin(latitude_deg=46.5, longitude_deg=7.25, height_m=540.0)
    poses = measured_poses(readings, ["a", "b", "c"], origin, YawSource.GIMBAL, 1.5, 3.0)
    assert [pose.rotation_unknown for pose in poses] == [None, True, None]
    assert poses[1].position_m == pytest.approx([0.0, 11.117, 0.0], abs=0.002)  # 1e-4 deg of latitude north
    placeholder = measured_world_from_cam(np.zeros(3), 0.0, -90.0, 0.0)[0][:3, :3]  # nadir, image top north
    assert np.allclose(poses[1].rotation, placeholder, atol=1e-12)
    # a partial attitude is still an error naming the tag
    patch_xmp(paths[2], b'drone-dji:GimbalRollDegree="+0.00"', b"")
    with pytest.raises(TelemetryError, match=r"DJI_0003\.JPG: XMP drone-dji:GimbalRollDegree: missing"):
        adapter_for("dji_phantom_3").read_trajectory(tmp_path, "t", metadata(), AdapterOptions())


@pytest.mark.parametrize(("gimbal", "camera", "upside_down"), [(1, 0, True), (0, 1, True), (1, 1, None), (0, 0, None)])
def test_upside_down_mounts_turn_the_image_half_round(
    tmp_path: Path, gimbal: int, camera: int, upside_down: bool | None
) -> None:
    (path,) = _photos(tmp_path, count=1)
    patch_xmp(
        path,
        b'dc:format="image/jpeg"',
        f'dc:format="image/jpeg" drone-dji:GimbalReverse="{gimbal}" drone-dji:CamReverse="{camera}"'.encode(),
    )
    (frame,) = adapter_for("dji_matrice_300").read_trajectory(tmp_path, "t", metadata(), AdapterOptions()).frames
    assert frame.raw.camera_upside_down is upside_down
    origin = GeodeticOrigin(latitude_deg=46.5, longitude_deg=7.25, height_m=540.0)
    (pose,) = measured_poses([frame.raw], ["a"], origin, YawSource.GIMBAL, 1.5, 3.0)
    expected = measured_world_from_cam(np.zeros(3), 0.0, -90.0, 180.0 if upside_down else 0.0)[0]
    assert np.allclose(pose.rotation, expected[:3, :3], atol=1e-9)
    # the half turn is about the optical axis: it keeps the viewing direction and flips image right and down
    upright = measured_world_from_cam(np.zeros(3), 0.0, -90.0, 0.0)[0][:3, :3]
    assert np.allclose(pose.rotation[:, 2], upright[:, 2], atol=1e-9)
    assert np.allclose(pose.rotation[:, 0], -upright[:, 0] if upside_down else upright[:, 0], atol=1e-9)


def test_a_bad_reverse_flag_names_the_tag(tmp_path: Path) -> None:
    (path,) = _photos(tmp_path, count=1)
    patch_xmp(path, b'dc:format="image/jpeg"', b'dc:format="image/jpeg" drone-dji:GimbalReverse="2"')
    with pytest.raises(TelemetryError, match=r"DJI_0001\.JPG: XMP drone-dji:GimbalReverse: expected 0 or 1, got 2"):
        adapter_for("dji").read_trajectory(tmp_path, "t", metadata(), AdapterOptions())


def test_the_xmp_create_date_zone_is_used(tmp_path: Path) -> None:
    (path,) = _photos(tmp_path, count=1)
    patch_xmp(path, b'xmp:CreateDate="2026-12-13"', b'xmp:CreateDate="2026-12-13T10:00:00.000+09:30"')
    options = AdapterOptions(utc_offset_hours=-5.0)  # ignored: the photo states its own zone
    (frame,) = adapter_for("dji").read_trajectory(tmp_path, "t", metadata(), options).frames
    assert frame.timestamp == T0.replace(tzinfo=timezone(timedelta(hours=9, minutes=30)))
    patch_xmp(path, b"+09:30", b"Z")
    (frame,) = adapter_for("dji").read_trajectory(tmp_path, "t", metadata(), options).frames
    assert frame.timestamp == T0.replace(tzinfo=UTC)


def test_a_date_only_create_date_keeps_the_utc_offset_option(tmp_path: Path) -> None:
    _photos(tmp_path, count=1)  # DJI's own CreateDate="2026-12-13": no zone
    (frame,) = adapter_for("dji").read_trajectory(tmp_path, "t", metadata(), AdapterOptions(utc_offset_hours=2)).frames
    assert frame.timestamp == T0.replace(tzinfo=timezone(timedelta(hours=2)))


# --- the device left out of the catalogue, and the raw folder's problems --------------------------------------


def _raw(root: Path, entries: dict[str, dict[str, object]]) -> Path:
    root.mkdir(parents=True, exist_ok=True)
    (root / "trajectories_metadata.json").write_text(json.dumps(entries))
    return root


def test_a_device_left_out_is_recognised_and_recorded(tmp_path: Path) -> None:
    raw = _raw(tmp_path / "raw", {"dji_photos": ENTRY})
    _photos(raw / "dji_photos", model="FC300S")
    (trajectory,) = read_raw_capture(raw).trajectories
    assert trajectory.metadata.capture_device == "dji"
    assert trajectory.calibration_file is None  # none in the folder: the photos' own tags will do
    scene, _ = run_frames_stage(read_raw_capture(raw), tmp_path / "scene", "s", ProcessConfig())
    (recorded,) = scene.trajectories
    assert recorded.metadata.capture_device == "dji"
    assert recorded.camera is not None
    assert (recorded.camera.make, recorded.camera.model) == ("DJI", "FC300S")
    assert recorded.camera.calibration_source is CalibrationSource.EXIF_FOCAL_LENGTH_SENSOR
    assert recorded.intrinsics[IntrinsicsSource.CALIBRATED].fx == pytest.approx(6.7 / 6.17 * 32)


def test_a_device_the_files_do_not_tell_is_an_error_with_the_choices(tmp_path: Path) -> None:
    raw = _raw(tmp_path / "raw", {"phone": ENTRY})
    (raw / "phone").mkdir()
    Image.new("RGB", (32, 24)).save(raw / "phone" / "IMG_1.JPG")
    with pytest.raises(
        ValueError, match=r"trajectory 'phone': trajectories_metadata\.json gives no capture_device"
    ) as e:
        read_raw_capture(raw)
    assert "set capture_device to one of: dji (or dji_<aircraft>" in str(e.value) and "generic" in str(e.value)


def test_every_raw_folder_problem_in_one_error(tmp_path: Path) -> None:
    raw = _raw(
        tmp_path / "raw",
        {
            "missing_folder": {**ENTRY, "capture_device": "dji"},
            "bad_device": {**ENTRY, "capture_device": "gopro_hero_12"},
            "unknown_files": ENTRY,
        },
    )
    (raw / "bad_device").mkdir()
    (raw / "unknown_files").mkdir()
    (raw / "stray").mkdir()
    with pytest.raises(ValueError) as caught:
        read_raw_capture(raw, {"nowhere": tmp_path / "c.json"})
    lines = str(caught.value).splitlines()
    assert lines[0].endswith("raw: 5 problems with the raw capture folder:")
    assert lines[1:] == [
        "  trajectories in trajectories_metadata.json without a folder: missing_folder",
        "  folders without an entry in trajectories_metadata.json: stray",
        "  calibration given for unknown trajectories: nowhere",
        "  trajectory 'bad_device': unknown capture_device 'gopro_hero_12': known devices are dji (or dji_<aircraft>, "
        "e.g. dji_matrice_300), generic",
        lines[5],
    ]
    assert lines[5].startswith("  trajectory 'unknown_files': trajectories_metadata.json gives no capture_device")


def test_unreadable_trajectories_are_reported_together(tmp_path: Path, fixtures_dir: Path) -> None:
    raw = _raw(
        tmp_path / "raw",
        {name: {**ENTRY, "capture_device": "dji", "capture_mode": CaptureMode.PHOTOS.value} for name in ("a", "b")},
    )
    for name in ("a", "b"):
        (path,) = _photos(raw / name, count=1)
        path.write_bytes(path.read_bytes()[:200])  # truncated
    shutil.copy(fixtures_dir / "pivot_v1" / "images_camera_4_3_calibration.json", raw)
    with pytest.raises(ValueError, match=r"^2 trajectories cannot be read:\n  .*a/DJI_0001\.JPG: image: .*\n  .*b/"):
        run_frames_stage(read_raw_capture(raw), tmp_path / "scene", "s", ProcessConfig())


def test_the_cli_reports_the_folder_problems_at_once_and_checks_refine_intrinsics(tmp_path: Path) -> None:
    raw = _raw(tmp_path / "raw", {"a": {**ENTRY, "capture_device": "dji"}, "b": {**ENTRY, "capture_device": "dji"}})
    (raw / "stray").mkdir()
    result = CliRunner().invoke(app, ["process", str(raw), str(tmp_path / "scene"), "--refine-intrinsics", "none"])
    assert result.exit_code == 2 and "Traceback" not in result.output
    assert "2 problems with the raw capture folder" in result.output
    assert "without a folder: a, b" in result.output and "without an entry in trajectories_metadata.json: stray" in (
        result.output
    )
    result = CliRunner().invoke(app, ["process", str(raw), str(tmp_path / "scene"), "--refine-intrinsics", "most"])
    assert result.exit_code == 2
    words = " ".join(result.output.replace("│", " ").split())
    assert "--refine-intrinsics" in words and "'most' is not one of 'auto', 'all', 'focal', 'none'" in words
