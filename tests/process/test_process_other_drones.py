"""`pivot process` on real photos as a user of another drone has them: no calibration file (the EXIF focal length
and sensor), no capture_device (recognised), some photos without attitude (position-only), intrinsics held."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from pivot_testbed.process.config import ProcessConfig
from pivot_testbed.process.pipeline import process_capture
from pivot_testbed.scene.enums import CalibrationSource, IntrinsicsSource, PoseSource
from pivot_testbed.sfm.mapping import MappingOptions, RefineIntrinsics

from ..capture.builders import patch_xmp
from .real_capture import TRAJECTORY, brighton_capture

POSITION_ONLY = ("DJI_0019.JPG", "DJI_0022.JPG", "DJI_0026.JPG")


@pytest.mark.usefixtures("colmap")
def test_real_photos_without_calibration_device_or_some_attitudes(tmp_path: Path, fixtures_dir: Path) -> None:
    raw = brighton_capture(fixtures_dir, tmp_path / "raw", count=10)
    (raw / "images_camera_16_9_calibration.json").unlink()
    catalogue = json.loads((raw / "trajectories_metadata.json").read_text())
    del catalogue[TRAJECTORY]["capture_device"]
    (raw / "trajectories_metadata.json").write_text(json.dumps(catalogue))
    for name in POSITION_ONLY:  # as a Phantom 3 Professional / Inspire 1 writes them: no XMP gimbal angles
        photo = raw / TRAJECTORY / name
        for tag in (b"GimbalRollDegree", b"GimbalYawDegree", b"GimbalPitchDegree"):
            start = photo.read_bytes().index(b"drone-dji:" + tag)
            end = photo.read_bytes().index(b'"', photo.read_bytes().index(b'="', start) + 2) + 1
            patch_xmp(photo, photo.read_bytes()[start:end], b"")

    config = ProcessConfig(max_image_size=640, mapping=MappingOptions(refine_intrinsics=RefineIntrinsics.NONE))
    scene = process_capture(raw, tmp_path / "scene", config).scene
    assert scene is not None
    trajectory = scene.trajectory(TRAJECTORY)
    assert trajectory.metadata.capture_device == "dji"
    assert trajectory.camera is not None
    assert (trajectory.camera.make, trajectory.camera.model) == ("DJI", "FC300S")
    assert trajectory.camera.calibration_source is CalibrationSource.EXIF_FOCAL_LENGTH_SENSOR
    calibrated = trajectory.intrinsics[IntrinsicsSource.CALIBRATED]
    assert calibrated.params == pytest.approx([3.61 / 6.17 * 640, 320.0, 180.0, 0.0])
    assert sum(f.registered for f in trajectory.frames) >= 9
    # --refine-intrinsics none: COLMAP kept the camera as it was given
    assert trajectory.intrinsics[IntrinsicsSource.OPTIMIZED].params == pytest.approx(calibrated.params, abs=1e-9)
    unknown = {Path(f.image).name for f in trajectory.frames if f.poses[PoseSource.MEASURED].rotation_unknown}
    assert unknown == set(POSITION_ONLY)
    for frame in trajectory.frames:
        known = Path(frame.image).name not in POSITION_ONLY
        assert (frame.errors is not None) == (known and frame.registered)
    registration = scene.provenance["sfm"]["georegistration"]
    registered_known = sum(f.registered and Path(f.image).name not in POSITION_ONLY for f in trajectory.frames)
    assert registration["attitude_frames"] <= registered_known
    assert registration["position_frames"] == sum(f.registered for f in trajectory.frames)
    errors = trajectory.stats.translation_error_m if trajectory.stats else None
    assert errors is not None and errors.median < 3.0
    centre = trajectory.frames[0].poses[PoseSource.MEASURED].position_m
    assert np.allclose(centre, 0.0, atol=1e-6)


@pytest.mark.usefixtures("colmap")
def test_a_k3_calibration_is_kept_whole_through_mapping(tmp_path: Path, fixtures_dir: Path) -> None:
    """An OPENCV file with k3 != 0, at the photos' full 4000x2250 size: rescaled to 640x360, FULL_OPENCV with
    k4-k6 = 0, and (`--refine-intrinsics auto`) held constant by COLMAP, so k3 stays and k4-k6 stay 0."""
    raw = brighton_capture(fixtures_dir, tmp_path / "raw", count=10)
    calibration = {"camera_type": "OPENCV", "w": 4000, "h": 2250, "fx": 2340.0, "fy": 2340.0, "cx": 1999.5,
                   "cy": 1124.5, "k1": -0.01, "k2": 0.005, "p1": 0.0, "p2": 0.0, "k3": -0.001, "RMS": 0.5}  # fmt: skip
    (raw / "images_camera_16_9_calibration.json").write_text(json.dumps(calibration))
    scene = process_capture(raw, tmp_path / "scene", ProcessConfig(max_image_size=640)).scene
    assert scene is not None
    trajectory = scene.trajectory(TRAJECTORY)
    assert trajectory.camera is not None and trajectory.camera.calibration_size == (4000, 2250)
    calibrated = trajectory.intrinsics[IntrinsicsSource.CALIBRATED]
    assert calibrated.model.value == "FULL_OPENCV" and (calibrated.width, calibrated.height) == (640, 360)
    assert calibrated.params[:4] == pytest.approx([374.4, 374.4, 320.0, 180.0])
    assert calibrated.params[4:] == [-0.01, 0.005, 0.0, 0.0, -0.001, 0.0, 0.0, 0.0]
    assert sum(f.registered for f in trajectory.frames) >= 9
    assert trajectory.intrinsics[IntrinsicsSource.OPTIMIZED].params == pytest.approx(calibrated.params, abs=1e-9)
